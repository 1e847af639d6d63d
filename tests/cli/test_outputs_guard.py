"""No command replaces what it reads, ``--force`` or not: an output that is an input (by
path, through a symbolic link, or a hard link), two outputs on one path, and an output that
is a link (``-o /dev/stdout``) are each refused in one line, before any work, and the
user's file keeps its bytes."""

from __future__ import annotations

import contextlib
import io
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from replaylab import as_command

import streamplace.classifier.training as training_module
import streamplace.replay.pipeline as pipeline_module
from streamplace.atomic import check_output
from streamplace.cli import (
    CheckRequest,
    PackRequest,
    TrainRequest,
    run_check,
    run_filters,
    run_pack,
    run_train,
)
from streamplace.cli.classifier import FiltersRequest
from streamplace.cli.replay import ReplayRequest, run_replay_command
from streamplace.cli.view import ViewRequest, run_view

RECORDINGS = Path(__file__).resolve().parents[2] / "recordings"
CLIP = "twin3-turn-in-place"


@pytest.fixture
def lab(tmp_path: Path) -> dict[str, Path]:
    """Copies of a committed clip, its golden and the recordings' model."""
    out = {
        "log": tmp_path / f"{CLIP}.mcap",
        "golden": tmp_path / f"{CLIP}.golden.json",
        "model": tmp_path / "model.safetensors",
    }
    shutil.copy(RECORDINGS / f"{CLIP}.mcap", out["log"])
    shutil.copy(RECORDINGS / f"{CLIP}.golden.json", out["golden"])
    shutil.copy(RECORDINGS / "model.safetensors", out["model"])
    return out


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(a log, the results log of its replay, 20 frames), made once."""
    root = tmp_path_factory.mktemp("guard-results")
    log = root / f"{CLIP}.mcap"
    shutil.copy(RECORDINGS / f"{CLIP}.mcap", log)
    out = root / "results.mcap"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = run_replay_command(
            ReplayRequest(
                (log,), RECORDINGS / "model.safetensors", out=out, progress=False, max_frames=20
            )
        )
    assert code == 0
    return log, out


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if a replay or a training starts: the guard comes before any work."""

    def refuse(*args: object, **kw: object) -> None:
        raise AssertionError("the command started its work despite a refused output")

    monkeypatch.setattr(pipeline_module._Replay, "prepare", refuse)
    monkeypatch.setattr(training_module, "train_model", refuse)
    monkeypatch.setattr(training_module, "draw_filters", refuse)


def one_line(capsys: pytest.CaptureFixture[str], *fragments: str) -> str:
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1, err
    assert err[0].startswith("streamplace: ") and "Traceback" not in err[0], err
    for fragment in fragments:
        assert fragment in err[0], err[0]
    return err[0]


def snapshot(folder: Path) -> dict[str, bytes | str]:
    """Every entry of ``folder``: a file's bytes, a link's target."""
    return {
        p.name: (os.readlink(p) if p.is_symlink() else p.read_bytes())
        for p in sorted(folder.iterdir())
    }


def replay(lab: dict[str, Path], **kw: object) -> int:
    return as_command(ReplayRequest((lab["log"],), lab["model"], progress=False, **kw))  # type: ignore[arg-type]


# ------------------------------------------------------------ an output that is an input


@pytest.mark.parametrize("option", ["out", "rrd"])
@pytest.mark.parametrize("victim", ["model", "log"])
@pytest.mark.parametrize("how", ["same", "link", "hardlink"])
def test_replay_refuses_an_output_that_is_its_model_or_log(
    lab, tmp_path: Path, capsys, no_work, option: str, victim: str, how: str
) -> None:
    target = lab[victim]
    if how == "link":
        (tmp_path / "alias").symlink_to(target.name)
        target = tmp_path / "alias"
    elif how == "hardlink":
        os.link(lab[victim], tmp_path / "alias")
        target = tmp_path / "alias"
    before = snapshot(tmp_path)
    code = replay(lab, force=True, **{option: target})
    assert code == 2
    one_line(capsys, str(target), "is also an input", "choose another")
    assert snapshot(tmp_path) == before


def test_train_refuses_a_model_path_that_reaches_its_log(
    lab, tmp_path: Path, capsys, no_work
) -> None:
    alias = tmp_path / "new.safetensors"
    alias.symlink_to(lab["log"].name)
    before = snapshot(tmp_path)
    assert run_train(TrainRequest((lab["log"],), alias, force=True, progress=False)) == 2
    one_line(capsys, str(alias), "is also an input")
    assert snapshot(tmp_path) == before


