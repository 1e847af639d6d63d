"""run_replay never writes its results log over one of its logs or its model, whoever
calls it (the command line guards its outputs too, but a script calling the library does
not), and refuses before any frame is read."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from builders import small_model, synthetic_rows, write_sequence
from mcap.reader import make_reader
from processes import HANG

from streamplace.atomic import input_sha256
from streamplace.errors import UsageError
from streamplace.logs.pack import pack
from streamplace.replay import ResultsWriter, replay, run_replay


def test_the_results_log_is_never_a_log_or_the_model(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(6))
    log = pack([seq], tmp_path / "a.mcap", progress=False).output
    model = small_model(tmp_path / "m.safetensors")
    before = {p: p.read_bytes() for p in (log, model)}
    for out in (log, model):
        with pytest.raises(UsageError, match="the output is also an input"):
            run_replay([log], model, out=out, force=True)
    assert {p: p.read_bytes() for p in (log, model)} == before


def test_a_replay_without_rerun_outputs_does_not_import_rerun(lab, tmp_path: Path) -> None:
    """rerun-sdk (slow to import) is loaded only for ``--rrd``, ``--spawn`` or
    ``--connect``: the command, run in a fresh process with a results log only."""
    log, model = lab
    out = tmp_path / "results.mcap"
    code = (
        "import sys\n"
        "from streamplace.cli import main\n"
        "try:\n"
        f"    main.main(['replay', {str(log)!r}, '--model', {str(model)!r}, "
        f"'--out', {str(out)!r}, '--no-progress'])\n"
        "except SystemExit as done:\n"
        "    assert done.code == 0, done.code\n"
        "assert 'rerun' not in sys.modules, 'rerun imported'\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=HANG, check=False
    )
    assert done.returncode == 0, done.stderr
    assert out.exists()


def test_a_results_writer_given_as_a_sink_states_the_logs_digests(lab, tmp_path: Path) -> None:
    """A caller's ResultsWriter (among ``sinks``, not ``out``) gets the inputs' digests as
    the replay's own results log does (``needs_digests``), never ``""``."""
    log, model = lab
    mine, theirs = tmp_path / "sink.mcap", tmp_path / "out.mcap"
    with ResultsWriter(mine) as writer:
        replay([log], model, [writer])
    run_replay([log], model, out=theirs)

    def digests(path: Path) -> list[str]:
        with path.open("rb") as f:
            meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
        return json.loads(meta["streamplace.results"]["log_sha256"])

    assert digests(mine) == digests(theirs) == [input_sha256(log)]
