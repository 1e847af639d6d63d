"""MCAP files that other tools wrote with Foxglove schemas (any topic names), read into
streamplace's neutral messages (:mod:`.messages`). streamplace's own logs, whose topics are
fixed, are read by :mod:`streamplace.logs`; ROS 2 MCAP files (profile ``ros2``, CDR
messages) by :mod:`.recording`.

- :func:`is_foxglove_mcap`: an MCAP file, neither ROS 2 nor streamplace's own, with an
  image channel of a Foxglove schema in an encoding read here;
- :func:`foxglove_topics`: every topic with its schema, kind, message count and first and
  last log time;
- :func:`foxglove_messages`: the messages of chosen topics, lazily, in log-time order,
  converted.

**Schemas and encodings.** ``foxglove.CompressedImage`` and ``foxglove.RawImage`` are
images, ``foxglove.PoseInFrame`` a pose, ``foxglove.Odometry`` odometry (its ``pose``, as
for ``nav_msgs/Odometry``). ``foxglove.PosesInFrame`` (several poses: a path, particles),
``foxglove.LocationFix`` (latitude and longitude, not metres in a map) and every other
schema are listed with kind None. Message encodings: ``protobuf`` (decoded with the classes
of ``foxglove_schemas_protobuf``, as streamplace decodes its own logs, whatever descriptor
the file embeds: Foxglove's field numbers are stable) and ``json`` (Foxglove's JSON schemas:
times are ``{"sec", "nsec"}``, bytes are base64 strings, an absent field takes protobuf's
default). A channel of another encoding (``flatbuffer``, ``cdr``...) has kind None.
A time of zero, or none, is a ``stamp_ns`` of None (as :mod:`.recording` does); a Foxglove
``RawImage`` states no byte order, and ``16UC1``/``mono16`` are little-endian in Foxglove's
definition, so ``big_endian`` is False.

**Index or scan.** A complete file whose summary section matches the footer's CRC
(:func:`~streamplace.logs.scanner.summary_intact`, which warns otherwise) and holds chunk
indexes, statistics and every channel's schema is read through the index: topics' counts
from the statistics, first and last times from the message index records (no chunk is
decompressed), messages in log-time order by the mcap library's merge of chunks. Any other
file (no summary: legal in MCAP, damaged, unchunked) is read by one pass over its data
section, chunk and data-section CRCs checked; messages then come in file order, which a
recorder writes in time order: one that runs backwards is refused (one line), never
yielded out of order.

**Damage.** Every problem is one :class:`~streamplace.errors.RecordingError` line naming
the file (and the topic and the message's index on it, from 0, for a message). A truncated
file (no footer: a recording cut short) raises
:class:`~streamplace.errors.TruncatedLogError`, as :func:`streamplace.logs.iter_raw` does
for streamplace's logs; with ``recover=True`` (as ``info --recover`` and a replay read a
cut log), every message of the complete chunks before the damage (a cut, or a chunk that
fails its CRC) is read, and a :class:`~streamplace.errors.StreamplaceWarning` then says
where reading stopped. A message that does not decode is an error in either mode.
"""

from __future__ import annotations

import base64
import contextlib
import json
import math
import os
import stat
import struct
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.Odometry_pb2 import Odometry
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, DataEnd, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from streamplace.bags.messages import (
    IMAGE,
    ODOM,
    POSE,
    BagMessage,
    CompressedPicture,
    PoseReading,
    RawPicture,
    Reading,
    TopicInfo,
)
from streamplace.errors import RecordingError, StreamplaceWarning, TruncatedLogError
from streamplace.logs.scanner import CORRUPT, check_log, describe, open_log, summary_intact
from streamplace.logs.topics import MCAP_MAGIC, quaternion_to_yaw

__all__ = [
    "COMPRESSED_IMAGE",
    "ENCODINGS",
    "KINDS",
    "ODOMETRY",
    "POSE_IN_FRAME",
    "RAW_IMAGE",
    "foxglove_messages",
    "foxglove_topics",
    "is_foxglove_mcap",
]

COMPRESSED_IMAGE = "foxglove.CompressedImage"
RAW_IMAGE = "foxglove.RawImage"
POSE_IN_FRAME = "foxglove.PoseInFrame"
ODOMETRY = "foxglove.Odometry"

