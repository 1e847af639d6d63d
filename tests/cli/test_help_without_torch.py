"""``streamplace <command> --help`` reads every default without importing torch: the
config dataclasses live in modules without it (streamplace.classifier.configs), and torch
is imported where a model computes. The commands are asked in a fresh process, one after
another, and the first whose help imports torch is named."""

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
    if "torch" in sys.modules:
        print("torch after", name)
        break
else:
    print("no torch")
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


def test_no_commands_help_imports_torch() -> None:
    assert helped(sorted(main.commands)) == "no torch"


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
