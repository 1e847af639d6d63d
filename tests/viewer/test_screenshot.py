"""tools/screenshot.py: the real viewer renders the recording headless (llvmpipe), once it
has loaded it and applied its blueprint, and leaves no process running."""

from __future__ import annotations

import os
import subprocess
import sys
import uuid
from pathlib import Path

import psutil
import pytest
from processes import HANG, alive

TOOL = Path(__file__).resolve().parents[2] / "tools" / "screenshot.py"

#: A Vulkan driver (Mesa's lavapipe is one) is all the headless viewer needs.
#: Mesa's (or any) Vulkan driver is installed: an ICD file in one of the loader's folders.
VULKAN = any(any(Path(d).glob("*.json")) for d in ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d"))


def run_tool(
    *args: str | Path, timeout: float = HANG
) -> tuple[subprocess.CompletedProcess[str], str]:
    """The tool in a child, with a mark of its own in the environment its processes inherit."""
    mark = uuid.uuid4().hex
    env = {**os.environ, "PYTHONPATH": str(TOOL.parents[1]), "SCREENSHOT_TEST_MARK": mark}
    done = subprocess.run(
        [sys.executable, str(TOOL), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        env=env,
    )
    return done, mark


def marked(mark: str) -> list[psutil.Process]:
    out = []
    for p in psutil.process_iter():
        try:
            if p.environ().get("SCREENSHOT_TEST_MARK") == mark:
                out.append(p)
        except psutil.Error:
            pass
    return alive(out)


@pytest.mark.skipif(not VULKAN, reason="needs a Vulkan driver (apt: mesa-vulkan-drivers)")
@pytest.mark.slow
def test_the_viewer_renders_the_recording(replayed, tmp_path: Path) -> None:
    from PIL import Image

    rrd = replayed[0]
    out = tmp_path / "shot.png"
    done, mark = run_tool(
        rrd, "-o", out, "--size", "1200x700", "--focus", "40:44", "--width", "800"
    )
    assert done.returncode == 0, done.stderr
    assert marked(mark) == []  # the viewer ended with the tool
    image = Image.open(out).convert("RGB")
    assert image.size == (800, 467)
    # not a blank window nor a spinner: the views drew many colours
    assert len(image.getcolors(maxcolors=1 << 20) or []) > 1000


@pytest.mark.skipif(not VULKAN, reason="needs a Vulkan driver (apt: mesa-vulkan-drivers)")
@pytest.mark.slow
def test_a_viewer_that_does_not_settle_in_time_is_one_line_and_leaves_nothing(
    replayed, tmp_path: Path
) -> None:
    # a deadline already past when the viewer starts: it cannot have shown the recording
    done, mark = run_tool(replayed[0], "-o", tmp_path / "x.png", "--timeout", "0")
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"screenshot: {replayed[0]}: "), lines
    assert not (tmp_path / "x.png").exists()
    assert marked(mark) == []


def test_a_missing_recording_is_one_line(tmp_path: Path) -> None:
    done, _ = run_tool(tmp_path / "none.rrd", "-o", tmp_path / "x.png", timeout=HANG)
    assert done.returncode == 2
    assert done.stderr.strip() == f"screenshot: {tmp_path / 'none.rrd'}: no such recording"


@pytest.mark.slow
def test_a_recording_not_made_by_streamplace_is_one_line(tmp_path: Path) -> None:
    import rerun as rr

    rrd = tmp_path / "other.rrd"
    rec = rr.RecordingStream("other")
    rec.save(str(rrd))
    rec.log("points", rr.Points2D([[0.0, 0.0]]))
    rec.flush()
    rec.disconnect()
    done, _ = run_tool(rrd, "-o", tmp_path / "x.png", timeout=HANG)
    assert done.returncode == 1
    assert done.stderr.strip() == f"screenshot: {rrd}: not a streamplace recording (no truth track)"
