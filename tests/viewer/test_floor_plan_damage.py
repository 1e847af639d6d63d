"""A damaged floor plan in a log's metadata (``streamplace.floorplan``): the map is drawn
without it, and both ``replay`` to Rerun and ``view`` say so once, in one line naming the
log and what is wrong with its plan; no numpy RuntimeWarning (nor Rerun's wrapping of one)
gets out. The records are damaged with the real mcap reader and writer
(:func:`builders.rewrite_log`)."""

from __future__ import annotations

import contextlib
import io
import json
import math
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from builders import rewrite_log
from rrdread import read
from viewerlab import T0, drive

from streamplace.cli.replay import ReplayRequest, run_replay_command
from streamplace.cli.view import ViewRequest, run_view
from streamplace.logs import FLOORPLAN_METADATA, SequenceMeta, create_log
from streamplace.viewer import paths as P  # noqa: N812

#: a numpy RuntimeWarning is an error here; so is Rerun's RerunWarning, which is how Rerun
#: passes one on when it is an error
pytestmark = pytest.mark.filterwarnings(
    "error::RuntimeWarning", "error::rerun.error_utils.RerunWarning"
)

PLAN: dict[str, Any] = {
    "walls": [[-1, -1, 13, -1], [-1, 3, 13, 3], [-1, -1, -1, 3], [13, -1, 13, 3]],
    "rooms": [["CR-A", 1.0, 1.0], ["1PO1-A", 5.0, 1.0], ["KT-A", 9.0, 1.0]],
}
SEQUENCES = ("seq1_cloudy2", "seq1_cloudy3")
WALLS = "/" + P.FLOOR_PLAN + "/0/walls"


def _text(plan: Any) -> str:
    return json.dumps(plan, separators=(",", ":"), sort_keys=True)  # as pack writes it


@pytest.fixture(scope="module")
def plan_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two drives of one lab, each with the lab's floor plan (the same record text)."""
    path = tmp_path_factory.mktemp("plan") / "plan.mcap"
    with create_log(path) as writer:
        for k, name in enumerate(SEQUENCES):
            meta = SequenceMeta("COLD twin", "saarbruecken", name, "cloudy", "A", "test")
            writer.add_sequence(meta, list(drive(k + 2, T0 + k * 3_600 * 10**9)), [])
            writer.add_floorplan(meta.key, _text(PLAN))
    return path


Change = Callable[[dict[str, str]], dict[str, str]]  #: a floor plan record, changed


def _damaged(src: Path, dst: Path, change: Change) -> Path:
    return rewrite_log(
        src, dst, metadata=lambda name, doc: change(doc) if name == FLOORPLAN_METADATA else doc
    )


def _plan_edit(edit: Callable[[dict[str, Any]], None]) -> Change:
    def change(doc: dict[str, str]) -> dict[str, str]:
        plan = json.loads(doc["json"])
        edit(plan)
        return {**doc, "json": _text(plan)}

    return change


def _set(key: str, i: int, j: int, value: Any) -> Change:
    def edit(plan: dict[str, Any]) -> None:
        plan[key][i][j] = value

    return _plan_edit(edit)


def _replay_and_view(
    log: Path, model: Path, tmp: Path, capsys: pytest.CaptureFixture[str]
) -> tuple[list[str], list[str], Path, Path]:
    """(replay's stderr lines, view's, replay's .rrd, view's .rrd)."""
    results, replay_rrd, view_rrd = tmp / "results.mcap", tmp / "replay.rrd", tmp / "view.rrd"
    with contextlib.redirect_stdout(io.StringIO()):
        request = ReplayRequest((log,), model, out=results, rrd=replay_rrd, progress=False)
        code = run_replay_command(request)
    assert code == 0
    replay_err = capsys.readouterr().err
    assert run_view(ViewRequest((log, results), rrd=view_rrd)) == 0
    view_err = capsys.readouterr().err
    for err in (replay_err, view_err):
        assert "Traceback" not in err
        assert "RuntimeWarning" not in err
    return replay_err.splitlines(), view_err.splitlines(), replay_rrd, view_rrd


def _said(lines: list[str]) -> list[str]:
    return [line for line in lines if "floor plan" in line]


