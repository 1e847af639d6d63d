"""Reading MCAP logs lazily: raw messages first, decoding as a separate step.

- :func:`iter_raw`: a complete log's messages in log-time order, through the mcap library's
  index (CRCs validated), or through a scan of the data section when the index is damaged
  (:mod:`.scanner`);
- :func:`decode_frames` and :func:`iter_frames`: those messages joined into frames;
- :func:`read_metadata`, :func:`sequence_spans`, :func:`frame_count`: what the metadata
  records say.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any, NamedTuple

from google.protobuf.message import DecodeError
from mcap.reader import make_reader
from mcap.records import Metadata

from streamplace.cold import PlaceLabel, Pose
from streamplace.errors import ForeignLogError, RecordingError
from streamplace.logs.scanner import (
    CORRUPT,
    Scan,
    ScannedMessage,
    check_log,
    describe,
    foreign_mcap,
    open_log,
    summary_intact,
)
from streamplace.logs.topics import (
    FRAME_TOPICS,
    IMAGE_TOPIC,
    LABEL_TOPIC,
    LOG_METADATA,
    ODOM_TOPIC,
    POSE_TOPIC,
    SCHEMAS,
    SEQUENCE_METADATA,
    LogFrame,
    RawMessage,
    decode_image,
    decode_label,
    decode_pose,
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
    with open_log(path) as f:
        if not summary_intact(path, f):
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
        except CORRUPT as exc:
            raise RecordingError(f"{path}: corrupt MCAP log ({describe(exc)})") from None


def _scanned_messages(path: Path, f: IO[bytes], wanted: list[str] | None) -> Iterator[RawMessage]:
    scan = Scan(f, resync=False)
    try:
        for record in scan.records():
            if isinstance(record, ScannedMessage) and (wanted is None or record.topic in wanted):
                yield record.raw
    except CORRUPT as exc:
        raise RecordingError(f"{path}: corrupt MCAP log ({describe(exc)})") from None
    if scan.damage:
        raise RecordingError(f"{path}: corrupt MCAP log ({scan.damage[0]})")


_EXPECTED_SCHEMAS = SCHEMAS


def decode_frames(
    path: Path,
    messages: Iterable[RawMessage],
    metadata: Sequence[tuple[str, Mapping[str, str]]] = (),
) -> Iterator[LogFrame]:
    """Join the per-frame messages (by their shared ``sequence`` index) into frames.

    Frames are yielded in log-time order. A frame needs an image and a pose; the label is
    optional (a log without ground truth still replays). ``path`` only names the log in
    errors. The log's ``metadata`` records (none: no checks against them):

    - each sequence's time span (:func:`spans_of`) keeps its odometry off the frames of the
      next;
    - a frame labelled with another part than its sequence's (``CR-B`` in a part A
      sequence, :func:`parts_of`) is a :class:`RecordingError`, as ``pack`` refuses it in
      a COLD folder;
    - so is a frame labelled outside the label set the log states (:func:`label_set_stated`):
      ``pack`` writes the labels of its frames, so either was edited.
    """
    pending: dict[int, dict[str, RawMessage]] = {}
    odom: _Odom | None = None
    spans = spans_of(path, metadata)
    parts = parts_of(metadata)
    stated = label_set_stated(path, metadata)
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
            got = pending.pop(key)
            if IMAGE_TOPIC in got and POSE_TOPIC in got:
                yield _frame(path, index, got, odom, spans, parts, stated)
                index += 1
        if msg.topic == ODOM_TOPIC:
            odom = _Odom(msg.log_time_ns, _decode(path, msg, decode_pose))
            continue
        if msg.topic not in FRAME_TOPICS:
            continue
        got = pending.setdefault(msg.sequence, {})
        got[msg.topic] = msg
        if len(got) == len(FRAME_TOPICS):
            del pending[msg.sequence]
            yield _frame(path, index, got, odom, spans, parts, stated)
            index += 1
    for got in sorted(pending.values(), key=_time):
        if IMAGE_TOPIC in got and POSE_TOPIC in got:
            yield _frame(path, index, got, odom, spans, parts, stated)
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
            f"{path}: message {msg.sequence} on {msg.topic} does not decode ({describe(exc)})"
        ) from None


def _frame(
    path: Path,
    index: int,
    got: dict[str, RawMessage],
    odom: _Odom | None,
    spans: Mapping[str, tuple[int, int]],
    parts: Mapping[str, str],
    stated: set[str] | None,
) -> LogFrame:
    image = got[IMAGE_TOPIC]
    pose = _decode(path, got[POSE_TOPIC], decode_pose)
    label: PlaceLabel | None = None
    sequence = image_name = ""
    if LABEL_TOPIC in got:
        label, sequence, image_name = _decode(path, got[LABEL_TOPIC], decode_label)
        part = parts.get(sequence)
        if label is not None and part is not None and label.part != part:
            raise RecordingError(
                f"{path}: frame {index} ({image_name}) is labelled {label.text}, but its "
                f"sequence {sequence} is " + (f"part {part}" if part else "without parts")
            )
        if label is not None and stated is not None and label.text not in stated:
            raise RecordingError(
                f"{path}: frame {index} is labelled {label.text}, which the log's label set "
                f"{sorted(stated)} does not hold"
            )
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
    metadata = read_metadata(path) if metadata is None else metadata
    raw = iter_raw(path, [*FRAME_TOPICS, ODOM_TOPIC])
    return decode_frames(path, raw, metadata)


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


def parts_of(metadata: Sequence[tuple[str, Mapping[str, str]]]) -> dict[str, str]:
    """ "<lab>/<sequence>" -> its COLD part ("" for none), from the sequence metadata
    records that state one."""
    parts: dict[str, str] = {}
    for name, doc in metadata:
        if name == SEQUENCE_METADATA and isinstance(doc.get("part"), str):
            parts[f"{doc.get('lab')}/{doc.get('sequence')}"] = doc["part"]
    return parts


def read_metadata(path: Path) -> list[tuple[str, dict[str, str]]]:
    """All metadata records of a complete log, in file order.

    They are read by a scan of the data section (chunks are not decompressed), whose CRC
    is checked: metadata records are not inside chunks, so only that CRC covers them."""
    check_log(path)
    with open_log(path) as f:
        scan = Scan(f, resync=False, messages=False)
        try:
            records = [
                (r.name, dict(r.metadata)) for r in scan.records() if isinstance(r, Metadata)
            ]
        except CORRUPT as exc:
            raise RecordingError(f"{path}: corrupt MCAP log ({describe(exc)})") from None
    foreign = foreign_mcap(path, records)
    if foreign is not None:
        raise ForeignLogError(foreign)
    return records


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


def label_set_stated(
    path: Path, metadata: Sequence[tuple[str, Mapping[str, str]]]
) -> set[str] | None:
    """The label set in metadata records already read (None when they state none), as the
    writer stores it; a RecordingError naming ``path`` when it is not a list of labels."""
    for name, doc in metadata:
        if name != LOG_METADATA or "label_set" not in doc:
            continue
        try:
            labels = json.loads(doc["label_set"])
        except ValueError:
            labels = None
        if not isinstance(labels, list) or not all(isinstance(x, str) for x in labels):
            raise RecordingError(f"{path}: the log's label set is not a list of labels")
        return set(labels)
    return None
