"""The training set: the tiny images of the labelled frames of MCAP logs, with their rooms.

Frames are streamed (:func:`streamplace.logs.iter_frames`) and each JPEG is
decoded straight into its tiny image (thesis §3.2): memory grows with the 768 floats per
frame, never with the JPEGs.

What a log must hold to be trained on (a :class:`~streamplace.errors.RecordingError`
naming the log, and the frame where there is one, otherwise):

- frames of one lab, unless rooms of the same name are merged (the CR of one lab is not
  the CR of another);
- when its metadata states a label set (``pack`` writes the labels of its frames), exactly
  the labels of its frames: a frame labelled outside the set, or a label of the set that
  no frame has, means the log was altered or made by another tool, and either its labels
  or its set is wrong;
- frames at least 32x24, the tiny image itself (:mod:`streamplace.jpeg`'s frame sizes);
- each frame once: a frame of the same sequence and capture time as one already read (a
  copy of a log, a log packed twice over) would count twice.

:func:`rare_rooms` finds the rooms that would become a class on a single frame; training
warns of them (one frame is one view of a room, not a room).
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from streamplace.atomic import same_file
from streamplace.bags.direct import RecordingLog
from streamplace.classifier.features import TINY_PIXELS, tiny_image
from streamplace.errors import DatasetError, RecordingError, StreamplaceWarning
from streamplace.jpeg import check_frame_size
from streamplace.logs import (
    LogFrame,
    check_log,
    frames_stated,
    is_results_log,
    iter_frames,
    label_set_stated,
    read_metadata,
)

if TYPE_CHECKING:
    from streamplace.bags.importer import ImportConfig

#: What training reads: a streamplace log, or a recording read directly.
Input = Path | RecordingLog


@dataclass(frozen=True, eq=False)
class TrainingSet:
    """The tiny images of the labelled frames of some logs, with their rooms."""

    pixels: NDArray[np.float32]  #: (N, 768) float32, 0..255
    rooms: tuple[str, ...]  #: the room of each row (PlaceLabel.room, e.g. "2PO1")
    sequences: tuple[str, ...]  #: the "<lab>/<sequence>" of each row
    skipped: int  #: frames without a label
    #: capture time of each row, ns (rows of one sequence are in time order)
    times_ns: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    #: the wheel odometry (x, y) at each row, NaN where the log has none
    odometry: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    #: the log each row was read from (empty for a set not read from logs)
    logs: tuple[Path, ...] = ()
    #: the map pose (x, y, yaw) of each row, NaN where the frame has none of its own: a
    #: recording's frame whose pose is its odometry, or (0, 0, 0) (streamplace.bags.frames)
    poses: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))


@dataclass(frozen=True)
class ReadOptions:
    """How training reads its inputs: ``merge_labs`` merges rooms of the same name across
    labs (:func:`read_training_set`); ``recording`` says how a robot's own recording among
    them is read (:func:`open_inputs`)."""

    merge_labs: bool = False
    recording: ImportConfig | None = None


def expand_logs(paths: Sequence[Path], *, recordings: bool = False) -> list[Path]:
    """Log files, with each folder replaced by its ``*.mcap`` files in name order. A
    recording folder (a rosbag2 one, or one of ROS 1 ``.bag`` files) is one input, as it is, with
    ``recordings`` (the caller reads them, :func:`open_inputs`); else it is refused as
    such (:class:`~streamplace.errors.ForeignLogError`)."""
    out: list[Path] = []
    from streamplace.bags.kinds import ros1_files

    for path in paths:
        if path.is_dir() and ((path / "metadata.yaml").is_file() or ros1_files(path)):
            if not recordings:
                check_log(path)  # says what it is, and how to pack it
            out.append(path)
        elif path.is_dir():
            found = sorted(path.glob("*.mcap"))
            if not found:
                raise RecordingError(f"{path}: folder holds no .mcap logs")
            out.extend(found)
        else:
            out.append(path)
    return out


def open_inputs(paths: Sequence[Path], recording: ImportConfig | None = None) -> list[Input]:
    """``paths`` as training inputs: each robot's own recording read directly, as
    ``recording`` says (:class:`~streamplace.bags.direct.RecordingLog`: the frames of the
    log ``pack`` would write from it), each streamplace log as it is."""
    from streamplace.bags.kinds import recording_kind

    kinds = [recording_kind(p) if p.exists() else None for p in paths]
    return [
        p if k is None else RecordingLog([p], recording, kind=k)
        for p, k in zip(paths, kinds, strict=True)
    ]


class _Rows:
    """A float32 (N, D) array that grows by doubling, so appends are amortized O(D)."""

    def __init__(self, width: int) -> None:
        self._data = np.empty((1024, width), dtype=np.float32)
        self._n = 0

    def append(self, row: NDArray[np.float32]) -> None:
        if self._n == self._data.shape[0]:
            grown = np.empty((2 * self._n, self._data.shape[1]), dtype=np.float32)
            grown[: self._n] = self._data
            self._data = grown
        self._data[self._n] = row
        self._n += 1

    def array(self) -> NDArray[np.float32]:
        return np.ascontiguousarray(self._data[: self._n])


def unique_logs(logs: Sequence[Input]) -> list[Input]:
    """``logs`` without repeats (the same file given twice, by any path), first one kept;
    a repeat is said with a :class:`~streamplace.errors.StreamplaceWarning`."""
    out: list[Input] = []
    for given in logs:
        path = _path(given)
        first = next((p for p in out if same_file(_path(p), path)), None)
        if first is not None:
            warnings.warn(
                StreamplaceWarning(
                    f"{path}: the same log as {_path(first)}, given twice; reading it once"
                ),
                stacklevel=2,
            )
            continue
        out.append(given)
    return out


def _path(given: Input) -> Path:
    return given.paths[0] if isinstance(given, RecordingLog) else Path(given)


def read_training_set(
    logs: Sequence[Input], *, progress: bool = False, merge_labs: bool = False
) -> TrainingSet:
    """Stream the frames of ``logs`` (logs, and recordings :func:`open_inputs` opened) into
    tiny images; frames without a label are skipped.

    A room is known by its lab and its name: frames of more than one lab are refused (the
    CR of one lab is not the CR of another) unless ``merge_labs``, which merges rooms of
    the same name. A log given twice is read once, with a warning."""
    try:
        return _read(logs, progress, merge_labs)
    finally:
        for given in logs:  # a recording is open until read: one never read is closed
            if isinstance(given, RecordingLog):
                given.close()


def _read(logs: Sequence[Input], progress: bool, merge_labs: bool) -> TrainingSet:
    collected = _Collected(merge_labs)
    for given in unique_logs(logs):
        path, stated, frames, total = _opened(given)
        seen: set[str] = set()
        bar = tqdm(
            frames,
            total=total,
            desc=f"reading {path.name}",
            unit="frame",
            disable=not progress,
            leave=False,
        )
        for frame in bar:
            if frame.label is None:
                collected.skipped += 1
                continue
            seen.add(frame.label.text)
            collected.add(frame, path)
        unseen = sorted(stated - seen) if stated is not None else []
        if unseen:
            raise RecordingError(
                f"{path}: the log's label set holds {unseen[0]}, but no frame is labelled "
                f"{unseen[0]} (labels of its frames: {sorted(seen)})"
            )
    return collected.training_set()


def _opened(given: Input) -> tuple[Path, set[str] | None, Iterator[LogFrame], int | None]:
    """An input's name, the label set its metadata states (None: none), its frames (lazily)
    and how many it says it holds (None: it does not say)."""
    if isinstance(given, RecordingLog):
        return Path(given.name), None, given.frames(), given.frames_stated
    metadata = read_metadata(given)  # one scan of the file, for frames and count
    if is_results_log(metadata):
        raise RecordingError(
            f"{given}: a results log (replay -o), not a recording; train reads the "
            "logs that pack writes"
        )
    stated = label_set_stated(given, metadata)
    return given, stated, iter_frames(given, metadata), frames_stated(metadata)


@dataclass
class _Collected:
    """The labelled frames read so far, as the rows of a :class:`TrainingSet`, and what
    each new one is checked against: the labs read (with the first log holding each) and
    each frame read (its sequence and time, with its log and index there)."""

    merge_labs: bool
    skipped: int = 0
    rows: _Rows = field(default_factory=lambda: _Rows(TINY_PIXELS))
    rooms: list[str] = field(default_factory=list)
    sequences: list[str] = field(default_factory=list)
    times: list[int] = field(default_factory=list)
    odometry: list[tuple[float, float]] = field(default_factory=list)
    poses: list[tuple[float, float, float]] = field(default_factory=list)
    sources: list[Path] = field(default_factory=list)
    labs: dict[str, Path] = field(default_factory=dict)
    read: dict[tuple[str, int], tuple[Path, int]] = field(default_factory=dict)

    def add(self, frame: LogFrame, path: Path) -> None:
        """The labelled ``frame`` of the log at ``path``, checked (module docstring)."""
        assert frame.label is not None
        self._check_lab(frame, path)
        self._check_once(frame, path)
        source = f"{path} frame {frame.index}"
        try:
            check_frame_size(frame.jpeg, source)
        except DatasetError as exc:
            raise RecordingError(str(exc)) from None
        self.rows.append(tiny_image(frame.jpeg, source=source).reshape(TINY_PIXELS))
        self.rooms.append(frame.label.room)
        self.sequences.append(frame.sequence)
        self.sources.append(path)
        self.times.append(frame.log_time_ns)
        self.odometry.append(
            (frame.odom.x, frame.odom.y) if frame.odom is not None else (math.nan, math.nan)
        )
        own = frame.map_pose
        self.poses.append((math.nan,) * 3 if own is None else (own.x, own.y, own.yaw))

    def _check_lab(self, frame: LogFrame, path: Path) -> None:
        lab = frame.sequence.split("/", 1)[0]
        if lab in self.labs:
            return
        self.labs[lab] = path
        if len(self.labs) > 1 and not self.merge_labs:
            first, other = next(iter(self.labs.items()))
            raise RecordingError(
                f"{path}: frames of lab {lab!r}, but {other} holds lab {first!r}; "
                "rooms of different labs are different classes: train one lab at a "
                "time, or pass {merge_labs} to merge rooms of the same name",
                "merge_labs",
            )

    def _check_once(self, frame: LogFrame, path: Path) -> None:
        key = (frame.sequence, frame.log_time_ns)
        if key in self.read:
            log, index = self.read[key]
            raise RecordingError(
                f"{path}: frame {frame.index} ({frame.sequence} at {frame.log_time_ns} ns) "
                f"was read already, as frame {index} of "
                + ("this log" if log == path else f"{log} (is one log a copy of the other?)")
                + "; a frame trained on twice weighs double"
            )
        self.read[key] = (path, frame.index)

    def training_set(self) -> TrainingSet:
        return TrainingSet(
            self.rows.array(),
            tuple(self.rooms),
            tuple(self.sequences),
            self.skipped,
            np.array(self.times, dtype=np.int64),
            np.array(self.odometry, dtype=np.float64).reshape(-1, 2),
            tuple(self.sources),
            np.array(self.poses, dtype=np.float64).reshape(-1, 3),
        )


def rare_rooms(data: TrainingSet) -> list[tuple[str, Path | None]]:
    """The rooms of ``data`` with a single labelled frame, by name, each with the log that
    frame was read from (None when ``data`` does not say)."""
    counts = Counter(data.rooms)
    logs = data.logs if len(data.logs) == len(data.rooms) else (None,) * len(data.rooms)
    return sorted(
        (room, log) for room, log in zip(data.rooms, logs, strict=True) if counts[room] == 1
    )
