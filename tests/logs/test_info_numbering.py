"""``info`` on a log whose messages are numbered otherwise than ``pack`` numbers them: every
message 0, or two frames to a number. The reader (and so ``train`` and ``replay``) joins
a frame's messages by number and log time; ``info`` joined them by number alone and
called 40 frames one."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
from builders import synthetic_rows, write_sequence
from click.testing import CliRunner
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from streamplace.cli import main
from streamplace.logs import iter_frames
from streamplace.logs.pack import pack


def renumbered(log: Path, out: Path, number: Callable[[int], int]) -> Path:
    """A copy of ``log`` with every message's sequence number mapped by ``number``."""
    with log.open("rb") as src, out.open("wb") as dst:
        reader = make_reader(src)
        writer = Writer(dst, compression=CompressionType.ZSTD, enable_data_crcs=True)
        writer.start(profile="", library="test")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic,
                    channel.message_encoding,
                    schemas[schema.id] if schema is not None else 0,
                )
            writer.add_message(
                channels[channel.id],
                message.log_time,
                message.data,
                message.publish_time,
                number(message.sequence),
            )
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, dict(record.metadata))
        writer.finish()
    return out


def summary(log: Path) -> dict[str, object]:
    result = CliRunner().invoke(main, ["info", str(log), "--json"])
    assert result.exit_code == 0, result.output
    doc: dict[str, object] = json.loads(result.stdout)
    return doc


@pytest.mark.parametrize("number", [lambda s: 0, lambda s: s // 2], ids=["all 0", "halved"])
def test_frames_are_counted_as_the_reader_joins_them(
    tmp_path: Path, number: Callable[[int], int]
) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(12))
    log = tmp_path / "run.mcap"
    pack([seq], log, progress=False)
    odd = renumbered(log, tmp_path / "odd.mcap", number)
    assert len(list(iter_frames(odd))) == 12
    want, got = summary(log), summary(odd)
    assert got["frames"] == want["frames"] == 12
    assert got["labels"] == want["labels"] == {"CR-A": 6, "PA-A": 6}
    assert got["duration_s"] == want["duration_s"]
