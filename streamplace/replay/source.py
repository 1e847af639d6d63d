"""Reading the frames of a replay's inputs: lazily, in log order, clipped, and tolerant of a
truncated log (every complete frame is replayed, then the truncation is reported).

An input is a streamplace log (:class:`LogInput`) or a robot's own recording read directly
(:class:`RecordingInput`: a ROS 1 ``.bag``, a rosbag2 folder or file, a Foxglove MCAP of
another tool), whose frames are those of the log ``pack`` would write from it
(:mod:`streamplace.bags.direct`). :func:`open_input` tells them apart. Both give
:class:`~streamplace.logs.LogFrame` s; the replay does not know which it reads.

Times are message times. ``start``/``end`` are seconds from the first frame of each input,
as ``pack --start/--end`` are seconds from the first frame of each sequence.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from streamplace.errors import ConfigError, ForeignLogError, RecordingError, TruncatedLogError
from streamplace.logs import (
    IMAGE_TOPIC,
    LABEL_TOPIC,
    ODOM_TOPIC,
    POSE_TOPIC,
    SEQUENCE_METADATA,
    LogFrame,
    RawMessage,
    Recovery,
    check_log,
    decode_frames,
    iter_raw,
    read_metadata,
)
from streamplace.logs import frames_stated as stated_frames
from streamplace.replay.frames import DriveStart, Metadata
from streamplace.replay.inputs import check_format, in_order, label_rooms

if TYPE_CHECKING:
    from streamplace.bags.direct import RecordingLog
    from streamplace.bags.importer import ImportConfig


@dataclass(frozen=True)
class Clip:
    """Which frames of each log to replay."""

    start: float | None = None  #: seconds from the log's first frame; None: from the start
    end: float | None = None  #: seconds from the log's first frame; None: to the end
    max_frames: int | None = None  #: at most this many frames in all; None: no limit

    def __post_init__(self) -> None:
        for name in ("start", "end"):
            value = getattr(self, name)
            if value is not None and not (value >= 0 and value < float("inf")):
                raise ConfigError(
                    f"{{{name}}} must be a finite number of seconds >= 0, got {value}", name
                )
        if self.start is not None and self.end is not None and self.end <= self.start:
            raise ConfigError(
                f"{{end}} ({self.end}) must be after {{start}} ({self.start})", "end", "start"
            )
        if self.max_frames is not None and self.max_frames < 1:
            raise ConfigError(
                f"{{max_frames}} must be at least 1, got {self.max_frames}", "max_frames"
            )


@dataclass
class LogStatus:
    """What reading one log met: filled in as its frames are read."""

    path: Path
    truncated: str | None = None  #: why reading stopped early, when the file is damaged
    frames: int = 0  #: frames read (after clipping)
    messages: int = 0  #: a log's messages read of the topics a replay reads (a recording: 0)
    images: int = 0  #: of which on the image topic
    poses: int = 0  #: of which on the pose topic
    skipped: int = 0  #: frames replayed whose JPEG does not decode
    first_skipped: str | None = None  #: the first of them and why
    #: the drives ("<lab>/<sequence>") localized on the model's map of their lab
    localized: list[str] = field(default_factory=list)


def log_metadata(path: Path) -> list[tuple[str, dict[str, str]]]:
    """A log's metadata records, read once per replay; none for a damaged or truncated log
    (reading its frames says what is wrong)."""
    try:
        return read_metadata(path)
    except ForeignLogError:
        raise  # another tool's recording: say so, and how to pack it
    except RecordingError:
        return []


def open_frames(
    path: Path,
    image_topic: str,
    status: LogStatus,
    metadata: list[tuple[str, dict[str, str]]],
) -> Iterator[LogFrame]:
    """The frames of one log, lazily, in log order. A truncated log yields every complete
    frame; ``status.truncated`` then says where it stopped. ``metadata``: the log's records,
    as :func:`log_metadata` read them."""
    topics = [image_topic, POSE_TOPIC, LABEL_TOPIC, ODOM_TOPIC]
    try:
        check_log(path)
    except TruncatedLogError:
        yield from _recover(path, image_topic, topics, status)
        return
    raw = _renamed(iter_raw(path, topics), image_topic, status)
    yield from decode_frames(path, in_order(path, raw), metadata)


def _renamed(
    messages: Iterator[RawMessage], image_topic: str, status: LogStatus
) -> Iterator[RawMessage]:
    """The messages with ``image_topic`` presented as the standard image topic, counted in
    ``status`` (``messages`` are read from ``image_topic`` and the other frame topics only,
    so the standard image topic is among them only when it is the one asked for)."""
    for msg in messages:
        status.messages += 1
        if msg.topic == image_topic:
            status.images += 1
            yield msg if msg.topic == IMAGE_TOPIC else msg._replace(topic=IMAGE_TOPIC)
        else:
            status.poses += msg.topic == POSE_TOPIC
            yield msg


def _recover(
    path: Path, image_topic: str, topics: list[str], status: LogStatus
) -> Iterator[LogFrame]:
    recovery = Recovery(path)
    wanted = set(topics)
    raw = (m for m in recovery.messages() if m.topic in wanted)
    yield from decode_frames(path, in_order(path, _renamed(raw, image_topic, status)))
    status.truncated = recovery.stopped or "no footer"


def clipped(frames: Iterator[LogFrame], clip: Clip, budget: int | None) -> Iterator[LogFrame]:
    """The frames of one log inside ``clip``'s time window, at most ``budget`` of them."""
    first: int | None = None
    taken = 0
    for frame in frames:
        if budget is not None and taken >= budget:
            return
        if first is None:
            first = frame.log_time_ns
        offset = (frame.log_time_ns - first) / 1e9
        if clip.start is not None and offset < clip.start:
            continue
        if clip.end is not None and offset >= clip.end:
            return
        taken += 1
        yield frame