#: The Foxglove schemas read here, by kind.
KINDS: dict[str, str] = {
    COMPRESSED_IMAGE: IMAGE,
    RAW_IMAGE: IMAGE,
    POSE_IN_FRAME: POSE,
    ODOMETRY: ODOM,
}

#: The message encodings read here.
ENCODINGS = ("protobuf", "json")

_ROS2_PROFILE = "ros2"
#: The name streamplace writes its logs under (the header's library, schema and metadata names).
_STREAMPLACE = "streamplace"

#: What telling a file's kind may meet: besides damage, a file that cannot be read.
_UNREADABLE: tuple[type[BaseException], ...] = (OSError, *CORRUPT)
#: What reading messages may meet: damage, and a channel the summary lacks (KeyError).
_READ_ERRORS: tuple[type[BaseException], ...] = (*CORRUPT, KeyError)


def _kind(schema: str, encoding: str) -> str | None:
    return KINDS.get(schema) if encoding in ENCODINGS else None


# --------------------------------------------------------------------------- detection


def is_foxglove_mcap(path: Path) -> bool:
    """Whether ``path`` is an MCAP file of another tool with a ``foxglove.CompressedImage``
    or ``foxglove.RawImage`` channel in ``protobuf`` or ``json`` encoding: not a ROS 2 MCAP
    (profile ``ros2``: :mod:`.recording` reads those), and not streamplace's own log or
    results log (written by streamplace, or with a ``streamplace.*`` schema or metadata
    record: :mod:`streamplace.logs` reads those, with their topic contract).

    False for anything else: a missing or unreadable file, a folder, a file that is not
    MCAP. The channels come from the summary section when there is one (unchecked: this
    only tells readers apart), else from the data section as far as it reads, so that a
    truncated Foxglove MCAP is one (reading it then says what is wrong).
    """
    path = Path(path)
    try:
        if not stat.S_ISREG(path.stat().st_mode):  # a FIFO would block
            return False
        with path.open("rb") as f:
            if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                return False
            f.seek(0)
            header = next(iter(StreamReader(f).records), None)
            if not isinstance(header, Header) or header.profile == _ROS2_PROFILE:
                return False
            if str(header.library).split(" ")[0] == _STREAMPLACE:
                return False
            types, names = _outline(f)
    except _UNREADABLE:
        return False
    if any(n.startswith(_STREAMPLACE + ".") for n in [*names, *(s for s, _ in types)]):
        return False
    return any(_kind(s, e) == IMAGE for s, e in types)


def _outline(f: IO[bytes]) -> tuple[list[tuple[str, str]], list[str]]:
    """(schema name, message encoding) of each channel, and the metadata records' names:
    from the summary, else from the data section up to its first message after an image
    channel (a recorder registers its channels as it starts), or up to damage."""
    summary: Any = None
    size = f.seek(0, os.SEEK_END)
    f.seek(max(size - len(MCAP_MAGIC), 0))
    if f.read(len(MCAP_MAGIC)) == MCAP_MAGIC:
        f.seek(0)
        with contextlib.suppress(*CORRUPT):
            summary = make_reader(f).get_summary()
    if summary is not None and summary.channels and _schemas_known(summary):
        types = [
            (_schema_name(summary.schemas, c), str(c.message_encoding))
            for c in summary.channels.values()
        ]
        return types, [str(m.name) for m in summary.metadata_indexes]
    section = _DataSection(f, metadata=True)
    types = []
    names: list[str] = []
    with contextlib.suppress(*CORRUPT):
        for record in section.records():
            if isinstance(record, Channel):
                types.append((_schema_name(section.schemas, record), str(record.message_encoding)))
            elif isinstance(record, Metadata):
                names.append(str(record.name))
            elif isinstance(record, Message) and any(_kind(s, e) == IMAGE for s, e in types):
                break
    return types, names


# --------------------------------------------------------------------------- topics


