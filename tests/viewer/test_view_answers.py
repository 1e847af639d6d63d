"""What a results log's settings say the replay answered for every frame is in its
messages: the fixed-lag smoother's answers (``lag``, every replay) and the offline
smoothing (``smooth``). A stream missing whole is one warning line (its tracks stay empty,
the rest is drawn right); a stream missing some frames is refused (a state track holds its
last state over a missing frame: it would show answers the replay never gave)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from resultslab import rewrite
from rrdread import read

from streamplace.cli.view import ViewRequest, run_view
from streamplace.logs import read_metadata
from streamplace.viewer import paths as P  # noqa: N812

Records = dict[str, dict[str, str]]


def _log(results: Path) -> Path:
    return Path(json.loads(dict(read_metadata(results))["streamplace.results"]["logs"])[0])


def _settings(results: Path) -> dict[str, Any]:
    return json.loads(dict(read_metadata(results))["streamplace.results"]["settings"])


def _drop(topic: str, frames: range | None = None):
    def edit(t: str, f: int, doc: Any) -> Any:
        return None if t == topic and (frames is None or f in frames) else doc

    return edit


def _lines(capsys: pytest.CaptureFixture[str]) -> list[str]:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return [line for line in err.strip().splitlines() if line.startswith("streamplace:")]


def test_control_every_answer_there_is_drawn_without_a_word(
    replayed, tmp_path: Path, capsys
) -> None:
    _, results, _ = replayed
    assert _settings(results)["smooth"] is True
    same = rewrite(results, tmp_path / "results.mcap")
    rrd = tmp_path / "x.rrd"
    assert run_view(ViewRequest((_log(results), same), rrd=rrd)) == 0
    assert _lines(capsys) == []
    rec = read(rrd)
    assert "/" + P.track("lagged") in rec.rows
    assert "/" + P.track("smoothed") in rec.rows


def test_every_lagged_answer_removed_is_a_warning(replayed, tmp_path: Path, capsys) -> None:
    _, results, _ = replayed
    lag = _settings(results)["lag"]
    bad = rewrite(results, tmp_path / "results.mcap", _drop("/place/lagged"))
    rrd = tmp_path / "x.rrd"
    assert run_view(ViewRequest((_log(results), bad), rrd=rrd)) == 0
    assert _lines(capsys) == [
        f"streamplace: warning: {bad}: its settings say lag {lag:g} s: the fixed-lag smoother "
        "answered every frame, but it holds no /place/lagged; the lagged track is empty"
    ]
    rec = read(rrd)
    assert "/" + P.track("lagged") not in rec.rows
    assert "/" + P.track("filtered") in rec.rows  # the rest is drawn


def test_every_smoothed_answer_removed_is_a_warning(replayed, tmp_path: Path, capsys) -> None:
    _, results, _ = replayed
    bad = rewrite(results, tmp_path / "results.mcap", _drop("/place/smoothed"))
    assert run_view(ViewRequest((_log(results), bad), rrd=tmp_path / "x.rrd")) == 0
    assert _lines(capsys) == [
        f"streamplace: warning: {bad}: its settings say smooth: every drive was smoothed "
        "(forward-backward, Viterbi), but it holds no /place/smoothed; the smoothed and "
        "Viterbi tracks are empty"
    ]


def test_control_no_smoothed_answer_without_smooth_is_no_warning(
    replayed, tmp_path: Path, capsys
) -> None:
    """A replay without --smooth writes no /place/smoothed: nothing is missing."""
    _, results, _ = replayed

    def unsmoothed(records: Records) -> Records:
        record = records["streamplace.results"]
        record["settings"] = json.dumps({**json.loads(record["settings"]), "smooth": False})
        return records

    bad = rewrite(results, tmp_path / "results.mcap", _drop("/place/smoothed"), metadata=unsmoothed)
    assert run_view(ViewRequest((_log(results), bad), rrd=tmp_path / "x.rrd")) == 0
    assert _lines(capsys) == []


@pytest.mark.parametrize(
    ("topic", "said"),
    [
        ("/place/lagged", "lag 1 s: the fixed-lag smoother answered every frame"),
        ("/place/smoothed", "smooth: every drive was smoothed (forward-backward, Viterbi)"),
    ],
)
def test_some_answers_removed_are_refused_naming_the_first(
    replayed, tmp_path: Path, capsys, topic: str, said: str
) -> None:
    _, results, figures = replayed
    assert _settings(results)["lag"] == 1.0
    bad = rewrite(results, tmp_path / "results.mcap", _drop(topic, range(50, 60)))
    rrd = tmp_path / "x.rrd"
    assert run_view(ViewRequest((_log(results), bad), rrd=rrd)) == 1
    assert _lines(capsys) == [
        f"streamplace: {bad}: {topic} frame 50: no answer for the frame (10 of its "
        f"{figures['frames']} frames have none), though its settings say {said}"
    ]
    assert not rrd.exists()
