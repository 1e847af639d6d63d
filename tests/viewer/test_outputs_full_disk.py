"""A full disk under ``replay --rrd`` and ``view -o`` is one line naming the ``.rrd``, a
non-zero exit, and no file (nor temporary) left behind; not Rerun's log lines and a
traceback.

A file size limit (``RLIMIT_FSIZE``, with SIGXFSZ ignored so that the write fails with
EFBIG) stands in for a full disk in a subprocess anywhere; where this process may mount, a
small tmpfs gives the real ENOSPC.
"""

from __future__ import annotations

import contextlib
import io
import os
import resource
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from streamplace.cli.replay import ReplayRequest, run_replay_command

REPO = Path(__file__).resolve().parents[2]
LOG = REPO / "recordings" / "twin3-turn-in-place.mcap"
MODEL = REPO / "recordings" / "model.safetensors"
FRAMES = "20"  #: about 700 KB of .rrd
LIMIT = 200_000  #: bytes a file may grow to: above the writability probe, below the .rrd


def one_line(err: str, *fragments: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("streamplace: ") and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def limited(
    args: list[str], cwd: Path, *, limit_size: bool = True
) -> subprocess.CompletedProcess[str]:
    """``streamplace ARGS`` with files limited to LIMIT bytes (unless not ``limit_size``),
    in a subprocess that a hang cannot keep: today's Rerun file sink may wait forever on a
    full disk."""

    def limit() -> None:
        if limit_size:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (LIMIT, LIMIT))

    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONDONTWRITEBYTECODE": "1"}
    code = "import sys; from streamplace.cli import main; sys.argv[0] = 'streamplace'; main()"
    return subprocess.run(
        [sys.executable, "-c", code, *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        preexec_fn=limit,
        timeout=300,
        check=False,
    )


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The results log of the clip's first frames."""
    out = tmp_path_factory.mktemp("full-disk") / "results.mcap"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        request = ReplayRequest((LOG,), MODEL, out=out, progress=False, max_frames=int(FRAMES))
        code = run_replay_command(request)
    assert code == 0
    return out


@pytest.mark.slow
def test_replay_rrd_over_the_size_limit_is_one_line(tmp_path: Path) -> None:
    done = limited(
        ["replay", str(LOG), "--model", str(MODEL), "--rrd", "run.rrd", "--max-frames", FRAMES],
        tmp_path,
    )
    assert done.returncode == 1, done.stderr
    one_line(done.stderr, "run.rrd: cannot write the output", "too large")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_view_o_over_the_size_limit_is_one_line(results: Path, tmp_path: Path) -> None:
    done = limited(["view", str(results), "-o", "view.rrd"], tmp_path)
    assert done.returncode == 1, done.stderr
    one_line(done.stderr, "view.rrd: cannot write the output", "too large")
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def disk(tmp_path: Path) -> Iterator[Path]:
    """A 512 KiB file system: the probe fits, the .rrd does not."""
    where = tmp_path / "disk"
    where.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(where)],
        capture_output=True,
        check=False,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=False)


@pytest.mark.slow
def test_replay_rrd_on_a_full_disk_keeps_the_old_file(disk: Path, tmp_path: Path) -> None:
    old = disk / "run.rrd"
    old.write_bytes(b"an earlier recording")
    args = ["replay", str(LOG), "--model", str(MODEL), "--rrd", str(old), "--force"]
    done = limited([*args, "--max-frames", FRAMES], tmp_path, limit_size=False)
    assert done.returncode == 1, done.stderr
    one_line(done.stderr, f"{old}: cannot write the output", "no space left")
    assert old.read_bytes() == b"an earlier recording"
    assert [p.name for p in disk.iterdir()] == ["run.rrd"]