def foxglove_topics(path: Path, *, recover: bool = False) -> tuple[TopicInfo, ...]:
    """Every topic of a Foxglove MCAP: its schema name (``""`` for a channel without one),
    kind (:data:`KINDS`, None for a schema or an encoding not read here), message count
    and first and last log time, sorted by topic. Channels that share a topic and a
    schema are one topic. Read from the index when it is intact and complete, else by a
    pass over the data section (module docstring); ``recover``: see the module docstring.
    """
    path = Path(path)
    truncated = _check(path, recover)
    with open_log(path) as f:
        if not truncated and summary_intact(path, f):
            try:
                topics = _indexed_topics(path, f)
            except CORRUPT as exc:
                raise RecordingError(f"{path}: corrupt MCAP file ({describe(exc)})") from None
            if topics is not None:
                return topics
        section = _DataSection(f)
        try:
            for record in section.records():
                if isinstance(record, Message):
                    section.count(record)
        except CORRUPT as exc:
            if not recover:
                raise RecordingError(f"{path}: corrupt MCAP file ({describe(exc)})") from None
            _warn_stopped(path, truncated, describe(exc), section.messages)
        else:
            if truncated:
                _warn_stopped(path, truncated, None, section.messages)
        return _topic_infos(section.channels, section.schemas, section.spans)


def _indexed_topics(path: Path, f: IO[bytes]) -> tuple[TopicInfo, ...] | None:
    """The topics from the summary section and the message index records; None when the
    file has none of them to read them by (a pass over the data section then counts)."""
    f.seek(0)
    summary: Any = make_reader(f).get_summary()
    if not _usable(summary):
        return None
    spans: dict[int, list[int]] = {}
    for chunk in summary.chunk_indexes:
        for channel_id, offset in chunk.message_index_offsets.items():
            times = _index_times(f, int(offset), int(channel_id), int(chunk.message_index_length))
            if times is None:
                warnings.warn(
                    StreamplaceWarning(
                        f"{path}: a message index record is damaged; "
                        "reading the data section instead of the index"
                    ),
                    stacklevel=3,
                )
                return None
            if times.size:
                _extend(spans, int(channel_id), times.size, int(times.min()), int(times.max()))
    counts = summary.statistics.channel_message_counts
    for channel_id in set(counts) | set(spans):
        if int(counts.get(channel_id, 0)) != spans.get(channel_id, [0])[0]:
            return None  # messages outside chunks, or chunks without message indexes
    return _topic_infos(summary.channels, summary.schemas, spans)


def _usable(summary: Any) -> bool:
    """Whether a summary section can stand for the data section: chunk indexes to read
    messages by, statistics, and every channel and schema the messages need."""
    return (
        summary is not None
        and bool(summary.chunk_indexes)
        and summary.statistics is not None
        and set(summary.statistics.channel_message_counts) <= set(summary.channels)
        and _schemas_known(summary)
    )


def _schemas_known(summary: Any) -> bool:
    return all(
        c.schema_id == 0 or c.schema_id in summary.schemas for c in summary.channels.values()
    )


def _index_times(f: IO[bytes], offset: int, channel_id: int, limit: int) -> Any:
    """The log times a MessageIndex record lists (a numpy array), None when the record at
    ``offset`` is not that channel's message index."""
    f.seek(offset)
    head = f.read(9)
    if len(head) < 9 or head[0] != Opcode.MESSAGE_INDEX:
        return None
    length = int.from_bytes(head[1:], "little")
    if length < 6 or length > limit:
        return None
    content = f.read(length)
    if len(content) < length:
        return None
    record_channel, records_length = struct.unpack_from("<HI", content)
    if record_channel != channel_id or records_length != length - 6 or records_length % 16:
        return None
    return np.frombuffer(content, dtype="<u8", offset=6).reshape(-1, 2)[:, 0]


def _extend(spans: dict[int, list[int]], channel_id: int, n: int, first: int, last: int) -> None:
    span = spans.get(channel_id)
    if span is None:
        spans[channel_id] = [n, first, last]
    else:
        span[0] += n
        span[1] = min(span[1], first)
        span[2] = max(span[2], last)


def _topic_infos(
    channels: Mapping[int, Any], schemas: Mapping[int, Any], spans: Mapping[int, list[int]]
) -> tuple[TopicInfo, ...]:
    merged: dict[tuple[str, str, str | None], list[int]] = {}
    for channel_id, channel in channels.items():
        schema = _schema_name(schemas, channel)
        key = (str(channel.topic), schema, _kind(schema, str(channel.message_encoding)))
        merged.setdefault(key, [0, 0, 0])
        span = spans.get(channel_id)
        if span is not None:
            total = merged[key]
            if total[0] == 0:
                total[1], total[2] = span[1], span[2]
            total[0] += span[0]
            total[1], total[2] = min(total[1], span[1]), max(total[2], span[2])
    return tuple(
        TopicInfo(
            topic,
            schema,
            kind,
            n,
            first if n else None,
            last if n else None,
        )
        for (topic, schema, kind), (n, first, last) in sorted(
            merged.items(), key=lambda item: (item[0][0], item[0][1], item[0][2] or "")
        )
    )


