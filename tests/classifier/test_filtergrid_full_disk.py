"""``filters -o`` on a full disk: one line naming the PNG, a non-zero exit, and the PNG
that was there keeps its bytes (cv2 wrote in place: it truncated the old file first).

A file size limit (``RLIMIT_FSIZE``, SIGXFSZ ignored so that the write fails with EFBIG)
stands in for a full disk, in a subprocess."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
MODEL = REPO / "recordings" / "model.safetensors"
LIMIT = 200_000  #: above the writability probe, below the PNG at --scale 4 (about 1 MB)


def limit() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (LIMIT, LIMIT))


@pytest.mark.slow
def test_filters_over_the_size_limit_keep_the_old_png(tmp_path: Path) -> None:
    old = tmp_path / "filters.png"
    old.write_bytes(b"an earlier drawing")
    code = "import sys; from streamplace.cli import main; sys.argv[0] = 'streamplace'; main()"
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONDONTWRITEBYTECODE": "1"}
    args = ["filters", str(MODEL), "-o", str(old), "--scale", "4", "--force"]
    done = subprocess.run(
        [sys.executable, "-c", code, *args],
        env=env,
        capture_output=True,
        text=True,
        preexec_fn=limit,
        timeout=300,
        check=False,
    )
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 1, done.stderr
    assert len(lines) == 1 and lines[0].startswith(f"streamplace: {old}: cannot write"), lines
    assert "Traceback" not in done.stderr
    assert old.read_bytes() == b"an earlier drawing"
    assert [p.name for p in tmp_path.iterdir()] == ["filters.png"]
