"""The hand-written MCAP scan: a log's data section read record by record, for checks
the mcap library does not make and for damaged files it cannot read.

- :func:`check_log`: a complete MCAP file, or an error saying what it is instead (a cut
  file raises :class:`~streamplace.errors.TruncatedLogError`);
- :func:`summary_intact`: the summary section (the index) against the footer's CRC;
- :class:`Scan`: the data section's records one after the other, chunk and data-section
  CRCs checked, damaged chunks skipped on request;
- :class:`Recovery`: every message of every intact chunk of a damaged log;
- :data:`CORRUPT` and :func:`describe`: what damaged bytes raise, and its one-line text.
"""

from __future__ import annotations

import contextlib
import io
import os
import stat
import struct
import warnings
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from zstandard import ZstdError

from streamplace.atomic import claim_input
from streamplace.errors import (
    ForeignLogError,
    RecordingError,
    StreamplaceWarning,
    TruncatedLogError,
)
from streamplace.logs.topics import MCAP_MAGIC, RawMessage

# --------------------------------------------------------------------------- the file


def check_log(path: Path) -> None:
    """Raise :class:`RecordingError` unless ``path`` is a complete MCAP file.

    Tells a missing file, a file that is not MCAP, and a truncated one (no footer magic)
    apart, so that the message says what is wrong; a truncated one raises
    :class:`~streamplace.errors.TruncatedLogError`, which :class:`Recovery` reads on from.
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
        if (path / "metadata.yaml").is_file():
            raise ForeignLogError(_pack_first(path, "a rosbag2 recording")) from None
        if _holds_bags(path):
            raise ForeignLogError(_pack_first(path, "a ROS 1 recording (.bag files)")) from None
        raise RecordingError(f"{path}: is a folder, not an MCAP log") from None
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read log: {exc.strerror}") from None
    if head != MCAP_MAGIC:
        if size == 0:
            raise RecordingError(f"{path}: empty file, not an MCAP log")
        if MCAP_MAGIC.startswith(head):
            raise TruncatedLogError(f"{path}: truncated MCAP log ({size} bytes, no header)")
        if head.startswith(b"#ROSBAG"):
            raise ForeignLogError(_pack_first(path, "a ROS 1 bag"))
        if head.startswith(b"SQLite f"):
            raise ForeignLogError(_pack_first(path, "a rosbag2 sqlite3 recording"))
        raise RecordingError(f"{path}: not an MCAP log (bad magic)")
    if size < 2 * len(MCAP_MAGIC) or tail != MCAP_MAGIC:
        raise TruncatedLogError(
            f"{path}: truncated MCAP log ({size} bytes, no footer); "
            "use 'streamplace info --recover' to see what is still readable"
        )


def _holds_bags(folder: Path) -> bool:
    """Whether ``folder`` holds ROS 1 ``.bag`` files (a drive recorded in several)."""
    try:
        return any(p.suffix == ".bag" for p in folder.iterdir())
    except OSError:
        return False


def _pack_first(path: Path, what: str) -> str:
    return (
        f"{path}: {what}, not a streamplace log: pack it first "
        f"(streamplace pack {path} [--labels ROOMS.csv] -o LOG.mcap)"
    )


def foreign_mcap(path: Path, metadata: list[tuple[str, dict[str, str]]]) -> str | None:
    """Why a complete MCAP file is another tool's rather than a streamplace log (its
    header's profile or library, and no ``streamplace.*`` record), as the one line that
    says to pack it first; None for a streamplace log (or one that may be)."""
    if any(name.startswith("streamplace.") for name, _ in metadata):
        return None
    try:
        with Path(path).open("rb") as f:
            head = f.read(4096)
    except OSError:
        return None
    strings = _header_strings(head)
    if strings is None or strings[1].startswith("streamplace"):
        return None
    profile, library = strings
    tool = f"profile {profile}" if profile else (f"written by {library}" if library else "")
    return _pack_first(Path(path), "an MCAP of another tool" + (f" ({tool})" if tool else ""))


def _header_strings(head: bytes) -> tuple[str, str] | None:
    """The profile and library of an MCAP header record at the start of ``head``."""
    at = len(MCAP_MAGIC) + 9  # magic, opcode, record length
    if not head.startswith(MCAP_MAGIC) or len(head) < at or head[len(MCAP_MAGIC)] != 0x01:
        return None
    out = []
    for _ in range(2):
        if len(head) < at + 4:
            return None
        size = int.from_bytes(head[at : at + 4], "little")
        out.append(head[at + 4 : at + 4 + size].decode("utf-8", "replace"))
        at += 4 + size
    return out[0], out[1]


def open_log(path: Path) -> IO[bytes]:
    try:
        return Path(path).open("rb")
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read log: {exc.strerror}") from None


#: What the mcap library and its decompressors raise on damaged bytes: its own errors, short
#: reads, CRC mismatches (a ValueError), zstd's ZstdError and lz4's RuntimeError, and an
#: allocation that a damaged length asks for.
CORRUPT: tuple[type[BaseException], ...] = (
    McapError,
    struct.error,
    ValueError,
    EOFError,
    ZstdError,
    RuntimeError,
    MemoryError,
    OverflowError,
)


def describe(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


# --------------------------------------------------------------------------- integrity

_FOOTER_SIZE = 1 + 8 + 20  # opcode, record length, summary_start, summary_offset_start, crc
_MAGIC_SIZE = len(MCAP_MAGIC)


def summary_intact(path: Path, f: IO[bytes]) -> bool:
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
class ScannedMessage:
    topic: str
    raw: RawMessage


#: A chunk may not claim to hold more than this (streamplace writes 1 MiB chunks): a damaged
#: size field must not become a huge allocation.
_MAX_CHUNK = 1 << 30


class Scan:
    """The records of an MCAP file's data section, read one after the other from the
    header to the DataEnd record (the summary section is not read).

    Every record is read whole (its length first), then parsed, so that damage inside one
    record cannot make the scan lose its place. A chunk whose CRC does not match, or that
    does not decompress or parse, is skipped and noted in :attr:`damage` when ``resync``,
    else the first such chunk ends the scan with an exception. The data section's CRC is
    checked at DataEnd. Raises what :data:`CORRUPT` lists on damage it cannot pass. With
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

    def records(self) -> Iterator[ScannedMessage | Metadata | Schema | Channel]:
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
    ) -> Iterator[ScannedMessage | Metadata | Schema | Channel]:
        if opcode == Opcode.CHUNK:
            if not self._messages:
                return
            try:
                inner = self._chunk_records(content)
            except CORRUPT as exc:
                if not self._resync:
                    raise
                self.damage.append(f"chunk at byte {at}: {describe(exc)}")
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
            yield ScannedMessage(topic, raw)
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
        # cut short: read what is there; missing, a folder or not MCAP at all: raised
        with contextlib.suppress(TruncatedLogError):
            check_log(self.path)
        with open_log(self.path) as f:
            scan = Scan(f, resync=True)
            try:
                for record in scan.records():
                    if isinstance(record, ScannedMessage):
                        yield record.raw
            except CORRUPT as exc:
                self.stopped = describe(exc)
            else:
                self.stopped = scan.ended
            self.skipped = list(scan.damage)