def _schema_name(schemas: Mapping[int, Any], channel: Any) -> str:
    schema = schemas.get(channel.schema_id)
    return str(schema.name) if schema is not None else ""


# --------------------------------------------------------------------------- messages


def foxglove_messages(
    path: Path, topics: Sequence[str], *, recover: bool = False
) -> Iterator[BagMessage]:
    """Yield the messages on ``topics`` of a Foxglove MCAP lazily, in log-time order (ties
    in file order), converted: ``CompressedImage`` to :class:`CompressedPicture`,
    ``RawImage`` to :class:`RawPicture`, ``PoseInFrame`` and ``Odometry`` to
    :class:`PoseReading`. Memory stays flat in the file's size (a chunk at a time).

    A topic absent from the file yields nothing; a message on a topic of another schema or
    encoding, or one that does not decode, is a :class:`RecordingError` naming the file,
    the topic and the message's index on it. ``recover``: see the module docstring.
    """
    path = Path(path)
    wanted = {topics} if isinstance(topics, str) else set(topics)
    truncated = _check(path, recover)
    with open_log(path) as f:
        if not wanted:
            return
        source, ordered = _open_messages(path, f, wanted, truncated)
        counts: dict[str, int] = {}
        converters: dict[int, Callable[[bytes], Reading]] = {}
        last_ns: int | None = None
        read = 0
        while True:
            try:
                item = next(source, None)
            except _READ_ERRORS as exc:
                if not recover:
                    raise RecordingError(f"{path}: corrupt MCAP file ({describe(exc)})") from None
                _warn_stopped(path, truncated, describe(exc), read)
                return
            if item is None:
                break
            schema, channel, message = item
            topic = str(channel.topic)
            index = counts[topic] = counts.get(topic, -1) + 1
            where = f"{path}: {topic} message {index}"
            log_time = int(message.log_time)
            if not ordered and last_ns is not None and log_time < last_ns:
                raise RecordingError(
                    f"{where} (log time {log_time} ns) is earlier than the message read "
                    f"before it ({last_ns} ns): without a usable index the file is read in "
                    "file order, and its messages are not in log-time order"
                )
            last_ns = log_time
            convert = converters.get(channel.id)
            if convert is None:
                convert = converters[channel.id] = _converter(
                    where, schema, str(channel.message_encoding)
                )
            try:
                value = convert(bytes(message.data))
            except _DECODE_ERRORS as exc:
                raise RecordingError(
                    f"{where}: does not decode as {schema} "
                    f"({channel.message_encoding}; {describe(exc)})"
                ) from None
            read += 1
            yield BagMessage(topic, log_time, value)
        if truncated:
            _warn_stopped(path, truncated, None, read)


_Item = tuple[str, Any, Any]  # schema name, channel, message


def _open_messages(
    path: Path, f: IO[bytes], wanted: set[str], truncated: bool
) -> tuple[Iterator[_Item], bool]:
    """The messages on ``wanted`` and whether they come in log-time order (through the
    index) or in file order (a pass over the data section)."""
    if not truncated and summary_intact(path, f):
        try:
            f.seek(0)
            reader = make_reader(f, validate_crcs=True)
            summary: Any = reader.get_summary()
        except CORRUPT as exc:
            raise RecordingError(f"{path}: corrupt MCAP file ({describe(exc)})") from None
        if _usable(summary):
            indexed = reader.iter_messages(topics=sorted(wanted), log_time_order=True)
            return _named(indexed), True
    return _scanned(f, wanted), False


def _named(messages: Iterator[tuple[Any, Any, Any]]) -> Iterator[_Item]:
    for schema, channel, message in messages:
        yield (str(schema.name) if schema is not None else ""), channel, message


