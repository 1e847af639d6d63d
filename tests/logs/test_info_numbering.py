"""``info`` on a log whose messages are numbered otherwise than ``pack`` numbers them: every
message 0, or two frames to a number. The reader (and so ``train`` and ``replay``) joins
a frame's messages by number and log time; ``info`` joined them by number alone and
called 40 frames one."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
from builders import rewrite_log, synthetic_rows, write_sequence
from click.testing import CliRunner

from streamplace.cli import main
from streamplace.logs import iter_frames
from streamplace.logs.pack import pack


def renumbered(log: Path, out: Path, number: Callable[[int], int]) -> Path:
    """A copy of ``log`` with every message's sequence number mapped by ``number``."""
    return rewrite_log(log, out, sequence=number)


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
