"""MCAP logs of COLD sequences: topics, schemas, writing frames and reading them back.

Topic contract (input logs), one message of each per frame, all at ``log_time`` = capture time:

=================  ==============================  ==========================================
topic              schema                          content
=================  ==============================  ==========================================
``/camera/image``  ``foxglove.CompressedImage``    the original JPEG bytes, frame ``std_cam``
``/robot/pose``    ``foxglove.PoseInFrame``        localization pose, frame ``map``
``/place/label``   ``streamplace.PlaceLabel``      JSON: ground-truth room and the image name
``/robot/odom``    ``foxglove.PoseInFrame``        wheel odometry at its own times, frame ``odom``
=================  ==============================  ==========================================

The three per-frame messages share the MCAP message ``sequence`` field: the frame's index in
the log, which is how :func:`iter_frames` joins them (nothing makes capture times unique,
so time alone is not a key). Metadata records: ``streamplace.log`` once,
``streamplace.sequence`` per packed sequence.

Reading follows the mcap library's split: :func:`iter_raw` yields raw messages lazily,
:func:`decode_frames` turns them into :class:`LogFrame` records.
"""

from __future__ import annotations

import json
import math
import os
import struct
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, NamedTuple

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import register_schema
from zstandard import ZstdError

from streamplace import __version__
from streamplace.atomic import atomic_file, check_output
from streamplace.cold import PlaceLabel, Pose
from streamplace.errors import RecordingError, UsageError

IMAGE_TOPIC = "/camera/image"
POSE_TOPIC = "/robot/pose"
ODOM_TOPIC = "/robot/odom"
LABEL_TOPIC = "/place/label"
FRAME_TOPICS = (IMAGE_TOPIC, POSE_TOPIC, LABEL_TOPIC)

CAMERA_FRAME = "std_cam"
MAP_FRAME = "map"
ODOM_FRAME = "odom"

LOG_METADATA = "streamplace.log"
SEQUENCE_METADATA = "streamplace.sequence"
FORMAT_VERSION = 1

LABEL_SCHEMA_NAME = "streamplace.PlaceLabel"
LABEL_SCHEMA = {
    "title": LABEL_SCHEMA_NAME,
    "description": "Ground-truth room of a COLD frame",
    "type": "object",
    "properties": {
        "label": {"type": "string", "description": "COLD label, e.g. 2PO1-A"},
        "room": {"type": "string", "description": "label without part, e.g. 2PO1"},
        "category": {"type": "string", "description": "room category code, e.g. 2PO"},
        "part": {"type": "string", "description": "lab part A/B, empty for Ljubljana"},
        "sequence": {"type": "string", "description": "the sequence, e.g. freiburg/seq1_cloudy1"},
        "image": {"type": "string", "description": "the original COLD image name"},
    },
    "required": ["label", "room", "category", "part", "sequence", "image"],
}

MCAP_MAGIC = b"\x89MCAP0\r\n"
_CHUNK_SIZE = 1024 * 1024  # ~20 COLD frames: fine-grained seeking and recovery


class FrameRecord(NamedTuple):
    """What the writer needs of one frame."""

    stamp_ns: int
    jpeg: bytes
    pose: Pose
    label: PlaceLabel
    image_name: str


@dataclass(frozen=True)
class LogFrame:
    """One frame read back from a log."""

    index: int  #: frame index in the log, from 0
    log_time_ns: int  #: capture time, ns since the Unix epoch
    jpeg: bytes  #: the original JPEG bytes
    pose: Pose  #: localization pose (map frame)
    label: PlaceLabel | None  #: ground truth, None when the log has none for this frame
    sequence: str  #: "<lab>/<sequence name>"
    image_name: str  #: the original COLD image name ("" when unknown)
    odom: Pose | None  #: latest wheel odometry of this sequence at or before this frame
    odom_time_ns: int | None  #: when that odometry reading was taken


class RawMessage(NamedTuple):
    """A message as stored: topic, schema name, times and the undecoded payload."""

    topic: str
    schema: str
    log_time_ns: int
    sequence: int
    data: bytes