class LogInput:
    """A streamplace log to replay; its metadata is read once, here, and a results log or a
    newer format is refused (:func:`~streamplace.replay.inputs.check_format`)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.name = str(path)  #: how the replay names it (its results log too)
        self.metadata: Metadata = log_metadata(self.path)
        check_format(self.path, self.metadata)

    @property
    def frames_stated(self) -> int | None:
        return stated_frames(self.metadata)

    def label_rooms(self) -> set[str] | None:
        return label_rooms(self.path, self.metadata)

    def drive_start(self) -> DriveStart:
        """Where its drive starts: the first message of the recording it was packed from
        (its ``streamplace.import`` record), and its sequence's COLD part."""
        from streamplace.bags.importer import IMPORT_METADATA

        start = dict(self.metadata).get(IMPORT_METADATA, {}).get("start_ns", "")
        parts = {doc.get("part", "") for name, doc in self.metadata if name == SEQUENCE_METADATA}
        return DriveStart(
            int(start) if start.isdigit() else None, parts.pop() if len(parts) == 1 else ""
        )

    def frames(self, image_topic: str, status: LogStatus) -> Iterator[LogFrame]:
        return open_frames(self.path, image_topic, status, self.metadata)

    def notes(self) -> list[str]:
        return []

    def close(self) -> None:
        pass  # nothing is held open between reads


class RecordingInput:
    """A robot's own recording to replay, read directly (:mod:`streamplace.bags.direct`);
    its topics and labels are chosen as ``config`` says (``config.image_topic`` for its
    camera, never the replay's ``image_topic``, which names a log's)."""

    def __init__(self, path: Path, config: ImportConfig | None = None, *, kind: str) -> None:
        from streamplace.bags.direct import RecordingLog

        self.path = Path(path)
        self.recording: RecordingLog = RecordingLog([self.path], config, kind=kind)
        self.name = self.recording.name
        self.metadata: Metadata = []

    @property
    def frames_stated(self) -> int | None:
        return self.recording.frames_stated

    def label_rooms(self) -> set[str] | None:
        return self.recording.label_rooms()

    def drive_start(self) -> DriveStart:
        """Where its drive starts: its first message, and its labels' COLD part."""
        return DriveStart(self.recording.start_ns, self.recording.part)

    def frames(self, image_topic: str, status: LogStatus) -> Iterator[LogFrame]:
        """Its frames (``status``'s message counts are a log's: its topics were checked as
        it was opened)."""
        return self.recording.frames()

    def notes(self) -> list[str]:
        """What reading its frames met that a user is told (once they are read)."""
        return [f"{self.name}: {line}" for line in self.recording.notes]

    def close(self) -> None:
        """Close the recording if it was never read (:meth:`RecordingLog.close`)."""
        self.recording.close()


ReplayInput = LogInput | RecordingInput


def input_path(given: Path | ReplayInput) -> Path:
    """The path of an input, given as a path or opened."""
    return given.path if isinstance(given, (LogInput, RecordingInput)) else Path(given)


def open_input(path: Path | ReplayInput, recording: ImportConfig | None = None) -> ReplayInput:
    """``path`` as an input: a recording (``recording``: how to read it; None: its only
    image topic, no labels) or else a streamplace log. An input already open is itself."""
    if isinstance(path, (LogInput, RecordingInput)):
        return path
    from streamplace.bags.kinds import recording_kind

    kind = recording_kind(Path(path)) if Path(path).exists() else None
    if kind is not None:
        return RecordingInput(Path(path), recording, kind=kind)
    return LogInput(Path(path))


@contextmanager
def opened_inputs(
    logs: Sequence[Path | ReplayInput], recording: ImportConfig | None = None
) -> Iterator[list[ReplayInput]]:
    """The inputs of a replay, each opened once (:func:`open_input`: its metadata read, a
    recording's topics chosen), and closed on the way out (a recording is open until read:
    one never read is closed)."""
    inputs: list[ReplayInput] = []
    try:
        for x in logs:
            inputs.append(open_input(x, recording))
        yield inputs
    finally:
        for source in inputs:
            source.close()
