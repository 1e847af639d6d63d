"""pack refuses a damaged image of its input, in one line naming the file."""

from __future__ import annotations

from pathlib import Path

import pytest
from builders import (
    corrupt_entropy,
    synthetic_rows,
    write_sequence,
)

from streamplace.cli import PackRequest, run_pack


def test_pack_refuses_corrupt_entropy_data(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(6))
    victim = sorted((seq / "std_cam").iterdir())[3]
    victim.write_bytes(corrupt_entropy(victim.read_bytes()))
    out = tmp_path / "o.mcap"
    assert run_pack(PackRequest((seq,), out, progress=False)) == 1
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1
    assert lines[0].startswith(f"streamplace: {victim}: corrupt JPEG")
    assert not out.exists()
