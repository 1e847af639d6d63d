"""The demo's work folder: written only when new, empty or made by a demo (or with
--force), and never over a file the demo did not write; each refusal is one line naming
the path, before any work, and the user's files keep their bytes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import streamplace.twin.job as job_module
from streamplace.console import guarded
from streamplace.demo import MARKER, DemoConfig, run_demo


def one_line(capsys: pytest.CaptureFixture[str], *fragments: str) -> str:
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1, err
    assert err[0].startswith("streamplace: ") and "Traceback" not in err[0], err
    for fragment in fragments:
        assert fragment in err[0], err[0]
    return err[0]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.fixture
def no_render(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if the demo starts rendering: a refused folder is refused first."""

    def refuse(*args: object, **kw: object) -> None:
        raise AssertionError("the demo started despite a refused work folder")

    monkeypatch.setattr(job_module, "render_sequence", refuse)


def test_demo_refuses_a_folder_it_did_not_make(tmp_path: Path, capsys, no_render) -> None:
    (tmp_path / "notes.txt").write_bytes(b"the user's notes")
    before = snapshot(tmp_path)
    code = guarded(lambda: run_demo(tmp_path, progress=False))
    assert code == 2
    one_line(capsys, str(tmp_path), "holds files demo did not write (notes.txt)", "force to write")
    assert snapshot(tmp_path) == before and not (tmp_path / MARKER).exists()


@pytest.mark.parametrize(
    "name", ["twin3-seq1_cloudy1.mcap", "demo.rrd", "model.safetensors", "report"]
)
def test_demo_never_replaces_a_file_of_its_names_force_or_not(
    tmp_path: Path, capsys, no_render, name: str
) -> None:
    """Today the demo replaces (or reuses as its own) a user's file named as its outputs."""
    user = tmp_path / name
    if name == "report":
        user.mkdir()
        (user / "report.md").write_bytes(b"the user's report")
    else:
        user.write_bytes(b"the user's file")
    before = snapshot(tmp_path)
    code = guarded(lambda: run_demo(tmp_path, DemoConfig(), progress=False, force=True))
    assert code == 2
    one_line(capsys, f"{user}: not written by demo", "never replaced")
    assert snapshot(tmp_path) == before and not (tmp_path / MARKER).exists()


def test_demo_takes_a_new_folder_and_its_own_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A new folder is the demo's (its marker seals the folders it makes); a second demo into it
    needs no --force."""

    class StopError(Exception):
        pass

    def stop(*args: object, **kw: object) -> None:
        raise StopError

    monkeypatch.setattr(job_module, "render_sequence", stop)
    work = tmp_path / "work"
    for _ in range(2):
        with pytest.raises(StopError):
            run_demo(work, progress=False)
    doc = json.loads((work / MARKER).read_text())
    assert {"twin", "report"} == set(doc["folders"]) and doc["files"] == {}
