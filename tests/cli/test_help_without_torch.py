"""``streamplace <command> --help`` reads every default without importing torch, filterpy or
scipy: the config dataclasses live in modules without them (streamplace.classifier.configs),
torch is imported where a model computes, filterpy (which imports scipy.stats) when a
filter first updates. The commands are asked in a fresh process, one after another, and
the first whose help imports one of them is named."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from streamplace.cli import main

#: each test starts fresh interpreters
pytestmark = pytest.mark.slow

PROBE = """
import sys
from streamplace.cli import main
for name in sys.argv[1:]:
    try:
        main([name, "--help"])
    except SystemExit as exit:
        assert exit.code in (0, None), (name, exit.code)
    heavy = [m for m in ("torch", "filterpy", "scipy") if m in sys.modules]
    if heavy:
        print(*heavy, "after", name)
        break
else:
    print("none of them")
"""


def helped(commands: list[str]) -> str:
    done = subprocess.run(
        [sys.executable, "-c", PROBE, *commands],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("Usage:") == len(commands), done.stdout
    return done.stdout.strip().splitlines()[-1]


def test_no_commands_help_imports_torch_filterpy_or_scipy() -> None:
    assert helped(sorted(main.commands)) == "none of them"


def test_the_probe_sees_torch_when_a_command_loads_it() -> None:
    """The check can fail: a module that computes (the DBN) does load torch, and
    ``sys.modules`` shows it."""
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, streamplace.classifier.dbn; print('torch' in sys.modules)",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.stdout.strip() == "True", done.stderr


def test_the_probe_sees_filterpy_once_a_filter_updates() -> None:
    """The filter's update is filterpy's: importing the filter does not load it, its first
    update does."""
    code = (
        "import sys, numpy as np; from streamplace.temporal import update; "
        "before = 'filterpy' in sys.modules; update(np.full(2, 0.5), np.array([1.0, 2.0])); "
        "print(before, 'filterpy' in sys.modules, 'scipy' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False
    )
    assert done.stdout.strip() == "False True True", done.stderr
