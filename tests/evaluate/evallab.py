"""A small synthetic lab for the evaluate tests: runs of one path through three rooms under
two conditions, one log each (or several in one log), made at run time."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np

from streamplace.classifier.configs import FineTuneConfig
from streamplace.cold import PlaceLabel, Pose
from streamplace.evaluate import EvaluateConfig
from streamplace.logs import FrameRecord, SequenceMeta, create_log

ROOMS = ("CR-A", "1PO1-A", "KT-A")
T0 = 1_150_000_123_456_789_000
STEP_NS = 204_000_000
#: The room of each frame of a drive: runs, as a robot drives room to room.
ROUTE = [0] * 25 + [1] * 20 + [0] * 15 + [2] * 20 + [0] * 15
#: Small and fast, but a real DBN, softmax, calibration, filter and one baseline.
FAST = EvaluateConfig(
    epochs=(3, 2),
    layers=(32, 16),
    normalizations=("local",),
    baselines=("knn-l1", "pixels-1nn"),
    plots=False,
    fine_tune=FineTuneConfig(max_epochs=5, patience=2),
)


def room_jpeg(room: int, i: int, rng: np.random.Generator, gain: float) -> bytes:
    """A 160x120 JPEG whose stripes depend on the room, with noise (so frames err)."""
    yy, xx = np.mgrid[0:120, 0:160]
    base = 128 + 90 * np.sin((xx * (room + 1) + yy * (2 - room)) / 12.0 + 0.05 * i)
    img = np.clip(gain * base + rng.normal(0, 50.0, base.shape), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", np.dstack([img] * 3), [cv2.IMWRITE_JPEG_QUALITY, 85])
    assert ok
    return buf.tobytes()


#: The map frame of a mapped lab: 1 m along and 0.5 m beside the odometry's.
MAP_OFFSET = (1.0, 0.5)


def drive(
    seed: int, start_ns: int, gain: float, route: Sequence[int] = ROUTE, mapped: bool = False
) -> Iterator[FrameRecord]:
    """The frames of one run; their poses are the odometry's (no map poses) unless
    ``mapped``, then map poses :data:`MAP_OFFSET` off it."""
    rng = np.random.default_rng(seed)
    dx, dy = MAP_OFFSET if mapped else (0.0, 0.0)
    for i, room in enumerate(route):
        yield FrameRecord(
            start_ns + i * STEP_NS,
            room_jpeg(room, i, rng, gain),
            Pose(0.1 * i + dx, dy, 0.0),
            PlaceLabel.parse(ROOMS[room]),
            f"t{i}.jpeg",
        )


def odometry(start_ns: int, frames: int = len(ROUTE)) -> list[tuple[int, Pose]]:
    return [(start_ns + i * STEP_NS, Pose(0.1 * i, 0.0, 0.0)) for i in range(frames)]


#: (sequence, seed, gain): the runs of the lab
RUNS = (("seq1_cloudy1", 1, 1.0), ("seq1_cloudy2", 2, 1.0), ("seq1_night1", 3, 0.6))


def write_log(
    path: Path,
    runs: Sequence[tuple[str, int, float]],
    lab: str = "evallab",
    route: Sequence[int] = ROUTE,
    mapped: bool = False,
) -> Path:
    """One log holding ``runs`` (sequence name, seed, gain), an hour apart, each along
    ``route`` (the room of each frame), with map poses if ``mapped`` (:func:`drive`)."""
    with create_log(path) as writer:
        for k, (name, seed, gain) in enumerate(runs):
            start = T0 + (seed + k) * 3_600 * 10**9
            condition = name.split("_")[1].rstrip("0123456789")
            meta = SequenceMeta("COLD twin", lab, name, condition, "A", "test")
            frames = list(drive(seed, start, gain, route, mapped))
            writer.add_sequence(meta, frames, odometry(start, len(route)))
    return path


def write_lab(folder: Path, mapped: bool = False) -> list[Path]:
    """One log per run of :data:`RUNS` (with map poses if ``mapped``)."""
    folder.mkdir(parents=True, exist_ok=True)
    return [
        write_log(folder / f"{name}.mcap", [(name, seed, gain)], mapped=mapped)
        for name, seed, gain in RUNS
    ]
