"""The demo's work folder resumed, or over a marker a person edited: the marker is a claim,
not proof (streamplace.outdir seals what the demo wrote), so no file of the person's is
ever replaced or deleted, whatever the marker says."""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import pytest
from forgery import forged_marker, person_files, plant, unchanged
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from profiles import examples

import streamplace.twin.job as job_module
from streamplace.console import guarded
from streamplace.demo import MARKER, DemoConfig, run_demo

#: each test runs a short demo
pytestmark = pytest.mark.slow

#: A short demo: every 25th frame, a few epochs, one test drive.
SHORT = DemoConfig(every=25, epochs=(3, 2), test_runs=((1, "night", 2),))
#: The person's files a forged marker may name: the demo's own output names among them.
NAMES = [
    "demo.rrd",
    "model.safetensors",
    ".model.key",
    "report.json",
    "filters.png",
    "twin3-seq1_cloudy1.mcap",
    "notes.txt",
    "report/report.md",
    "twin/notes.txt",
]


@pytest.fixture(scope="module")
def genuine(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The marker of a work folder a demo wrote (another folder than the forger's)."""
    work = tmp_path_factory.mktemp("genuine")
    assert run_demo(work, SHORT, progress=False) == 0
    doc: dict[str, Any] = json.loads((work / MARKER).read_text())
    return doc


def test_a_resumed_demo_never_replaces_a_file_put_under_a_name_it_had_not_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Interrupted while rendering: a demo.rrd a person then puts there is refused by the
    resumed demo, before any work."""

    def interrupt(*args: object, **kw: object) -> None:
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(job_module, "render_sequence", interrupt)
        assert guarded(lambda: run_demo(tmp_path, SHORT, progress=False)) == 130
    (tmp_path / "demo.rrd").write_bytes(b"the person's recording")
    capsys.readouterr()
    assert guarded(lambda: run_demo(tmp_path, SHORT, progress=False)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{tmp_path / 'demo.rrd'}: not written by demo" in err[0], err
    assert (tmp_path / "demo.rrd").read_bytes() == b"the person's recording"


_examples = itertools.count()


@settings(
    max_examples=examples(6),
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(files=person_files(NAMES), force=st.booleans(), draw=st.data())
def test_a_forged_marker_never_costs_a_persons_file(
    tmp_path: Path, genuine: dict[str, Any], files: dict[str, bytes], force: bool, draw: Any
) -> None:
    """Pending names, the person's own digests, copied seals, their subfolders, traversals:
    whatever the demo does (refuse, or write beside), each of their files keeps its bytes."""
    root = tmp_path / str(next(_examples))
    work = root / "work"
    work.mkdir(parents=True)
    outside = {"outside.txt": b"a person's file beside the work folder\n"}
    (root / "outside.txt").write_bytes(outside["outside.txt"])
    plant(work, files, work / MARKER, draw.draw(forged_marker("demo", files, genuine)))
    code = guarded(lambda: run_demo(work, SHORT, progress=False, force=force))
    assert code in (0, 2)
    assert unchanged(work, files) == []
    assert unchanged(root, outside) == []


def test_a_demo_log_replaced_by_a_shorter_one_is_refused_on_the_rerun(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The training log of an earlier demo, replaced by another (shorter) drive: the rerun
    refuses it in one line (it is no longer the demo's), before any work."""
    assert run_demo(tmp_path, SHORT, progress=False) == 0
    train, other = tmp_path / "twin3-seq1_cloudy1.mcap", tmp_path / "twin3-seq1_night2.mcap"
    shorter = other.read_bytes()
    assert len(shorter) < train.stat().st_size
    train.write_bytes(shorter)
    capsys.readouterr()
    assert guarded(lambda: run_demo(tmp_path, SHORT, progress=False)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{train}: not written by demo" in err[0], err
    assert train.read_bytes() == shorter
