"""A recording's camera frames, joined by time with their pose, odometry and room label.

**Topics** (:func:`choose_topics`). The image topic is the one given (``--image-topic``), or
the recording's only image topic; with none or several, one line lists the image topics
with their types and counts. The pose topic (the map pose: ``PoseStamped``,
``PoseWithCovarianceStamped``, ``foxglove.PoseInFrame``) and the odometry topic
(``nav_msgs/Odometry``) are likewise the one given or the only one of their kind, and may be
absent; a room label topic (``std_msgs/String``) is used only when given, never guessed.
A topic given that is absent, or of another kind, is refused naming its type.

**Joining by time** (:func:`iter_bag_frames`). Real recordings share no per-frame index.
Messages are read in log-time order; a frame's pose, odometry and label are the latest ones
at or before its log time (nearest earlier, not interpolated: the value the robot had when
the frame was taken, never one from its future). A pose or odometry reading older than
:data:`TOLERANCE_S` is too old: the frame has none. A frame without a map pose takes its
odometry as its pose (the map is then the odometry's frame); with neither it takes
(0, 0, 0) and is counted in :attr:`JoinCounts.no_pose`. A frame's time is its log time, or
its ``header.stamp`` with ``time="header"``; frame times must not run backwards
(one line naming both frames).

**Labels.** From ``ROOMS.csv`` intervals (:mod:`.rooms`; seconds from the recording's first
message), from the label topic (each message holds the room from its time on), or none.
A frame outside every interval, or before the first label message, is unlabelled.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from itertools import chain

from streamplace.bags.images import picture_jpeg
from streamplace.bags.intervals import RoomInterval
from streamplace.bags.messages import (
    IMAGE,
    ODOM,
    POSE,
    TEXT,
    BagMessage,
    CompressedPicture,
    PoseReading,
    RawPicture,
    TextReading,
    TopicInfo,
)
from streamplace.bags.rooms import room_at
from streamplace.cold import PlaceLabel, Pose
from streamplace.errors import RecordingError, UsageError

#: A pose or odometry reading older than this (seconds) at a frame is none.
TOLERANCE_S = 1.0

_KIND_NAMES = {IMAGE: "image", POSE: "pose", ODOM: "odometry", TEXT: "label (std_msgs/String)"}
_ARTICLE = {IMAGE: "an", POSE: "a", ODOM: "an", TEXT: "a"}


@dataclass(frozen=True)
class Topics:
    """The topics a recording's frames are read from."""

    image: str
    pose: str | None = None
    odom: str | None = None
    label: str | None = None

    def all(self) -> list[str]:
        return [t for t in (self.image, self.pose, self.odom, self.label) if t is not None]


def choose_topics(
    name: str,
    topics: Sequence[TopicInfo],
    *,
    image: str | None = None,
    pose: str | None = None,
    odom: str | None = None,
    label: str | None = None,
) -> Topics:
    """The topics to read, given or found (module docstring); :class:`UsageError` naming
    ``name`` (the recording) for a choice that cannot be made."""
    return Topics(
        image=_choose(name, topics, IMAGE, image, "image_topic", required=True) or "",
        pose=_choose(name, topics, POSE, pose, "pose_topic"),
        odom=_choose(name, topics, ODOM, odom, "odom_topic"),
        label=_choose(name, topics, TEXT, label, "label_topic", guess=False),
    )


def _choose(
    name: str,
    topics: Sequence[TopicInfo],
    kind: str,
    given: str | None,
    field: str,
    *,
    required: bool = False,
    guess: bool = True,
) -> str | None:
    of_kind = [t for t in topics if t.kind == kind]
    what = _KIND_NAMES[kind]
    if given is not None:
        found = next((t for t in topics if t.name == given), None)
        if found is None:
            raise UsageError(
                f"{name}: no topic {given} ({{{field}}}); its {what} topics: {_listed(of_kind)}",
                field,
            )
        if found.kind != kind:
            raise UsageError(
                f"{name}: {{{field}}} {given} is a {found.msgtype} topic, not {_ARTICLE[kind]} "
                f"{what} topic; "
                f"its {what} topics: {_listed(of_kind)}",
                field,
            )
        return given
    if not guess:
        return None
    if len(of_kind) == 1:
        return of_kind[0].name
    if len(of_kind) > 1:
        raise UsageError(
            f"{name}: {len(of_kind)} {what} topics, give one with {{{field}}}: {_listed(of_kind)}",
            field,
        )
    if required:
        others = ", ".join(f"{t.name} ({t.msgtype})" for t in topics) or "none"
        raise UsageError(
            f"{name}: no image topic (sensor_msgs/Image or CompressedImage, foxglove "
            f"RawImage or CompressedImage); its topics: {others}"
        )
    return None


