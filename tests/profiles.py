"""Hypothesis profiles, chosen by the environment variable ``HYPOTHESIS_PROFILE``.

- ``ci`` (the default, on every machine): each property test runs its usual number of
  examples, without a deadline (a loaded machine must not fail a test for slowness), random
  each run (the fuzz tests explore new inputs on every run, as they always have), and a
  failure prints the blob that replays it (``@reproduce_failure``); the example database in
  ``.hypothesis/`` (which git ignores) tries a local failure first next time;
- ``deep`` (``HYPOTHESIS_PROFILE=deep python3 -m pytest tests/fuzz tests/temporal``, for a
  scheduled or manual run): :data:`DEEP_SCALE` times the examples, the same otherwise.

A test that sets its own count writes ``settings(max_examples=examples(60))``, so the deep
profile scales it too (an explicit ``max_examples`` overrides any profile's).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

#: How many times the usual examples the deep profile runs.
DEEP_SCALE = 100

settings.register_profile("ci", deadline=None, print_blob=True)
settings.register_profile(
    "deep",
    max_examples=100 * DEEP_SCALE,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
if PROFILE not in ("ci", "deep"):
    raise RuntimeError(f"HYPOTHESIS_PROFILE={PROFILE!r}: not a profile (ci or deep)")


def examples(n: int) -> int:
    """A test's own example count ``n`` under the profile in force."""
    return n * DEEP_SCALE if PROFILE == "deep" else n


settings.load_profile(PROFILE)
