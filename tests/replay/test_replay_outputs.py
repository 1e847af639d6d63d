"""run_replay never writes its results log over one of its logs or its model, whoever
calls it (the command line guards its outputs too, but a script calling the library does
not), and refuses before any frame is read."""

from __future__ import annotations

from pathlib import Path

import pytest
from builders import small_model, synthetic_rows, write_sequence

from streamplace.errors import UsageError
from streamplace.logs.pack import pack
from streamplace.replay import run_replay


def test_the_results_log_is_never_a_log_or_the_model(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(6))
    log = pack([seq], tmp_path / "a.mcap", progress=False).output
    model = small_model(tmp_path / "m.safetensors")
    before = {p: p.read_bytes() for p in (log, model)}
    for out in (log, model):
        with pytest.raises(UsageError, match="the output is also an input"):
            run_replay([log], model, out=out, force=True)
    assert {p: p.read_bytes() for p in (log, model)} == before