def _listed(topics: Sequence[TopicInfo]) -> str:
    return ", ".join(f"{t.name} ({t.msgtype}, {t.messages} messages)" for t in topics) or "none"


@dataclass
class JoinCounts:
    """What joining a recording's frames met (filled in as they are read)."""

    frames: int = 0  #: frames yielded
    no_pose: int = 0  #: of which with neither a map pose nor odometry in tolerance
    pose_from_odometry: int = 0  #: of which took the odometry as the pose
    labelled: int = 0  #: of which with a room label
    unknown_labels: dict[str, int] = field(default_factory=dict)  #: label text -> frames


def join_notes(counts: JoinCounts) -> list[str]:
    """What a user is told of the frames ``counts`` counts: those whose pose is the
    odometry's (a note), those with no pose (a warning) and labels that are not COLD room
    labels (a warning each), one line each."""
    notes = []
    if counts.pose_from_odometry:
        notes.append(
            f"note: {counts.pose_from_odometry} frames have no map pose: their pose is the "
            "odometry's"
        )
    if counts.no_pose:
        notes.append(
            f"warning: {counts.no_pose} frames have no pose or odometry within {TOLERANCE_S:g} "
            "s: their pose is (0, 0, 0)"
        )
    for text, n in sorted(counts.unknown_labels.items()):
        notes.append(f"warning: {n} frames labelled {text!r}, not a COLD room label: unlabelled")
    return notes


@dataclass(frozen=True)
class BagFrame:
    """One frame of a recording, joined. Its picture is decoded into JPEG bytes only when
    :attr:`jpeg` is asked for (a frame outside a ``--start/--end`` window never is)."""

    index: int  #: from 0, in time order
    time_ns: int  #: its time (log time, or header stamp)
    picture: CompressedPicture | RawPicture
    where: str  #: the recording, topic and message, for errors
    pose: Pose
    odom: Pose | None
    odom_time_ns: int | None
    label: PlaceLabel | None

    @cached_property
    def jpeg(self) -> bytes:
        """The frame as JPEG bytes (:func:`.images.picture_jpeg`)."""
        return picture_jpeg(self.picture, self.where)


def iter_bag_frames(
    name: str,
    messages: Iterator[BagMessage],
    topics: Topics,
    *,
    start_ns: int,
    rooms: Sequence[RoomInterval] | None = None,
    time: str = "log",
    counts: JoinCounts | None = None,
) -> Iterator[BagFrame]:
    """The frames of ``messages`` (the recording's, on ``topics.all()``, in log-time order)
    joined by time (module docstring). ``start_ns``: the recording's first message time
    (``ROOMS.csv`` counts seconds from it); ``rooms``: the intervals of
    :func:`.rooms.read_rooms`."""
    counts = counts if counts is not None else JoinCounts()
    join = _Join(start_ns, rooms, counts)
    index = 0
    last: tuple[int, int] | None = None  # (index, time) of the previous frame
    per_topic: dict[str, int] = {}
    # An image waits until the log time moves on: a pose, odometry reading or label stored
    # after it at the same log time is still "at or before" its time.
    pending: tuple[CompressedPicture | RawPicture, int, int, str] | None = None
    for msg in chain(messages, [None]):  # None: the end, which lets the last image go
        image = msg is not None and msg.topic == topics.image
        if pending is not None and (msg is None or image or msg.log_time_ns > pending[1]):
            # its time has passed, or another image came (it has all it will get)
            frame = join.frame(index, *pending)
            pending = None
            yield frame
            counts.frames += 1
            counts.labelled += frame.label is not None
            last = (index, frame.time_ns)
            index += 1
        if msg is None:
            break
        number = per_topic[msg.topic] = per_topic.get(msg.topic, -1) + 1
        value = msg.value
        if join.keep(msg, topics):
            continue
        if msg.topic != topics.image or not isinstance(value, (CompressedPicture, RawPicture)):
            continue
        where = f"{name}: {msg.topic} message {number}"
        t_ns = msg.log_time_ns
        if time == "header":
            if value.stamp_ns is None:
                raise RecordingError(f"{where}: no header stamp (give {{time}} log)", "time")
            t_ns = value.stamp_ns
        if last is not None and t_ns < last[1]:
            raise RecordingError(
                f"{where}: frame {index} at {t_ns} ns runs backwards from frame {last[0]} at "
                f"{last[1]} ns ({time} times)"
            )
        pending = (value, msg.log_time_ns, t_ns, where)