def test_control_a_sound_floor_plan_is_drawn_once_without_a_word(
    plan_log: Path, vlab, tmp_path: Path, capsys
) -> None:
    replay_lines, view_lines, *rrds = _replay_and_view(plan_log, vlab[1], tmp_path, capsys)
    assert _said(replay_lines) == [] and _said(view_lines) == []
    for rrd in rrds:
        rec = read(rrd)
        assert len(rec.static[WALLS]["LineStrips2D:strips"]) == len(PLAN["walls"])
        assert not any(e.startswith("/" + P.FLOOR_PLAN + "/1") for e in rec.static)  # once


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        pytest.param(
            _set("walls", 1, 3, math.nan),
            "wall 1's y1 is not a finite number (got NaN)",
            id="nan",
        ),
        pytest.param(
            _set("walls", 0, 0, math.inf),
            "wall 0's x0 is not a finite number (got Infinity)",
            id="infinity",
        ),
        pytest.param(
            _set("rooms", 0, 1, 1e300),
            "room 0's x is 1e+300 m, beyond the 1e+07 m a map can hold",
            id="overflows-float32",
        ),
        pytest.param(
            _set("rooms", 1, 2, "1.0"),
            'room 1\'s y is not a number (got "1.0")',
            id="string-coordinate",
        ),
        pytest.param(
            _set("rooms", 0, 0, "corridor"),
            "room 0: 'corridor' is not a COLD room label (<category><instance>-<part>)",
            id="not-a-label",
        ),
        pytest.param(
            _plan_edit(lambda plan: plan["walls"].__setitem__(2, [0, 0, 1])),
            "wall 2 is not [x0, y0, x1, y1] (got [0, 0, 1])",
            id="short-wall",
        ),
        pytest.param(
            _plan_edit(lambda plan: plan.pop("walls")),
            "'walls' is not a list of [x0, y0, x1, y1]",
            id="no-walls",
        ),
        pytest.param(
            lambda doc: {**doc, "json": "{walls"}, "its 'json' field is not JSON", id="not-json"
        ),
        pytest.param(
            lambda doc: {k: v for k, v in doc.items() if k != "json"},
            "no 'json' field",
            id="no-json-field",
        ),
    ],
)
def test_a_damaged_floor_plan_is_said_once_by_replay_and_view(
    plan_log: Path, vlab, tmp_path: Path, capsys, change: Any, problem: str
) -> None:
    log = _damaged(plan_log, tmp_path / "damaged.mcap", change)
    replay_lines, view_lines, *rrds = _replay_and_view(log, vlab[1], tmp_path, capsys)
    message = (
        f"{log}: its floor plan ({FLOORPLAN_METADATA} of saarbruecken/{SEQUENCES[0]}) is "
        f"damaged: {problem}; the map is drawn without it"
    )
    assert _said(replay_lines) == [f"streamplace: warning: {message}"]
    assert _said(view_lines) == [f"streamplace: warning: {message}"]
    for rrd in rrds:
        rec = read(rrd)
        assert not any(e.startswith("/" + P.FLOOR_PLAN) for e in rec.static)
        assert "/" + P.POSE in rec.rows  # the map itself is drawn


def test_view_draws_the_floor_plan_of_the_log_it_found_beside_the_results(
    plan_log: Path, vlab, tmp_path: Path, capsys
) -> None:
    """The results name the log where the replay read it; moved beside the results, the
    log is found there, and its floor plan is drawn from there."""
    first, moved = tmp_path / "first", tmp_path / "moved"
    first.mkdir()
    moved.mkdir()
    log = shutil.copy(plan_log, first / "plan.mcap")
    with contextlib.redirect_stdout(io.StringIO()):
        request = ReplayRequest((log,), vlab[1], out=first / "results.mcap", progress=False)
        code = run_replay_command(request)
    assert code == 0
    for name in ("plan.mcap", "results.mcap"):
        shutil.move(first / name, moved / name)
    capsys.readouterr()
    rrd = tmp_path / "view.rrd"
    assert run_view(ViewRequest((moved / "results.mcap",), rrd=rrd)) == 0
    assert _said(capsys.readouterr().err.splitlines()) == []
    rec = read(rrd)
    assert len(rec.static[WALLS]["LineStrips2D:strips"]) == len(PLAN["walls"])