# --------------------------------------------------------------------------- conversions


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about +z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """The heading of a quaternion, assuming rotation about z (planar robot)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _stamp(msg: Any, stamp_ns: int) -> None:
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    msg.timestamp.seconds = sec
    msg.timestamp.nanos = nsec


def encode_pose(stamp_ns: int, pose: Pose, frame_id: str) -> bytes:
    msg = PoseInFrame()
    _stamp(msg, stamp_ns)
    msg.frame_id = frame_id
    msg.pose.position.x = pose.x
    msg.pose.position.y = pose.y
    msg.pose.position.z = 0.0
    qx, qy, qz, qw = yaw_to_quaternion(pose.yaw)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = qx, qy, qz, qw
    return bytes(msg.SerializeToString())


def decode_pose(data: bytes) -> Pose:
    msg = PoseInFrame()
    msg.ParseFromString(data)
    o = msg.pose.orientation
    return Pose(msg.pose.position.x, msg.pose.position.y, quaternion_to_yaw(o.x, o.y, o.z, o.w))


def encode_image(stamp_ns: int, jpeg: bytes) -> bytes:
    msg = CompressedImage()
    _stamp(msg, stamp_ns)
    msg.frame_id = CAMERA_FRAME
    msg.format = "jpeg"
    msg.data = jpeg
    return bytes(msg.SerializeToString())


def decode_image(data: bytes) -> bytes:
    msg = CompressedImage()
    msg.ParseFromString(data)
    return bytes(msg.data)


def encode_label(label: PlaceLabel, sequence: str, image_name: str) -> bytes:
    doc = {
        "label": label.text,
        "room": label.room,
        "category": label.category,
        "part": label.part,
        "sequence": sequence,
        "image": image_name,
    }
    return json.dumps(doc, separators=(",", ":")).encode()


def decode_label(data: bytes) -> tuple[PlaceLabel, str, str]:
    """(label, sequence, image name) of a ``/place/label`` payload."""
    doc = json.loads(data)
    return PlaceLabel.parse(doc["label"]), str(doc["sequence"]), str(doc.get("image", ""))


# --------------------------------------------------------------------------- writing


@dataclass(frozen=True)
class SequenceMeta:
    """What a log records about each packed sequence."""

    dataset: str  #: "COLD" or "COLD twin"
    lab: str
    sequence: str  #: e.g. "seq1_cloudy1"
    condition: str
    part: str
    source: str  #: the folder it was packed from

    @property
    def key(self) -> str:
        return f"{self.lab}/{self.sequence}"


class LogWriter:
    """Writes frames of one or more sequences into an MCAP log with zstd chunks.

    Use :func:`create_log`, which writes to a temporary file beside the target and renames
    it into place only when the log is finished: an interrupted or failed pack never
    leaves a complete-looking file at the target.
    """

    def __init__(self, stream: IO[bytes]) -> None:
        self._writer = Writer(stream, chunk_size=_CHUNK_SIZE, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"streamplace {__version__}")
        self._image = self._protobuf_channel(IMAGE_TOPIC, CompressedImage)
        self._pose = self._protobuf_channel(POSE_TOPIC, PoseInFrame)
        label_schema = self._writer.register_schema(
            name=LABEL_SCHEMA_NAME, encoding="jsonschema", data=json.dumps(LABEL_SCHEMA).encode()
        )
        self._label = self._writer.register_channel(LABEL_TOPIC, "json", label_schema)
        self._odom: int | None = None
        self._frames = 0
        self._last_ns = -1
        self._labels: dict[str, int] = {}
        self._sequences: list[tuple[SequenceMeta, int, int, int]] = []

    def _protobuf_channel(self, topic: str, cls: Any) -> int:
        schema_id = register_schema(self._writer, cls)
        return int(self._writer.register_channel(topic, "protobuf", schema_id))

    @property
    def frame_count(self) -> int:
        return self._frames

    def add_sequence(
        self,
        meta: SequenceMeta,
        frames: Iterable[FrameRecord],
        odometry: Iterable[tuple[int, Pose]],
    ) -> int:
        """Write a sequence's frames with its odometry merged in; return the frames written.

        Sequences must follow each other in time: a sequence that starts before the previous
        one ended is refused (their messages would interleave on a timeline).
        """
        first = self._frames
        start_ns = end_ns = -1
        readings = iter(odometry)
        pending = next(readings, None)
        odom_seq = 0
        for rec in frames:
            if start_ns < 0:
                if rec.stamp_ns < self._last_ns:
                    previous = self._sequences[-1][0].key if self._sequences else "?"
                    raise UsageError(
                        f"{meta.source}: sequence {meta.key} starts before {previous} ends; "
                        "pack sequences that overlap in time into separate logs"
                    )
                start_ns = rec.stamp_ns
            # Odometry is merged in time order; readings before the first frame are dropped.
            while pending is not None and pending[0] <= rec.stamp_ns:
                if pending[0] >= start_ns:
                    self._write_odom(pending[0], pending[1], odom_seq)
                    odom_seq += 1
                pending = next(readings, None)
            self._write_frame(rec, meta.key)
            end_ns = rec.stamp_ns
        count = self._frames - first
        if count:
            self._sequences.append((meta, count, start_ns, end_ns))
        return count

    def _write_odom(self, stamp_ns: int, pose: Pose, seq: int) -> None:
        if self._odom is None:
            self._odom = self._protobuf_channel(ODOM_TOPIC, PoseInFrame)
        data = encode_pose(stamp_ns, pose, ODOM_FRAME)
        self._writer.add_message(self._odom, stamp_ns, data, stamp_ns, seq)

    def _write_frame(self, rec: FrameRecord, sequence: str) -> None:
        t, i = rec.stamp_ns, self._frames
        self._writer.add_message(self._image, t, encode_image(t, rec.jpeg), t, i)
        self._writer.add_message(self._pose, t, encode_pose(t, rec.pose, MAP_FRAME), t, i)
        self._writer.add_message(
            self._label, t, encode_label(rec.label, sequence, rec.image_name), t, i
        )
        self._labels[rec.label.text] = self._labels.get(rec.label.text, 0) + 1
        self._frames += 1
        self._last_ns = t

    def finish(self) -> None:
        """Write the metadata, the index and the footer."""
        datasets = sorted({m.dataset for m, *_ in self._sequences})
        self._writer.add_metadata(
            LOG_METADATA,
            {
                "format": "streamplace-log",
                "format_version": str(FORMAT_VERSION),
                "dataset": ",".join(datasets),
                "label_set": json.dumps(sorted(self._labels)),
                "sequences": json.dumps([m.key for m, *_ in self._sequences]),
                "frames": str(self._frames),
            },
        )
        for meta, count, start_ns, end_ns in self._sequences:
            self._writer.add_metadata(
                SEQUENCE_METADATA,
                {
                    "dataset": meta.dataset,
                    "lab": meta.lab,
                    "sequence": meta.sequence,
                    "condition": meta.condition,
                    "part": meta.part,
                    "source": meta.source,
                    "frames": str(count),
                    "start_ns": str(start_ns),
                    "end_ns": str(end_ns),
                },
            )
        self._writer.finish()  # type: ignore[no-untyped-call]


@contextmanager
def create_log(path: Path, *, force: bool = False) -> Iterator[LogWriter]:
    """Open a :class:`LogWriter` whose file appears at ``path`` only once it is complete.

    An existing ``path`` is refused unless ``force``. On any exception (including
    KeyboardInterrupt) the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    check_output(path, force=force)
    with atomic_file(path) as stream:
        writer = LogWriter(stream)
        yield writer
        writer.finish()


