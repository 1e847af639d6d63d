"""Reading MCAP logs lazily: raw messages first (:func:`iter_raw`), decoding as a separate
step (:func:`decode_frames`), CRCs validated; :class:`Recovery` for damaged files.

Size: over 400 lines because lazy reading, recovery and the integrity checks (summary CRC,
data-section scan) share one record scan and one set of errors.
"""

from __future__ import annotations

import io
import os
import stat
import struct
import warnings
import zlib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, NamedTuple

import zstandard
from google.protobuf.message import DecodeError
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from zstandard import ZstdError

from streamplace.atomic import claim_input
from streamplace.cold import PlaceLabel, Pose
from streamplace.errors import RecordingError, StreamplaceWarning
from streamplace.logs.topics import (
    FRAME_TOPICS,
    IMAGE_TOPIC,
    LABEL_SCHEMA_NAME,
    LABEL_TOPIC,
    LOG_METADATA,
    MCAP_MAGIC,
    ODOM_TOPIC,
    POSE_TOPIC,
    SEQUENCE_METADATA,
    LogFrame,
    RawMessage,
    decode_image,
    decode_label,
    decode_pose,
)

# --------------------------------------------------------------------------- reading


def check_log(path: Path) -> None:
    """Raise :class:`RecordingError` unless ``path`` is a complete MCAP file.

    Tells a missing file, a file that is not MCAP, and a truncated one (no footer magic)
    apart, so that the message says what is wrong.
    """
    path = Path(path)
    claim_input(path)
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise IsADirectoryError
        if not stat.S_ISREG(info.st_mode):  # a FIFO would block, /dev/zero never end
            raise RecordingError(f"{path}: not a regular file (a pipe or a device), not a log")
        size = info.st_size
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
    """Yield the messages of a complete log lazily, in log-time order (ties in file order).

    The summary section (the index) is first checked against the footer's CRC; when it is
    damaged, a :class:`~streamplace.errors.StreamplaceWarning` says so and the messages are
    read by a scan of the data section instead (in file order, which is time order for the
    logs streamplace writes), every chunk's CRC and the data section's CRC checked.
    """
    check_log(path)
    wanted = list(topics) if topics is not None else None
    with _open(path) as f:
        if not _summary_intact(path, f):
            yield from _scanned_messages(path, f, wanted)
            return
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


def _open(path: Path) -> IO[bytes]:
    try:
        return Path(path).open("rb")
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read log: {exc.strerror}") from None


def _scanned_messages(path: Path, f: IO[bytes], wanted: list[str] | None) -> Iterator[RawMessage]:
    scan = _Scan(f, resync=False)
    try:
        for record in scan.records():
            if isinstance(record, _Message) and (wanted is None or record.topic in wanted):
                yield record.raw
    except _CORRUPT as exc:
        raise RecordingError(f"{path}: corrupt MCAP log ({_describe(exc)})") from None
    if scan.damage:
        raise RecordingError(f"{path}: corrupt MCAP log ({scan.damage[0]})")


