"""tools/screenshot.py: the real viewer renders the recording headless (Xvfb + llvmpipe)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[2] / "tools" / "screenshot.py"


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs xvfb-run (apt: xvfb xauth)")
def test_the_viewer_renders_the_recording(replayed, tmp_path: Path) -> None:
    from PIL import Image

    rrd = replayed[0]
    out = tmp_path / "shot.png"
    done = subprocess.run(
        [
            sys.executable,
            str(TOOL),
            str(rrd),
            "-o",
            str(out),
            "--size",
            "1200x700",
            "--focus",
            "40:44",
            "--width",
            "800",
            "--colours",
            "64",
        ],
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
        env={**os.environ, "PYTHONPATH": str(TOOL.parents[1])},
    )
    assert done.returncode == 0, done.stderr
    image = Image.open(out)
    assert image.width == 800
    # not a blank window: the views drew many colours before quantizing
    assert len(image.convert("RGB").getcolors(maxcolors=1 << 16) or []) > 16


def test_a_missing_recording_is_one_line(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, str(TOOL), str(tmp_path / "none.rrd"), "-o", str(tmp_path / "x.png")],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 2
    assert done.stderr.strip() == f"screenshot: {tmp_path / 'none.rrd'}: no such recording"
