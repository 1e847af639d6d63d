"""Reading MCAP logs lazily: raw messages first (:func:`iter_raw`), decoding as a separate
step (:func:`decode_frames`), CRCs validated; :class:`Recovery` for damaged files."""

from __future__ import annotations

import os
import struct
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, NamedTuple

from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from zstandard import ZstdError

from streamplace.cold import PlaceLabel, Pose
from streamplace.errors import RecordingError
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


def frame_count(path: Path) -> int | None:
    """The frame count a log's metadata states (None when absent or unreadable): for
    progress bars, before any frame is read."""
    try:
        for name, doc in read_metadata(path):
            if name == LOG_METADATA and doc.get("frames", "").isdigit():
                return int(doc["frames"])
    except RecordingError:
        return None
    return None