def _scanned(f: IO[bytes], wanted: set[str]) -> Iterator[_Item]:
    section = _DataSection(f)
    for record in section.records():
        if isinstance(record, Message):
            channel = section.channels[record.channel_id]
            if channel.topic in wanted:
                yield _schema_name(section.schemas, channel), channel, record


class _DataSection:
    """The records of an MCAP file's data section, from the header to the DataEnd record,
    read by the mcap library's stream reader (zstd, lz4, CRCs checked). Raises what
    :data:`~streamplace.logs.scanner.CORRUPT` lists on damage, a message on a channel not
    defined before it included."""

    def __init__(self, f: IO[bytes], *, metadata: bool = False) -> None:
        self._f = f
        self._metadata = metadata
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.spans: dict[int, list[int]] = {}  #: channel -> [count, first, last], by count()
        self.messages = 0  #: messages counted

    def records(self) -> Iterator[Schema | Channel | Message | Metadata]:
        """Schema, Channel and Message records (and Metadata ones, when asked for)."""
        self._f.seek(0)
        for record in StreamReader(self._f, validate_crcs=True).records:
            if isinstance(record, Metadata):
                if not self._metadata:
                    continue
            elif isinstance(record, Schema):
                self.schemas[record.id] = record
            elif isinstance(record, Channel):
                self.channels[record.id] = record
            elif isinstance(record, Message):
                if record.channel_id not in self.channels:
                    raise McapError(f"a message on channel {record.channel_id}, never defined")
            elif isinstance(record, DataEnd):
                return
            else:
                continue
            yield record
        raise McapError("the file has no DataEnd record")

    def count(self, message: Message) -> None:
        t = int(message.log_time)
        _extend(self.spans, int(message.channel_id), 1, t, t)
        self.messages += 1


# --------------------------------------------------------------------------- checks


def _check(path: Path, recover: bool) -> bool:
    """Raise unless ``path`` is a complete MCAP file, or a truncated one and ``recover``;
    return whether it is truncated."""
    try:
        check_log(path)
    except TruncatedLogError:
        if not recover:
            raise TruncatedLogError(
                f"{path}: truncated MCAP file (it ends before its footer: cut short while "
                "being written or copied)"
            ) from None
        return True
    return False


def _warn_stopped(path: Path, truncated: bool, why: str | None, read: int) -> None:
    """Say that a recovery read ``read`` messages and why it stopped (None: at the end of
    the data section of a file cut after it)."""
    what = "truncated" if truncated else "damaged"
    if why is None:
        stopped = "at the end of its data section (the cut is after it)"
    else:
        stopped = f"{'where the file is cut' if truncated else 'at the damage'} ({why})"
    warnings.warn(
        StreamplaceWarning(
            f"{path}: {what} MCAP file: read {read} message{'' if read == 1 else 's'} "
            f"of its complete chunks; reading stopped {stopped}"
        ),
        stacklevel=3,
    )


# --------------------------------------------------------------------------- conversion

_DECODE_ERRORS: tuple[type[BaseException], ...] = (
    DecodeError,
    ValueError,  # json, base64 (binascii.Error), UnicodeDecodeError, the checks below
    KeyError,
    TypeError,
    RecursionError,
    OverflowError,
)


def _converter(where: str, schema: str, encoding: str) -> Callable[[bytes], Reading]:
    """The function that converts a channel's messages; :class:`RecordingError` (``where``
    names the first message) when it has a schema or an encoding not read here."""
    if encoding not in ENCODINGS:
        hint = " (a ROS 2 message: read the file as a ROS recording)" if encoding == "cdr" else ""
        raise RecordingError(
            f"{where}: message encoding {encoding!r} is not one read here "
            f"({', '.join(ENCODINGS)}){hint}"
        )
    table = _PROTOBUF if encoding == "protobuf" else _JSON
    convert = table.get(schema)
    if convert is None:
        raise RecordingError(
            f"{where}: schema {schema or 'none'!r} is not one streamplace reads "
            f"({', '.join(KINDS)})"
        )
    return convert


def _stamp(sec: int, nsec: int) -> int | None:
    ns = sec * 1_000_000_000 + nsec
    return ns if ns > 0 else None


def _planar(
    stamp: int | None, x: float, y: float, q: tuple[float, float, float, float], frame: str
) -> PoseReading:
    if not all(math.isfinite(v) for v in (x, y, *q)):
        raise ValueError("a pose that is not finite")
    return PoseReading(stamp, x, y, quaternion_to_yaw(*q), frame)


