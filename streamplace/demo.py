"""``streamplace demo``: the main job end to end on data the demo makes itself."""

from __future__ import annotations

from pathlib import Path

import click
import cv2
import numpy as np

from streamplace.cold import Pose, format_image_name, format_places_line
from streamplace.info import format_summary, summarize
from streamplace.pack import pack


def _write_sequence(seq_dir: Path, frames: int, seed: int) -> None:
    """A COLD-layout sequence of simple frames: a stand-in until the twin renders scenes."""
    rng = np.random.default_rng(seed)
    (seq_dir / "std_cam").mkdir(parents=True, exist_ok=True)
    (seq_dir / "localization").mkdir(exist_ok=True)
    t0 = 1_700_000_000_000_000_000
    lines = []
    for i in range(frames):
        stamp = t0 + i * 204_000_000
        pose = Pose(0.08 * i, 0.0, 0.0)
        label = "CR-A" if i < frames // 2 else "PA-A"
        base = rng.integers(0, 256, size=(3, 4, 3), dtype=np.uint8)
        img = cv2.resize(base, (640, 480), interpolation=cv2.INTER_CUBIC)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 85])
        assert ok
        name = format_image_name(stamp, pose)
        (seq_dir / "std_cam" / name).write_bytes(buf.tobytes())
        lines.append(format_places_line(name, label) + "\n")
    (seq_dir / "localization" / "places.lst").write_text("".join(lines))


def run_demo(workdir: Path, *, frames: int = 50, seed: int = 0) -> int:
    seq_dir = workdir / "demo" / "seq1_cloudy1"
    if not (seq_dir / "localization" / "places.lst").exists():
        _write_sequence(seq_dir, frames, seed)
    log = workdir / "demo.mcap"
    report = pack([seq_dir], log, force=True)
    click.echo(f"packed {report.frames} frames into {log}")
    click.echo(format_summary(summarize(log)))
    return 0
