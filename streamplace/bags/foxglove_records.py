"""The records of a Foxglove MCAP below its messages' content, for :mod:`.foxglove`: what
its summary section holds, its message index records, one pass over its data section, and
the topics (:class:`~streamplace.bags.messages.TopicInfo`) made of per-channel spans.

- ``_usable``: whether a summary section can stand for the data section (chunk indexes,
  statistics, every channel and schema the messages need); ``_schemas_known``: whether
  every channel's schema is in it;
- ``_index_times``: the log times a message index record lists, None when the record at an
  offset is not the channel's message index (the reader then passes over the data section);
- ``_DataSection``: the schema, channel, message (and metadata) records from the header to
  the DataEnd record, read by the mcap library's stream reader with CRCs checked; damage,
  a missing DataEnd record or a message on a channel not defined before it raise what
  :data:`~streamplace.logs.scanner.CORRUPT` lists; ``_scanned``: the messages on chosen
  topics in file order, each with its schema name and channel;
- ``_extend`` and ``_topic_infos``: spans (``[count, first, last]`` log times, by channel)
  merged into topics, channels that share a topic and a schema as one, sorted by topic.

Nothing here decodes a message (:mod:`.foxglove_decode` does) or warns: the caller says
what a damaged or unusable index means.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator, Mapping
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, DataEnd, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from streamplace.bags.foxglove_decode import _kind
from streamplace.bags.messages import TopicInfo

# --------------------------------------------------------------------------- index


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


# --------------------------------------------------------------------------- topics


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


# --------------------------------------------------------------------------- data section


_Item = tuple[str, Any, Any]  # schema name, channel, message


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