# protobuf


def _pb_stamp(msg: Any) -> int | None:
    if not msg.HasField("timestamp"):
        return None
    return _stamp(int(msg.timestamp.seconds), int(msg.timestamp.nanos))


def _pb_compressed(data: bytes) -> Reading:
    msg = CompressedImage()
    msg.ParseFromString(data)
    return CompressedPicture(_pb_stamp(msg), bytes(msg.data), str(msg.format))


def _pb_raw(data: bytes) -> Reading:
    msg = RawImage()
    msg.ParseFromString(data)
    return RawPicture(
        _pb_stamp(msg),
        int(msg.width),
        int(msg.height),
        str(msg.encoding),
        int(msg.step),
        False,
        bytes(msg.data),
    )


def _pb_pose(cls: Any) -> Callable[[bytes], Reading]:
    def convert(data: bytes) -> Reading:
        msg = cls()
        msg.ParseFromString(data)
        p, o = msg.pose.position, msg.pose.orientation
        q = (float(o.x), float(o.y), float(o.z), float(o.w))
        return _planar(_pb_stamp(msg), float(p.x), float(p.y), q, str(msg.frame_id))

    return convert


_PROTOBUF: dict[str, Callable[[bytes], Reading]] = {
    COMPRESSED_IMAGE: _pb_compressed,
    RAW_IMAGE: _pb_raw,
    POSE_IN_FRAME: _pb_pose(PoseInFrame),
    ODOMETRY: _pb_pose(Odometry),
}

# JSON


def _json_doc(data: bytes) -> dict[str, Any]:
    doc = json.loads(data)
    if not isinstance(doc, dict):
        raise ValueError("not a JSON object")
    return doc


def _obj(doc: Mapping[str, Any], key: str) -> dict[str, Any] | None:
    value = doc.get(key)
    if value is not None and not isinstance(value, dict):
        raise ValueError(f"{key} is not an object")
    return value


def _int(doc: Mapping[str, Any], key: str) -> int:
    value = doc.get(key, 0)
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{key} is not an integer >= 0")
    return value


def _float(doc: Mapping[str, Any], key: str) -> float:
    value = doc.get(key, 0.0)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{key} is not a number")
    return float(value)


def _str(doc: Mapping[str, Any], key: str) -> str:
    value = doc.get(key, "")
    if not isinstance(value, str):
        raise ValueError(f"{key} is not a string")
    return value


def _bytes(doc: Mapping[str, Any], key: str) -> bytes:
    value = doc.get(key, "")
    if not isinstance(value, str):
        raise ValueError(f"{key} is not a base64 string")
    return base64.b64decode(value, validate=True)


def _json_stamp(doc: Mapping[str, Any]) -> int | None:
    time = _obj(doc, "timestamp")
    if time is None:
        return None
    sec, nsec = _int(time, "sec"), _int(time, "nsec")
    if nsec > 999_999_999:
        raise ValueError("timestamp.nsec is over 999999999")
    return _stamp(sec, nsec)


def _json_compressed(data: bytes) -> Reading:
    doc = _json_doc(data)
    return CompressedPicture(_json_stamp(doc), _bytes(doc, "data"), _str(doc, "format"))


def _json_raw(data: bytes) -> Reading:
    doc = _json_doc(data)
    return RawPicture(
        _json_stamp(doc),
        _int(doc, "width"),
        _int(doc, "height"),
        _str(doc, "encoding"),
        _int(doc, "step"),
        False,
        _bytes(doc, "data"),
    )


def _json_pose(data: bytes) -> Reading:
    doc = _json_doc(data)
    pose = _obj(doc, "pose") or {}
    p = _obj(pose, "position") or {}
    o = _obj(pose, "orientation") or {}
    q = (_float(o, "x"), _float(o, "y"), _float(o, "z"), _float(o, "w"))
    return _planar(_json_stamp(doc), _float(p, "x"), _float(p, "y"), q, _str(doc, "frame_id"))


_JSON: dict[str, Callable[[bytes], Reading]] = {
    COMPRESSED_IMAGE: _json_compressed,
    RAW_IMAGE: _json_raw,
    POSE_IN_FRAME: _json_pose,
    ODOMETRY: _json_pose,
}
