"""``pack`` of a robot's own recording: its frames (:mod:`.frames`) written as a streamplace
log, so that ``train``, ``evaluate``, ``check`` and ``replay`` read it as any other.

The log holds one sequence: ``<lab>/<sequence>`` (the lab defaults to the recording's name,
the sequence to ``seq1_cloudy1``: give COLD's form ``seq<N>_<condition><K>`` to place the
drive in the thesis protocol), dataset ``ros``, the source recording, and in the log record
the topics used. Frames keep their times; frames without a label are packed unlabelled
(replayed and shown, counted in no accuracy). Odometry is the recording's, at its own times.

Refused, each in one line and before anything is written where it can be: a window
(``--start``/``--end``, :mod:`.window`) that holds no frame, naming where the frames are
(a ``--start`` past the recording's end, with log times, before any frame is read); a
``ROOMS.csv`` none of whose intervals starts before the recording's end (Unix times written
for seconds from its first message, or another drive's file), naming the recording's span;
a frame whose JPEG is damaged, naming its topic, index and time. Intervals that start after
the recording's end beside others that label it are a note: they label nothing.
"""

from __future__ import annotations

import json
import warnings
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from tqdm import tqdm

from streamplace.atomic import refuse_inputs, refuse_link
from streamplace.bags.frames import BagFrame, JoinCounts, Topics, choose_topics, iter_bag_frames
from streamplace.bags.intervals import RoomInterval
from streamplace.bags.messages import TIMES, BagMessage, PoseReading, TextReading
from streamplace.bags.source import Source
from streamplace.bags.window import Window, window_text
from streamplace.cold import CONDITIONS, PlaceLabel, Pose
from streamplace.cold.names import SEQUENCE_RE
from streamplace.errors import (
    DatasetError,
    RecordingError,
    StreamplaceWarning,
    UsageError,
)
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

    def settings(self) -> dict[str, str | int | float | None]:
        """The fields as JSON values (the labels file as its path's text)."""
        out = asdict(self)
        out["labels"] = None if self.labels is None else str(self.labels)
        return out

    def topics_of(self, source: Source) -> Topics:
        """The topics of ``source`` read: those given here, else its only one of each kind
        (:func:`.frames.choose_topics`)."""
        return choose_topics(
            source.name,
            source.topics,
            image=self.image_topic,
            pose=self.pose_topic,
            odom=self.odom_topic,
            label=self.label_topic,
        )

    def __post_init__(self) -> None:
        if self.time not in TIMES:
            raise UsageError(f"{{time}} {self.time}: give log or header", "time")
        if self.labels is not None and self.label_topic is not None:
            raise UsageError("give {labels} or {label_topic}, not both", "labels", "label_topic")
        if SEQUENCE_RE.match(self.sequence) is None:
            raise UsageError(
                f"{{sequence}} {self.sequence}: not COLD's seq<N>_<condition><K> "
                f"(condition one of {', '.join(CONDITIONS)}), e.g. seq1_cloudy1",
                "sequence",
            )
        if self.start is not None and self.end is not None and self.end <= self.start:
            raise UsageError(
                f"{{end}} {self.end} is not after {{start}} {self.start}", "end", "start"
            )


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
    from streamplace.bags.source import open_source, source_kind

    paths = [Path(p) for p in paths]
    refuse_inputs(Path(output), [*paths, config.labels])
    refuse_link(Path(output))
    rooms = read_rooms(config.labels) if config.labels is not None else None
    with open_source(paths, source_kind(paths, cold=True), cold=True) as source:
        read = read_recording(source, paths, config, rooms, checked=True)
        total = next((t.messages for t in source.topics if t.name == read.topics.image), None)
        bar = tqdm(
            read.records,
            total=total,
            desc="packing",
            unit="frame",
            disable=not progress,
            leave=False,
        )
        with create_log(output, force=force, inputs=paths) as writer:
            written = writer.add_stream(read.meta, bar)
            if written == 0:  # raised inside the block: no file appears, none is replaced
                raise read.window.nothing_packed()
            writer.add_record(
                IMPORT_METADATA,
                _import_doc(source.name, source.kind, read.topics, config, source.start_ns),
            )
    kept = read.window.kept
    return ImportReport(
        Path(output), kept.frames, kept.labelled, read.topics, kept, Path(output).stat().st_size
    )


@dataclass
class RecordingRead:
    """A recording being read as the one sequence of a streamplace log."""

    meta: SequenceMeta  #: the sequence, as the log records it
    topics: Topics  #: the topics read
    #: its frames and odometry readings ``(time, pose)`` in time order, as
    #: :meth:`~streamplace.logs.LogWriter.add_stream` takes them (lazily: read once)
    records: Iterator[FrameRecord | tuple[int, Pose]]
    window: Window  #: what was kept of the frames read, as they are read