# --------------------------------------------------------------------------- reading


def check_log(path: Path) -> None:
    """Raise :class:`RecordingError` unless ``path`` is a complete MCAP file.

    Tells a missing file, a file that is not MCAP, and a truncated one (no footer magic)
    apart, so that the message says what is wrong.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        with path.open("rb") as f:
            head = f.read(len(MCAP_MAGIC))
            if size >= 2 * len(MCAP_MAGIC):
                f.seek(-len(MCAP_MAGIC), os.SEEK_END)
            tail = f.read(len(MCAP_MAGIC))
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such log file") from None
    except IsADirectoryError:
        raise RecordingError(f"{path}: is a folder, not an MCAP log") from None
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read log: {exc.strerror}") from None
    if head != MCAP_MAGIC:
        if size == 0:
            raise RecordingError(f"{path}: empty file, not an MCAP log")
        if MCAP_MAGIC.startswith(head):
            raise RecordingError(f"{path}: truncated MCAP log ({size} bytes, no header)")
        raise RecordingError(f"{path}: not an MCAP log (bad magic)")
    if size < 2 * len(MCAP_MAGIC) or tail != MCAP_MAGIC:
        raise RecordingError(
            f"{path}: truncated MCAP log ({size} bytes, no footer); "
            "use 'streamplace info --recover' to see what is still readable"
        )


def iter_raw(path: Path, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """Yield the messages of a complete log lazily, in log-time order (ties in file order)."""
    check_log(path)
    wanted = list(topics) if topics is not None else None
    with Path(path).open("rb") as f:
        try:
            reader = make_reader(f, validate_crcs=True)
            for schema, channel, message in reader.iter_messages(
                topics=wanted, log_time_order=True
            ):
                yield RawMessage(
                    channel.topic,
                    schema.name if schema is not None else "",
                    message.log_time,
                    message.sequence,
                    message.data,
                )
        except _CORRUPT as exc:
            raise RecordingError(f"{path}: corrupt MCAP log ({_describe(exc)})") from None


#: What the mcap library and its decompressors raise on damaged bytes: its own errors, short
#: reads, CRC mismatches (a ValueError), zstd's ZstdError and lz4's RuntimeError.
_CORRUPT: tuple[type[BaseException], ...] = (
    McapError,
    struct.error,
    ValueError,
    EOFError,
    ZstdError,
    RuntimeError,
)


def _describe(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


_EXPECTED_SCHEMAS = {
    IMAGE_TOPIC: "foxglove.CompressedImage",
    POSE_TOPIC: "foxglove.PoseInFrame",
    ODOM_TOPIC: "foxglove.PoseInFrame",
    LABEL_TOPIC: LABEL_SCHEMA_NAME,
}


def decode_frames(
    path: Path,
    messages: Iterable[RawMessage],
    spans: Mapping[str, tuple[int, int]] | None = None,
) -> Iterator[LogFrame]:
    """Join the per-frame messages (by their shared ``sequence`` index) into frames.

    Frames are yielded in log-time order. A frame needs an image and a pose; the label is
    optional (a log without ground truth still replays). ``spans`` (sequence -> first and
    last frame time, from :func:`sequence_spans`) keeps one sequence's odometry off the
    frames of the next. ``path`` only names the log in errors.
    """
    pending: dict[int, dict[str, RawMessage]] = {}
    odom: _Odom | None = None
    spans = spans or {}
    index = 0
    for msg in messages:
        expected = _EXPECTED_SCHEMAS.get(msg.topic)
        if expected is not None and msg.schema != expected:
            raise RecordingError(
                f"{path}: topic {msg.topic} has schema {msg.schema!r}, expected {expected!r}"
            )
        # A frame's messages share one log time: once time has moved on, a frame still
        # pending has all it will get (e.g. no label), so memory stays flat.
        for key in [k for k, p in pending.items() if _time(p) < msg.log_time_ns]:
            parts = pending.pop(key)
            if IMAGE_TOPIC in parts and POSE_TOPIC in parts:
                yield _frame(path, index, parts, odom, spans)
                index += 1
        if msg.topic == ODOM_TOPIC:
            odom = _Odom(msg.log_time_ns, _decode(path, msg, decode_pose))
            continue
        if msg.topic not in FRAME_TOPICS:
            continue
        parts = pending.setdefault(msg.sequence, {})
        parts[msg.topic] = msg
        if len(parts) == len(FRAME_TOPICS):
            del pending[msg.sequence]
            yield _frame(path, index, parts, odom, spans)
            index += 1
    for parts in sorted(pending.values(), key=_time):
        if IMAGE_TOPIC in parts and POSE_TOPIC in parts:
            yield _frame(path, index, parts, odom, spans)
            index += 1


class _Odom(NamedTuple):
    stamp_ns: int
    pose: Pose


def _time(parts: dict[str, RawMessage]) -> int:
    return min(m.log_time_ns for m in parts.values())


def _decode(path: Path, msg: RawMessage, fn: Any) -> Any:
    try:
        return fn(msg.data)
    except (DecodeError, ValueError, KeyError, TypeError) as exc:
        raise RecordingError(
            f"{path}: message {msg.sequence} on {msg.topic} does not decode ({_describe(exc)})"
        ) from None


def _frame(
    path: Path,
    index: int,
    parts: dict[str, RawMessage],
    odom: _Odom | None,
    spans: Mapping[str, tuple[int, int]],
) -> LogFrame:
    image = parts[IMAGE_TOPIC]
    pose = _decode(path, parts[POSE_TOPIC], decode_pose)
    label: PlaceLabel | None = None
    sequence = image_name = ""
    if LABEL_TOPIC in parts:
        label, sequence, image_name = _decode(path, parts[LABEL_TOPIC], decode_label)
    if odom is not None and sequence in spans and odom.stamp_ns < spans[sequence][0]:
        odom = None  # a reading of an earlier sequence
    return LogFrame(
        index=index,
        log_time_ns=image.log_time_ns,
        jpeg=_decode(path, image, decode_image),
        pose=pose,
        label=label,
        sequence=sequence,
        image_name=image_name,
        odom=odom.pose if odom is not None else None,
        odom_time_ns=odom.stamp_ns if odom is not None else None,
    )


def iter_frames(path: Path | str) -> Iterator[LogFrame]:
    """Yield the frames of a log lazily, in log-time order, with memory flat in log size."""
    path = Path(path)
    return decode_frames(path, iter_raw(path, [*FRAME_TOPICS, ODOM_TOPIC]), sequence_spans(path))


def sequence_spans(path: Path) -> dict[str, tuple[int, int]]:
    """ "<lab>/<sequence>" -> (first, last frame time) from the log's sequence metadata."""
    spans: dict[str, tuple[int, int]] = {}
    for name, doc in read_metadata(path):
        if name == SEQUENCE_METADATA:
            try:
                key = f"{doc['lab']}/{doc['sequence']}"
                spans[key] = (int(doc["start_ns"]), int(doc["end_ns"]))
            except (KeyError, ValueError):
                raise RecordingError(f"{path}: malformed {SEQUENCE_METADATA} metadata") from None
    return spans


