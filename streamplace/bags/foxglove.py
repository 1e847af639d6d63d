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

**Modules.** The schemas and encodings read, and the conversion of one message, are in
:mod:`.foxglove_decode` (its :data:`~.foxglove_decode.KINDS`,
:data:`~.foxglove_decode.ENCODINGS` and schema names are imported from there); the records
below the messages' content (the summary section, message index records, the pass over the
data section, topics made of spans) in :mod:`.foxglove_records`. This module holds the
three readers and what they decide: the choice of index or scan, the order and damage
checks, and the warnings.
"""

from __future__ import annotations

import contextlib
import os
import stat
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from mcap.reader import make_reader
from mcap.records import Channel, Header, Message, Metadata
from mcap.stream_reader import StreamReader

from streamplace.bags.foxglove_decode import _DECODE_ERRORS, _converter, _kind
from streamplace.bags.foxglove_records import (
    _DataSection,
    _extend,
    _index_times,
    _Item,
    _scanned,
    _schema_name,
    _schemas_known,
    _topic_infos,
    _usable,
)
from streamplace.bags.messages import IMAGE, BagMessage, Reading, TopicInfo
from streamplace.errors import RecordingError, StreamplaceWarning, TruncatedLogError
from streamplace.logs.scanner import CORRUPT, check_log, describe, open_log, summary_intact
from streamplace.logs.topics import MCAP_MAGIC

__all__ = [
    "foxglove_messages",
    "foxglove_topics",
    "is_foxglove_mcap",
]


_ROS2_PROFILE = "ros2"
#: The name streamplace writes its logs under (the header's library, schema and metadata names).
_STREAMPLACE = "streamplace"

#: What telling a file's kind may meet: besides damage, a file that cannot be read.
_UNREADABLE: tuple[type[BaseException], ...] = (OSError, *CORRUPT)
#: What reading messages may meet: damage, and a channel the summary lacks (KeyError).
_READ_ERRORS: tuple[type[BaseException], ...] = (*CORRUPT, KeyError)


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
    kind (:data:`~.foxglove_decode.KINDS`, None for a schema or an encoding not read
    here), message count and first and last log time, sorted by topic. Channels that share
    a topic and a schema are one topic. Read from the index when it is intact and complete,
    else by a pass over the data section (module docstring); ``recover``: see the module
    docstring.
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