def read_recording(
    source: Source,
    paths: Sequence[Path],
    config: ImportConfig,
    rooms: Sequence[RoomInterval] | None,
    *,
    checked: bool,
    part: str | None = None,
) -> RecordingRead:
    """Start reading the open recording ``source`` (of ``paths``) as ``config`` says, its
    rooms from the intervals ``rooms`` (read from ``config.labels``). The topics, the
    window's start and the intervals are checked now; each frame as it is read. With
    ``checked``, each frame's JPEG is decoded to check it is whole, as ``pack`` checks a
    COLD frame; without, neither it nor its size is (the reader does: a replay decodes each
    frame, skips a damaged one with a warning and refuses one under 32x24; training refuses
    either, naming it)."""
    topics = config.topics_of(source)
    _check_start(source, config)
    if rooms is not None and config.labels is not None:
        _check_rooms(config.labels, rooms, source)
    counts = JoinCounts()
    odometry: deque[tuple[int, Pose]] = deque()
    start_ns = source.start_ns
    window = Window(source.name, topics.image, config, start_ns, source.end_ns, checked=checked)
    frames = window.clipped(
        iter_bag_frames(
            source.name,
            _capture_odometry(
                source.messages(topics.all()),
                topics.odom,
                odometry,
                not_before=None if config.start is None else start_ns + int(config.start * 1e9),
            ),
            topics,
            start_ns=start_ns,
            rooms=rooms,
            time=config.time,
            counts=counts,
        ),
        counts,
    )
    lab = config.lab or _name(Path(paths[0]))
    match = SEQUENCE_RE.match(config.sequence)
    assert match is not None  # checked by the config
    part = drive_part(source, topics, rooms) if part is None else part
    meta = SequenceMeta("ros", lab, config.sequence, match["cond"], part, source.name)
    return RecordingRead(meta, topics, _merged(frames, odometry), window)


#: The metadata record of a log packed from a recording: where from, and how.
IMPORT_METADATA = "streamplace.import"


def _import_doc(
    name: str, kind: str, topics: Topics, config: ImportConfig, start_ns: int
) -> dict[str, str]:
    return {
        "source": name,
        "kind": kind,
        "topics": json.dumps(
            {"image": topics.image, "pose": topics.pose, "odom": topics.odom, "label": topics.label}
        ),
        "labels": "" if config.labels is None else str(config.labels),
        "start_ns": str(start_ns),
        "time": config.time,
    }


def drive_part(source: Source, topics: Topics, rooms: Sequence[RoomInterval] | None) -> str:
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
    messages: Iterator[BagMessage],
    topic: str | None,
    into: deque[tuple[int, Pose]],
    *,
    not_before: int | None = None,
) -> Iterator[BagMessage]:
    """``messages``, each odometry reading on ``topic`` also put ``into`` the queue, but
    those before ``not_before`` (the ``--start`` of the window: the log holds no odometry
    before its first frame), so that skipping a long stretch does not fill memory."""
    for msg in messages:
        reading = msg.value
        wanted = topic is not None and msg.topic == topic and isinstance(reading, PoseReading)
        if wanted and (not_before is None or msg.log_time_ns >= not_before):
            assert isinstance(reading, PoseReading)
            into.append((msg.log_time_ns, Pose(reading.x, reading.y, reading.yaw)))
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


def _check_start(source: Source, config: ImportConfig) -> None:
    """A ``--start`` past the recording's last message, with log times: refused before
    any frame is read (with header times a frame's time is not known before it is)."""
    span = (source.end_ns - source.start_ns) / 1e9
    if config.time == "log" and config.start is not None and config.start > span:
        window, fields = window_text(config)
        raise UsageError(
            f"{source.name}: the window {window} holds no frame: the recording "
            f"spans {span:.1f} s (seconds from its first message)",
            *fields,
        )


def _check_rooms(path: Path, rooms: Sequence[RoomInterval], source: Source) -> None:
    """``ROOMS.csv`` against the recording's span: refused when no interval starts before
    its last message (it would label nothing: most likely Unix times written for seconds
    from the first message, or another drive's file); a note for intervals that start
    after it beside others that label it."""
    span = (source.end_ns - source.start_ns) / 1e9
    late = [i for i, r in enumerate(rooms) if r.start_s > span]
    if not late:
        return
    at = f"{path}:{_interval_line(path, late[0])}"
    if len(late) == len(rooms):
        unix = (
            f"; these look like Unix times: its first message is at Unix time "
            f"{source.start_ns / 1e9:.3f}"
            if rooms[0].start_s > _UNIX_LOOKING_S
            else ""
        )
        raise DatasetError(
            f"{at}: every interval starts after the end of {source.name}, which spans "
            f"{span:.1f} s: ROOMS.csv counts seconds from the recording's first message"
            f"{unix}"
        )
    warnings.warn(
        StreamplaceWarning(
            f"{at}: {len(late)} interval(s) from here on start after the end of "
            f"{source.name} ({span:.1f} s from its first message): they label no frame"
        ),
        stacklevel=2,
    )


#: A ``ROOMS.csv`` time beyond this (about three years, in seconds) looks like a Unix time.
_UNIX_LOOKING_S = 1e8


def _interval_line(path: Path, index: int) -> int:
    """The line of ``path`` (a rooms file :func:`.rooms.read_rooms` has read) that holds
    its ``index``-th interval, from 0: blank and comment lines and the header skipped, as
    that reader skips them (0: not found, the file changed meanwhile)."""
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError):
        return 0
    data = [n for n, line in enumerate(lines, 1) if line.strip() and line.strip()[0] != "#"]
    return data[index + 1] if index + 1 < len(data) else 0