def read_metadata(path: Path) -> list[tuple[str, dict[str, str]]]:
    """All metadata records of a complete log, in file order."""
    check_log(path)
    with Path(path).open("rb") as f:
        try:
            return [(m.name, dict(m.metadata)) for m in make_reader(f).iter_metadata()]
        except _CORRUPT as exc:
            raise RecordingError(f"{path}: corrupt MCAP log ({_describe(exc)})") from None


class Recovery:
    """Reads every message of every complete chunk of a damaged log, in file order.

    Iterate :meth:`messages`; afterwards :attr:`stopped` says why reading ended before the
    end of the file (None when it read to the end).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.stopped: str | None = None

    def messages(self) -> Iterator[RawMessage]:
        try:
            check_log(self.path)
        except RecordingError as exc:
            if "truncated" not in str(exc):
                raise  # missing, a folder, empty, or not MCAP at all: nothing to recover
        try:
            with self.path.open("rb") as f:
                reader = NonSeekingReader(f, validate_crcs=True)
                for schema, channel, message in reader.iter_messages(log_time_order=False):
                    yield RawMessage(
                        channel.topic,
                        schema.name if schema is not None else "",
                        message.log_time,
                        message.sequence,
                        message.data,
                    )
        except _CORRUPT as exc:
            self.stopped = _describe(exc)
