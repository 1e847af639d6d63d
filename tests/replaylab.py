"""Builders of a small labelled log of two drives through three rooms, and a small model trained on
another drive of the same rooms: fast, but a real DBN, softmax and calibration."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from streamplace.cold import PlaceLabel, Pose
from streamplace.logs import FrameRecord, SequenceMeta, create_log

if TYPE_CHECKING:
    from streamplace.cli.replay import ReplayRequest

ROOMS = ("CR-A", "1PO1-A", "KT-A")
T0 = 1_150_000_123_456_789_000
STEP_NS = 204_000_000
#: The room of each frame of a drive: runs, as a robot drives room to room.
ROUTE = [0] * 30 + [1] * 25 + [0] * 20 + [2] * 25 + [0] * 20


def room_jpeg(room: int, i: int, rng: np.random.Generator, noise: float = 25.0) -> bytes:
    """A 160x120 JPEG whose stripes depend on the room, with noise (so frames err)."""
    yy, xx = np.mgrid[0:120, 0:160]
    base = 128 + 90 * np.sin((xx * (room + 1) + yy * (2 - room)) / 12.0 + 0.05 * i)
    img = np.clip(base + rng.normal(0, noise, base.shape), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", np.dstack([img] * 3), [cv2.IMWRITE_JPEG_QUALITY, 85])
    assert ok
    return buf.tobytes()


def drive(seed: int, start_ns: int, route: list[int] = ROUTE) -> Iterator[FrameRecord]:
    rng = np.random.default_rng(seed)
    for i, room in enumerate(route):
        t = start_ns + i * STEP_NS
        yield FrameRecord(
            t,
            room_jpeg(room, i, rng),
            Pose(0.1 * i, 0.0, 0.0),
            PlaceLabel.parse(ROOMS[room]),
            f"t{i}.jpeg",
        )


def odometry(start_ns: int, n: int) -> list[tuple[int, Pose]]:
    return [(start_ns + i * STEP_NS, Pose(0.1 * i, 0.0, 0.0)) for i in range(n)]


def write_log(path: Path, drives: list[tuple[str, int, int]]) -> Path:
    """A log of drives (sequence name, seed, start time)."""
    with create_log(path) as writer:
        for name, seed, start in drives:
            meta = SequenceMeta("COLD twin", "saarbruecken", name, "cloudy", "A", "test")
            writer.add_sequence(meta, list(drive(seed, start)), odometry(start, len(ROUTE)))
    return path


def as_command(request: ReplayRequest) -> int:
    """``run_replay_command(request)`` as the command line runs it: an error names the
    options of the fields it is about (``--image-topic``), as a user reads it."""
    import click

    from streamplace.cli.replay import replay_command, run_replay_command

    with click.Context(replay_command):
        return run_replay_command(request)
