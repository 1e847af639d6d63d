"""Hypothesis profiles, chosen by the environment variable ``HYPOTHESIS_PROFILE``.

- ``ci`` (the default, on every machine): each property test runs its usual number of
  examples, derandomized (the examples follow from the test alone, so a failure comes back
  on every rerun and on every machine), without a deadline (a loaded machine must not fail
  a test for slowness) and without the example database.
- ``deep`` (``HYPOTHESIS_PROFILE=deep python3 -m pytest tests/fuzz tests/temporal``, for a
  scheduled or manual run): :data:`DEEP_SCALE` times the examples, random each run, with
  the example database in ``.hypothesis/`` (which git ignores) so that a failure found is
  tried first next time.

A test that sets its own count writes ``settings(max_examples=examples(60))``, so the deep
profile scales it too (an explicit ``max_examples`` overrides any profile's).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

#: How many times the usual examples the deep profile runs.
DEEP_SCALE = 100

settings.register_profile("ci", deadline=None, derandomize=True, database=None)
settings.register_profile(
    "deep",
    max_examples=100 * DEEP_SCALE,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
if PROFILE not in ("ci", "deep"):
    raise RuntimeError(f"HYPOTHESIS_PROFILE={PROFILE!r}: not a profile (ci or deep)")


def examples(n: int) -> int:
    """A test's own example count ``n`` under the profile in force."""
    return n * DEEP_SCALE if PROFILE == "deep" else n


settings.load_profile(PROFILE)