#: What the mcap library and its decompressors raise on damaged bytes: its own errors, short
#: reads, CRC mismatches (a ValueError), zstd's ZstdError and lz4's RuntimeError, and an
#: allocation that a damaged length asks for.
_CORRUPT: tuple[type[BaseException], ...] = (
    McapError,
    struct.error,
    ValueError,
    EOFError,
    ZstdError,
    RuntimeError,
    MemoryError,
    OverflowError,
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
    else:  # no label: the sequence whose time span holds the frame
        t = image.log_time_ns
        sequence = next((k for k, (a, b) in spans.items() if a <= t <= b), "")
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


def iter_frames(
    path: Path | str, metadata: Sequence[tuple[str, Mapping[str, str]]] | None = None
) -> Iterator[LogFrame]:
    """Yield the frames of a log lazily, in log-time order, with memory flat in log size.
    ``metadata``: the log's records when the caller has read them (:func:`read_metadata`
    scans the whole file), else they are read here."""
    path = Path(path)
    spans = sequence_spans(path) if metadata is None else spans_of(path, metadata)
    return decode_frames(path, iter_raw(path, [*FRAME_TOPICS, ODOM_TOPIC]), spans)


def sequence_spans(path: Path) -> dict[str, tuple[int, int]]:
    """ "<lab>/<sequence>" -> (first, last frame time) from the log's sequence metadata."""
    return spans_of(path, read_metadata(path))


def spans_of(
    path: Path, metadata: Sequence[tuple[str, Mapping[str, str]]]
) -> dict[str, tuple[int, int]]:
    """:func:`sequence_spans` from metadata records already read (``path`` names the log
    in errors): a replay reads a log's metadata once."""
    spans: dict[str, tuple[int, int]] = {}
    for name, doc in metadata:
        if name == SEQUENCE_METADATA:
            try:
                key = f"{doc['lab']}/{doc['sequence']}"
                spans[key] = (int(doc["start_ns"]), int(doc["end_ns"]))
            except (KeyError, ValueError):
                raise RecordingError(f"{path}: malformed {SEQUENCE_METADATA} metadata") from None
    return spans


def read_metadata(path: Path) -> list[tuple[str, dict[str, str]]]:
    """All metadata records of a complete log, in file order.

    They are read by a scan of the data section (chunks are not decompressed), whose CRC
    is checked: metadata records are not inside chunks, so only that CRC covers them."""
    check_log(path)
    with _open(path) as f:
        scan = _Scan(f, resync=False, messages=False)
        try:
            return [(r.name, dict(r.metadata)) for r in scan.records() if isinstance(r, Metadata)]
        except _CORRUPT as exc:
            raise RecordingError(f"{path}: corrupt MCAP log ({_describe(exc)})") from None


# --------------------------------------------------------------------------- integrity

_FOOTER_SIZE = 1 + 8 + 20  # opcode, record length, summary_start, summary_offset_start, crc
_MAGIC_SIZE = len(MCAP_MAGIC)


def _summary_intact(path: Path, f: IO[bytes]) -> bool:
    """Whether the summary section matches the footer's summary CRC. When it does not (or
    there is no summary, or no CRC), warn that the data section will be scanned instead."""
    size = f.seek(0, os.SEEK_END)
    footer_at = size - _MAGIC_SIZE - _FOOTER_SIZE
    problem: str | None = None
    if footer_at < _MAGIC_SIZE:
        problem = "the file is too short to hold a footer"
    else:
        f.seek(footer_at)
        footer = f.read(_FOOTER_SIZE)
        opcode, length = footer[0], int.from_bytes(footer[1:9], "little")
        summary_start, _offsets, crc = struct.unpack("<QQI", footer[9:])
        if opcode != Opcode.FOOTER or length != 20:
            problem = "its footer record is damaged"
        elif summary_start == 0:
            problem = "it has no summary section (no index)"
        elif crc == 0:  # allowed by MCAP, but the mcap writer always writes one
            problem = "its summary section has no CRC to check it by"
        elif not _MAGIC_SIZE <= summary_start <= footer_at:
            problem = "the footer points outside the file"
        else:
            f.seek(summary_start)
            covered = f.read(footer_at + 1 + 8 + 16 - summary_start)
            if zlib.crc32(covered) != crc:
                problem = "its summary section does not match the footer's CRC"
    f.seek(0)
    if problem is None:
        return True
    warnings.warn(
        StreamplaceWarning(f"{path}: {problem}; reading the data section instead of the index"),
        stacklevel=2,
    )
    return False


@dataclass(frozen=True)
class _Message:
    topic: str
    raw: RawMessage


#: A chunk may not claim to hold more than this (streamplace writes 1 MiB chunks): a damaged
#: size field must not become a huge allocation.
_MAX_CHUNK = 1 << 30


class _Scan:
    """The records of an MCAP file's data section, read one after the other from the
    header to the DataEnd record (the summary section is not read).

    Every record is read whole (its length first), then parsed, so that damage inside one
    record cannot make the scan lose its place. A chunk whose CRC does not match, or that
    does not decompress or parse, is skipped and noted in :attr:`damage` when ``resync``,
    else the first such chunk ends the scan with an exception. The data section's CRC is
    checked at DataEnd. Raises what :data:`_CORRUPT` lists on damage it cannot pass. With
    ``messages`` False, chunks are only checksummed, not opened (for the metadata).
    """

    def __init__(self, f: IO[bytes], *, resync: bool, messages: bool = True) -> None:
        self._f = f
        self._resync = resync
        self._messages = messages
        self.damage: list[str] = []  #: what was skipped, in file order
        self.chunks = 0  #: intact chunks read
        self.ended: str | None = None  #: why the scan stopped before DataEnd (resync only)
        self._schemas: dict[int, str] = {}
        self._channels: dict[int, tuple[str, int]] = {}

    def records(self) -> Iterator[_Message | Metadata | Schema | Channel]:
        f = self._f
        f.seek(0)
        size = f.seek(0, os.SEEK_END)
        f.seek(0)
        magic = f.read(_MAGIC_SIZE)
        if magic != MCAP_MAGIC:
            raise McapError("bad magic")
        crc = zlib.crc32(magic)
        at = _MAGIC_SIZE
        while True:
            head = f.read(9)
            if len(head) < 9:
                self._stop("the file ends before the DataEnd record")
                return
            opcode, length = head[0], int.from_bytes(head[1:], "little")
            if length > size - at - 9:
                self._stop(f"record at byte {at} is longer than the rest of the file")
                return
            content = f.read(length)
            if opcode == Opcode.DATA_END:
                stored = int.from_bytes(content[:4], "little") if len(content) >= 4 else 0
                if stored and stored != crc and not self._resync and not self.damage:
                    raise McapError("the data section does not match its CRC")
                return
            crc = zlib.crc32(content, zlib.crc32(head, crc))
            yield from self._parse(opcode, content, at)
            at += 9 + length

    def _stop(self, why: str) -> None:
        if not self._resync:
            raise McapError(why)
        self.ended = why

    def _parse(
        self, opcode: int, content: bytes, at: int
    ) -> Iterator[_Message | Metadata | Schema | Channel]:
        if opcode == Opcode.CHUNK:
            if not self._messages:
                return
            try:
                inner = self._chunk_records(content)
            except _CORRUPT as exc:
                if not self._resync:
                    raise
                self.damage.append(f"chunk at byte {at}: {_describe(exc)}")
                return
            self.chunks += 1
            for inner_opcode, inner_content in inner:
                yield from self._parse(inner_opcode, inner_content, at)
            return
        stream = ReadDataStream(io.BytesIO(content))
        if opcode == Opcode.SCHEMA:
            schema = Schema.read(stream)
            self._schemas[schema.id] = schema.name
            yield schema
        elif opcode == Opcode.CHANNEL:
            channel = Channel.read(stream)
            self._channels[channel.id] = (channel.topic, channel.schema_id)
            yield channel
        elif opcode == Opcode.MESSAGE:
            message = Message.read(stream, len(content))
            if message.channel_id not in self._channels:
                if not self._resync:
                    raise McapError(f"message on unknown channel {message.channel_id}")
                note = "messages on a channel whose definition was lost"
                if note not in self.damage:
                    self.damage.append(note)
                return
            topic, schema_id = self._channels[message.channel_id]
            raw = RawMessage(
                topic,
                self._schemas.get(schema_id, ""),
                message.log_time,
                message.sequence,
                bytes(message.data),
            )
            yield _Message(topic, raw)
        elif opcode == Opcode.METADATA:
            yield Metadata.read(stream)

    def _chunk_records(self, content: bytes) -> list[tuple[int, bytes]]:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(content)))
        if len(chunk.data) > _MAX_CHUNK or chunk.uncompressed_size > _MAX_CHUNK:
            raise McapError(f"chunk claims {chunk.uncompressed_size} bytes")
        if chunk.compression == "zstd":
            data = zstandard.ZstdDecompressor().decompress(
                chunk.data, max_output_size=chunk.uncompressed_size
            )
        elif chunk.compression == "":
            data = bytes(chunk.data)
        else:
            raise McapError(f"chunk compression {chunk.compression!r} is not supported here")
        if len(data) != chunk.uncompressed_size:
            raise McapError("chunk decompresses to another size than it claims")
        if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
            raise McapError("chunk does not match its CRC")
        out: list[tuple[int, bytes]] = []
        at = 0
        while at < len(data):
            if at + 9 > len(data):
                raise McapError("chunk ends inside a record header")
            opcode, length = data[at], int.from_bytes(data[at + 1 : at + 9], "little")
            if at + 9 + length > len(data):
                raise McapError("chunk record is longer than the chunk")
            out.append((opcode, data[at + 9 : at + 9 + length]))
            at += 9 + length
        return out


