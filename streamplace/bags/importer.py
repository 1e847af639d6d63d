"""``pack`` of a robot's own recording: its frames (:mod:`.frames`) written as a streamplace
log, so that ``train``, ``evaluate``, ``check`` and ``replay`` read it as any other.

The log holds one sequence: ``<lab>/<sequence>`` (the lab defaults to the recording's name,
the sequence to ``seq1_cloudy1``: give COLD's form ``seq<N>_<condition><K>`` to place the
drive in the thesis protocol), dataset ``ros``, the source recording, and in the log record
the topics used. Frames keep their times; frames without a label are packed unlabelled
(replayed and shown, counted in no accuracy). Odometry is the recording's, at its own times.
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from streamplace.atomic import refuse_inputs, refuse_link
from streamplace.bags.frames import BagFrame, JoinCounts, Topics, choose_topics, iter_bag_frames
from streamplace.bags.messages import BagMessage, PoseReading, TextReading
from streamplace.bags.rooms import RoomInterval
from streamplace.bags.source import Source
from streamplace.cold import CONDITIONS, PlaceLabel, Pose
from streamplace.cold.names import SEQUENCE_RE
from streamplace.errors import RecordingError, UsageError
from streamplace.jpeg import check_frame_size, check_jpeg
from streamplace.logs import FrameRecord, SequenceMeta, create_log


@dataclass(frozen=True)
class ImportConfig:
    """How a recording is read into a log."""

    image_topic: str | None = None  #: None: the recording's only image topic
    pose_topic: str | None = None  #: None: the only map-pose topic, if any
    odom_topic: str | None = None  #: None: the only odometry topic, if any
    label_topic: str | None = None  #: a std_msgs/String topic of room labels; never guessed
    labels: Path | None = None  #: a ROOMS.csv of the drive (instead of a label topic)
    time: str = "log"  #: a frame's time: "log" (the recording's) or "header" (header.stamp)
    lab: str | None = None  #: the log's lab name; None: the recording's file or folder name
    sequence: str = "seq1_cloudy1"  #: the sequence name, COLD's form
    start: float | None = None  #: seconds from the recording's first message to start at
    end: float | None = None  #: seconds from it to stop at (exclusive)
    max_frames: int | None = None  #: at most this many frames

    def __post_init__(self) -> None:
        if self.time not in ("log", "header"):
            raise UsageError(f"--time {self.time}: give log or header")
        if self.labels is not None and self.label_topic is not None:
            raise UsageError("give --labels or --label-topic, not both")
        if SEQUENCE_RE.match(self.sequence) is None:
            raise UsageError(
                f"--sequence {self.sequence}: not COLD's seq<N>_<condition><K> "
                f"(condition one of {', '.join(CONDITIONS)}), e.g. seq1_cloudy1"
            )
        if self.start is not None and self.end is not None and self.end <= self.start:
            raise UsageError(f"--end {self.end} is not after --start {self.start}")


@dataclass(frozen=True)
class ImportReport:
    output: Path
    frames: int
    labelled: int
    topics: Topics
    counts: JoinCounts = field(default_factory=JoinCounts)
    bytes: int = 0


def import_recording(
    paths: Sequence[Path],
    output: Path,
    config: ImportConfig = ImportConfig(),  # frozen: one shared default is safe
    *,
    force: bool = False,
    progress: bool = False,
) -> ImportReport:
    """Pack the recording ``paths`` into the streamplace log ``output`` (module docstring)."""
    from streamplace.bags.rooms import read_rooms
    from streamplace.bags.source import open_source

    paths = [Path(p) for p in paths]
    refuse_inputs(Path(output), [*paths, config.labels])
    refuse_link(Path(output))
    rooms = read_rooms(config.labels) if config.labels is not None else None
    with open_source(paths) as source:
        topics = choose_topics(
            source.name,
            source.topics,
            image=config.image_topic,
            pose=config.pose_topic,
            odom=config.odom_topic,
            label=config.label_topic,
        )
        counts = JoinCounts()
        odometry: deque[tuple[int, Pose]] = deque()
        start_ns = source.start_ns
        frames = _clipped(
            source.name,
            iter_bag_frames(
                source.name,
                _capture_odometry(source.messages(topics.all()), topics.odom, odometry),
                topics,
                start_ns=start_ns,
                rooms=rooms,
                time=config.time,
                counts=counts,
            ),
            config,
            start_ns,
        )
        total = next((t.messages for t in source.topics if t.name == topics.image), None)
        bar = tqdm(
            frames, total=total, desc="packing", unit="frame", disable=not progress, leave=False
        )
        lab = config.lab or _name(paths[0])
        match = SEQUENCE_RE.match(config.sequence)
        assert match is not None  # checked by the config
        part = _part(source, topics, rooms)
        meta = SequenceMeta("ros", lab, config.sequence, match["cond"], part, source.name)
        with create_log(output, force=force, inputs=paths) as writer:
            written = writer.add_stream(meta, _merged(bar, odometry))
            if written == 0:
                raise RecordingError(f"{source.name}: no frames on {topics.image} to pack")
            writer.add_record(
                IMPORT_METADATA, _import_doc(source.name, source.kind, topics, config)
            )
    return ImportReport(
        Path(output), counts.frames, counts.labelled, topics, counts, Path(output).stat().st_size
    )


#: The metadata record of a log packed from a recording: where from, and how.
IMPORT_METADATA = "streamplace.import"


def _import_doc(name: str, kind: str, topics: Topics, config: ImportConfig) -> dict[str, str]:
    return {
        "source": name,
        "kind": kind,
        "topics": json.dumps(
            {"image": topics.image, "pose": topics.pose, "odom": topics.odom, "label": topics.label}
        ),
        "labels": "" if config.labels is None else str(config.labels),
        "time": config.time,
    }


def _part(source: Source, topics: Topics, rooms: Sequence[RoomInterval] | None) -> str:
    """The COLD part of the drive's labels ("" when they have none): one part, since COLD's
    parts A and B are different rooms; the label topic is read once for it (text only)."""
    if rooms is not None:
        texts = {r.room for r in rooms}
    elif topics.label is not None:
        texts = {
            m.value.text.strip()
            for m in source.messages([topics.label])
            if isinstance(m.value, TextReading)
        }
    else:
        return ""
    parts = set()
    for text in texts:
        try:
            parts.add(PlaceLabel.parse(text).part)
        except ValueError:
            continue  # said when the frames are read (packed unlabelled)
    if len(parts) > 1:
        raise RecordingError(
            f"{source.name}: labels of parts {' and '.join(sorted(p or 'none' for p in parts))} "
            "in one drive; COLD's parts are different rooms: label one part a drive"
        )
    return parts.pop() if parts else ""


def _name(path: Path) -> str:
    """A lab name from a recording's path: its folder's or file's name without suffix."""
    return (path.name if path.is_dir() else path.stem) or "ros"