def test_filters_never_draw_over_the_model(lab, tmp_path: Path, capsys, no_work) -> None:
    """Today cv2 writes the PNG through a link named .png: the model became a picture."""
    alias = tmp_path / "filters.png"
    alias.symlink_to(lab["model"].name)
    before = snapshot(tmp_path)
    assert run_filters(FiltersRequest(lab["model"], alias, force=True)) == 2
    one_line(capsys, str(alias), "is also an input")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("victim", ["model", "log"])
def test_check_update_never_rewrites_the_clip_or_the_model(
    lab, tmp_path: Path, capsys, victim: str
) -> None:
    before = snapshot(tmp_path)
    code = run_check(CheckRequest(lab["log"], lab["model"], lab[victim], update=True))
    assert code == 2
    one_line(capsys, str(lab[victim]), "is also an input")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("victim", ["results", "log"])
def test_view_never_draws_over_its_results_or_its_log(
    results, capsys, monkeypatch: pytest.MonkeyPatch, victim: str
) -> None:
    """The results log given, and the log the results name (found, not given)."""
    log, out = results
    target = out if victim == "results" else log
    before = target.read_bytes()
    code = run_view(ViewRequest((out,), rrd=target, force=True))
    assert code == 2
    one_line(capsys, str(target), "is also an input")
    assert target.read_bytes() == before


def test_pack_never_replaces_its_label_file(tmp_path: Path, capsys) -> None:
    from builders import synthetic_rows, write_sequence

    seq = write_sequence(tmp_path / "saarbruecken" / "seq1_cloudy1", synthetic_rows(4))
    places = seq / "localization" / "places.lst"
    alias = tmp_path / "log.mcap"
    alias.symlink_to(places)
    before = places.read_bytes()
    assert run_pack(PackRequest((seq,), alias, force=True, progress=False)) == 2
    one_line(capsys, str(alias), "is also an input")
    assert places.read_bytes() == before and alias.is_symlink()


# ------------------------------------------------------------------- two outputs, one path


@pytest.mark.parametrize("how", ["same", "link"])
def test_replay_refuses_two_outputs_on_one_path_before_any_frame(
    lab, tmp_path: Path, capsys, no_work, how: str
) -> None:
    out = tmp_path / "x.mcap"
    rrd = out if how == "same" else tmp_path / "alias.rrd"
    if how == "link":
        rrd.symlink_to(out.name)  # a dangling link to where -o writes
    before = snapshot(tmp_path)
    assert replay(lab, out=out, rrd=rrd) == 2
    one_line(capsys, str(rrd), "given to both --output and --rrd")
    assert snapshot(tmp_path) == before
    assert not out.exists()


# --------------------------------------------------------------- an output that is a link


@pytest.mark.parametrize("dangling", [False, True])
def test_an_output_that_is_a_link_is_never_replaced_by_a_file(
    lab, tmp_path: Path, capsys, no_work, dangling: bool
) -> None:
    elsewhere = tmp_path / "elsewhere.mcap"
    if not dangling:
        elsewhere.write_bytes(b"the user's file")
    link = tmp_path / "out.mcap"
    link.symlink_to(elsewhere)
    before = snapshot(tmp_path)
    assert replay(lab, out=link, force=True) == 2
    one_line(capsys, str(link), "is a symbolic link", "regular file")
    assert snapshot(tmp_path) == before


def test_dev_stdout_is_refused_not_replaced(lab, capsys, no_work) -> None:
    """``-o /dev/stdout`` with stdout in a file: the check passed, and the final rename
    replaced the system's /dev/stdout link with a regular file."""
    assert replay(lab, out=Path("/dev/stdout"), force=True) == 2
    one_line(capsys, "/dev/stdout", "is a symbolic link")
    assert Path("/dev/stdout").is_symlink()


@pytest.mark.parametrize(
    "check",
    [
        lambda p: check_output(p, force=True),
        lambda p: check_output(p, force=False),
    ],
)
def test_check_output_refuses_a_link(tmp_path: Path, check: Callable[[Path], None]) -> None:
    from streamplace.errors import UsageError

    (tmp_path / "real").write_bytes(b"keep")
    link = tmp_path / "out"
    link.symlink_to("real")
    with pytest.raises(UsageError, match="is a symbolic link"):
        check(link)
    assert link.is_symlink() and (tmp_path / "real").read_bytes() == b"keep"