@dataclass
class _Join:
    """The latest map pose, odometry reading and label text as a recording's messages are
    read in log-time order, and the frame an image makes of them (the module docstring)."""

    start_ns: int  #: the recording's first message time (``ROOMS.csv`` counts from it)
    rooms: Sequence[RoomInterval] | None  #: None: the labels are the label topic's
    counts: JoinCounts
    pose: tuple[int, PoseReading] | None = None  #: (log time, reading)
    odom: tuple[int, PoseReading] | None = None
    text: str | None = None

    def keep(self, msg: BagMessage, topics: Topics) -> bool:
        """Keep ``msg`` as the latest of its kind if it is a pose, odometry reading or label
        of ``topics``; whether it was."""
        value = msg.value
        if msg.topic == topics.pose and isinstance(value, PoseReading):
            self.pose = (msg.log_time_ns, value)
        elif msg.topic == topics.odom and isinstance(value, PoseReading):
            self.odom = (msg.log_time_ns, value)
        elif msg.topic == topics.label and isinstance(value, TextReading):
            self.text = value.text.strip()
        else:
            return False
        return True

    def frame(
        self,
        index: int,
        picture: CompressedPicture | RawPicture,
        log_ns: int,
        t_ns: int,
        where: str,
    ) -> BagFrame:
        """Frame ``index``, the image ``picture`` logged at ``log_ns`` joined with the latest
        readings (a map pose, else the odometry, else none) and its room label."""
        counts = self.counts
        fresh_pose = _fresh(self.pose, log_ns)
        fresh_odom = _fresh(self.odom, log_ns)
        if fresh_pose is not None:
            frame_pose = Pose(fresh_pose.x, fresh_pose.y, fresh_pose.yaw)
        elif fresh_odom is not None:
            frame_pose = Pose(fresh_odom.x, fresh_odom.y, fresh_odom.yaw)
            counts.pose_from_odometry += 1
        else:
            frame_pose = Pose(0.0, 0.0, 0.0)
            counts.no_pose += 1
        rooms = self.rooms
        room = room_at(rooms, (log_ns - self.start_ns) / 1e9) if rooms is not None else self.text
        return BagFrame(
            index=index,
            time_ns=t_ns,
            picture=picture,
            where=where,
            pose=frame_pose,
            odom=None if fresh_odom is None else Pose(fresh_odom.x, fresh_odom.y, fresh_odom.yaw),
            odom_time_ns=None if fresh_odom is None or self.odom is None else self.odom[0],
            label=_label(room, counts),
        )


def _fresh(reading: tuple[int, PoseReading] | None, now: int) -> PoseReading | None:
    """The reading, unless it is older than :data:`TOLERANCE_S` at ``now``."""
    if reading is None or now - reading[0] > int(TOLERANCE_S * 1e9):
        return None
    return reading[1]


def _label(room: str | None, counts: JoinCounts) -> PlaceLabel | None:
    if not room:
        return None
    try:
        return PlaceLabel.parse(room)
    except ValueError:
        counts.unknown_labels[room] = counts.unknown_labels.get(room, 0) + 1
        return None