class Recovery:
    """Reads every message of every intact chunk of a damaged log, in file order.

    A chunk whose CRC does not match, or that does not decompress, is skipped and reading
    goes on with the next record; reading ends where the file is cut or a record's own
    length is damaged. Iterate :meth:`messages`; afterwards :attr:`stopped` says why reading
    ended before the end of the data section (None when it read to the end) and
    :attr:`skipped` lists the damaged chunks that were passed over.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.stopped: str | None = None
        self.skipped: list[str] = []

    def messages(self) -> Iterator[RawMessage]:
        try:
            check_log(self.path)
        except RecordingError as exc:
            if "truncated" not in str(exc):
                raise  # missing, a folder, empty, or not MCAP at all: nothing to recover
        with _open(self.path) as f:
            scan = _Scan(f, resync=True)
            try:
                for record in scan.records():
                    if isinstance(record, _Message):
                        yield record.raw
            except _CORRUPT as exc:
                self.stopped = _describe(exc)
            else:
                self.stopped = scan.ended
            self.skipped = list(scan.damage)


def frame_count(path: Path) -> int | None:
    """The frame count a log's metadata states (None when absent or unreadable): for
    progress bars, before any frame is read."""
    try:
        return frames_stated(read_metadata(path))
    except RecordingError:
        return None


def frames_stated(metadata: Sequence[tuple[str, Mapping[str, str]]]) -> int | None:
    """The frame count in metadata records already read (None when they state none)."""
    for name, doc in metadata:
        if name == LOG_METADATA and doc.get("frames", "").isdigit():
            return int(doc["frames"])
    return None