def _capture_odometry(
    messages: Iterator[BagMessage], topic: str | None, into: deque[tuple[int, Pose]]
) -> Iterator[BagMessage]:
    """``messages``, each odometry reading on ``topic`` also put ``into`` the queue."""
    for msg in messages:
        if topic is not None and msg.topic == topic and isinstance(msg.value, PoseReading):
            into.append((msg.log_time_ns, Pose(msg.value.x, msg.value.y, msg.value.yaw)))
        yield msg


def _merged(
    frames: Iterator[BagFrame], odometry: deque[tuple[int, Pose]]
) -> Iterator[FrameRecord | tuple[int, Pose]]:
    """Frames as records, each preceded by the odometry read up to its time."""
    for frame in frames:
        while odometry and odometry[0][0] <= frame.time_ns:
            yield odometry.popleft()
        yield FrameRecord(frame.time_ns, frame.jpeg, frame.pose, frame.label, "")
    yield from odometry


def _clipped(
    name: str, frames: Iterator[BagFrame], config: ImportConfig, start_ns: int
) -> Iterator[BagFrame]:
    """The frames inside ``--start``/``--end`` (seconds from the recording's first
    message), at most ``--max-frames``; each one packed is checked as pack checks a COLD
    frame (a complete JPEG, at least the tiny image)."""
    kept = 0
    for frame in frames:
        t = (frame.time_ns - start_ns) / 1e9
        if config.start is not None and t < config.start:
            continue
        if config.end is not None and t >= config.end:
            return
        if config.max_frames is not None and kept >= config.max_frames:
            return
        check_jpeg(frame.jpeg, f"{name} frame {frame.index}")
        check_frame_size(frame.jpeg, f"{name} frame {frame.index}")
        kept += 1
        yield frame
