"""Results logs edited the way a damaged or hand-made one could be: the MCAP is copied
record by record with the real MCAP reader and writer, and an edit may change, drop or add
any message's JSON or any metadata record."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

#: (topic, frame, message) -> the message to write instead (bytes: written as they are;
#: None: the message is dropped)
MessageEdit = Callable[[str, int, Any], "Any | bytes | None"]
#: metadata records (name -> record) -> the records to write
MetadataEdit = Callable[[dict[str, dict[str, str]]], dict[str, dict[str, str]]]


def rewrite(
    src: Path,
    dst: Path,
    message: MessageEdit | None = None,
    metadata: MetadataEdit | None = None,
) -> Path:
    """A copy of the results log ``src`` at ``dst``, with ``message`` and ``metadata``
    applied."""
    with src.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        messages = [(c.topic, m) for _, c, m in reader.iter_messages()]
        records = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
    with dst.open("wb") as g:
        writer = Writer(g, compression=CompressionType.ZSTD)
        writer.start(profile="", library="test")
        schemas = {
            sid: writer.register_schema(s.name, s.encoding, s.data)
            for sid, s in summary.schemas.items()
        }
        channels = {
            c.topic: writer.register_channel(c.topic, c.message_encoding, schemas[c.schema_id])
            for c in summary.channels.values()
        }
        for topic, m in messages:
            data: Any = m.data
            if message is not None:
                doc = message(topic, m.sequence, json.loads(m.data))
                if doc is None:
                    continue
                data = doc if isinstance(doc, bytes) else json.dumps(doc).encode()
            writer.add_message(channels[topic], m.log_time, data, m.publish_time, m.sequence)
        for name, record in (records if metadata is None else metadata(records)).items():
            writer.add_metadata(name, record)
        writer.finish()
    return dst


def edit_frame(topic: str, frame: int, change: Callable[[dict[str, Any]], Any]) -> MessageEdit:
    """An edit that applies ``change`` to the message of ``topic`` at ``frame`` only."""

    def edit(t: str, f: int, doc: Any) -> Any:
        return change(doc) if (t, f) == (topic, frame) else doc

    return edit
