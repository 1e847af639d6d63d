"""A small labelled log for the viewer: two drives through three rooms, one corrupt JPEG
(a skipped frame) and a pause (a gap in the log), and a small model trained on another
drive. The same recipe as the replay's lab (tests/replay/conftest.py)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from streamplace.cold import PlaceLabel, Pose
from streamplace.logs import FrameRecord, SequenceMeta, create_log

ROOMS = ("CR-A", "1PO1-A", "KT-A")
T0 = 1_150_000_123_456_789_000
STEP_NS = 204_000_000
ROUTE = [0] * 30 + [1] * 25 + [0] * 20 + [2] * 25 + [0] * 20
CORRUPT = 40  #: the frame of the first drive whose JPEG is cut short
PAUSE = 60  #: the frame of the second drive that comes after a pause
PAUSE_S = 12.0


def room_jpeg(room: int, i: int, rng: np.random.Generator, noise: float = 45.0) -> bytes:
    yy, xx = np.mgrid[0:120, 0:160]
    base = 128 + 90 * np.sin((xx * (room + 1) + yy * (2 - room)) / 12.0 + 0.05 * i)
    img = np.clip(base + rng.normal(0, noise, base.shape), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", np.dstack([img] * 3), [cv2.IMWRITE_JPEG_QUALITY, 85])
    assert ok
    return buf.tobytes()


def times(start_ns: int, n: int, pause_at: int | None) -> list[int]:
    out = []
    for i in range(n):
        extra = int(PAUSE_S * 1e9) if pause_at is not None and i >= pause_at else 0
        out.append(start_ns + i * STEP_NS + extra)
    return out


def drive(
    seed: int, start_ns: int, *, corrupt: int | None = None, pause_at: int | None = None
) -> Iterator[FrameRecord]:
    rng = np.random.default_rng(seed)
    for i, (room, t) in enumerate(zip(ROUTE, times(start_ns, len(ROUTE), pause_at), strict=True)):
        jpeg = room_jpeg(room, i, rng)
        if i == corrupt:
            jpeg = jpeg[:200]
        yield FrameRecord(
            t, jpeg, Pose(0.1 * i, 0.02 * i, 0.01 * i), PlaceLabel.parse(ROOMS[room]), f"t{i}.jpeg"
        )


def write_log(path: Path, drives: list[tuple[str, int, int, int | None, int | None]]) -> Path:
    """A log of drives (sequence name, seed, start time, corrupt frame, pause frame)."""
    with create_log(path) as writer:
        for name, seed, start, corrupt, pause_at in drives:
            meta = SequenceMeta("COLD twin", "saarbruecken", name, "cloudy", "A", "test")
            odom = [
                (t, Pose(0.1 * i, 0.02 * i, 0.01 * i))
                for i, t in enumerate(times(start, len(ROUTE), pause_at))
            ]
            frames = list(drive(seed, start, corrupt=corrupt, pause_at=pause_at))
            writer.add_sequence(meta, frames, odom)
    return path
