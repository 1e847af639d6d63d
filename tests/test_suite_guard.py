"""The suite's own guard (``guard.py``, whose hook ``conftest.py`` takes): a run that leaves
a process behind fails, naming it, and ends it, also when the tests run in pytest-xdist
workers (the README's command)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import psutil
import pytest
from processes import HANG, alive

HERE = Path(__file__).resolve().parent

LEAKY = """
import subprocess
from pathlib import Path

def test_leaves_a_process(tmp_path):
    leaked = subprocess.Popen(["sleep", "600"], start_new_session=True)
    (Path(__file__).parent / "leaked.pid").write_text(str(leaked.pid))

def test_passes():
    assert True
"""


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["0", "2"])
def test_a_run_that_leaves_a_process_fails_naming_it(tmp_path: Path, workers: str) -> None:
    for name in ("guard.py", "processes.py"):
        shutil.copy(HERE / name, tmp_path / name)
    (tmp_path / "conftest.py").write_text("from guard import pytest_sessionfinish  # noqa\n")
    (tmp_path / "test_leaky.py").write_text(LEAKY)
    # a run of its own: not this run's mark, so that this run's processes are not its own
    env = {
        k: v
        for k, v in os.environ.items()
        if k != "STREAMPLACE_TEST_RUN" and not k.startswith("PYTEST_")
    }
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "-n",
            workers,
            "--rootdir",
            str(tmp_path),
            str(tmp_path),
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=HANG,
        check=False,
    )
    pid = int((tmp_path / "leaked.pid").read_text())
    try:
        assert done.returncode == 1, done.stdout + done.stderr
        assert "2 passed" in done.stdout
        assert f"the tests left 1 process(es) running (now ended): {pid} sleep 600" in done.stdout
        leaked = psutil.Process(pid) if psutil.pid_exists(pid) else None
        assert leaked is None or alive([leaked]) == []
    finally:
        if psutil.pid_exists(pid):
            psutil.Process(pid).kill()
