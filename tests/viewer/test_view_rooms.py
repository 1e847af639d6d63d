"""The room names of a results log: its ``streamplace.results`` record's ``rooms`` (the
model's label set, in posterior order) name every room index of its messages. ``view``
refuses, in one line naming the file and the contradiction, rooms that its summary or its
messages (a frame's truth index against the frame's label in its log) contradict: every
track, bar and colour would be drawn under wrong names."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from resultslab import rewrite

from streamplace.cli.view import ViewRequest, run_view
from streamplace.logs import read_metadata

Records = dict[str, dict[str, str]]


def _rooms(results: Path) -> list[str]:
    return json.loads(dict(read_metadata(results))["streamplace.results"]["rooms"])


def _log(results: Path) -> Path:
    return Path(json.loads(dict(read_metadata(results))["streamplace.results"]["logs"])[0])


def _set_rooms(rooms: list[str], *, record: bool = True, summary: bool = True):
    def edit(records: Records) -> Records:
        if record:
            records["streamplace.results"]["rooms"] = json.dumps(rooms)
        if summary:
            doc = json.loads(records["streamplace.summary"]["json"])
            doc["rooms"] = rooms
            records["streamplace.summary"]["json"] = json.dumps(doc)
        return records

    return edit


def _err_lines(capsys: pytest.CaptureFixture[str]) -> list[str]:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()


def test_control_the_same_records_rewritten_are_drawn(replayed, tmp_path: Path, capsys) -> None:
    _, results, _ = replayed
    same = rewrite(results, tmp_path / "results.mcap", metadata=_set_rooms(_rooms(results)))
    assert run_view(ViewRequest((_log(results), same), rrd=tmp_path / "x.rrd")) == 0
    lines = _err_lines(capsys)
    assert not [line for line in lines if "streamplace:" in line], lines
    assert (tmp_path / "x.rrd").exists()


def test_swapped_room_names_are_refused_naming_the_frame(replayed, tmp_path: Path, capsys) -> None:
    """The first and the last room swapped, in the record and the summary alike: only the
    messages (the truth index of a labelled frame) tell."""
    _, results, _ = replayed
    rooms = _rooms(results)
    swapped = [rooms[-1], *rooms[1:-1], rooms[0]]
    bad = rewrite(results, tmp_path / "results.mcap", metadata=_set_rooms(swapped))
    log = _log(results)
    assert run_view(ViewRequest((log, bad), rrd=tmp_path / "x.rrd")) == 1
    lines = _err_lines(capsys)
    assert len(lines) == 1, lines
    prefix = f"streamplace: {bad}: its rooms {swapped} contradict its messages: frame "
    assert lines[0].startswith(prefix), lines[0]
    # the frame named is labelled with one of the swapped rooms; its truth names the other
    labelled = lines[0].split(" is labelled ")[1]
    label = labelled.split("'")[1]
    assert label in (rooms[0], rooms[-1])
    other = rooms[-1] if label == rooms[0] else rooms[0]
    truth = rooms.index(label)
    assert labelled.endswith(
        f"in its log, but its /place/decision truth is room {truth}, which the rooms name {other!r}"
    ), lines[0]
    assert not (tmp_path / "x.rrd").exists()


def test_a_room_renamed_everywhere_in_the_metadata_is_refused(
    replayed, tmp_path: Path, capsys
) -> None:
    """A room renamed to a name the log never labels: its frames' truth index still names
    it, where the replay would have given -1 (a room the model does not know)."""
    _, results, _ = replayed
    rooms = _rooms(results)
    renamed = [*rooms[:-1], "LAB"]
    bad = rewrite(results, tmp_path / "results.mcap", metadata=_set_rooms(renamed))
    assert run_view(ViewRequest((_log(results), bad), rrd=tmp_path / "x.rrd")) == 1
    lines = _err_lines(capsys)
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"streamplace: {bad}: its rooms {renamed} contradict"), lines[0]
    assert lines[0].endswith(
        f"is labelled {rooms[-1]!r} in its log, but its /place/decision truth is room "
        f"{len(rooms) - 1}, which the rooms name 'LAB'"
    ), lines[0]


def test_rooms_renamed_in_the_results_record_only_are_refused_before_any_frame(
    replayed, tmp_path: Path, capsys
) -> None:
    _, results, _ = replayed
    rooms = _rooms(results)
    renamed = [*rooms[:-1], "LAB"]
    bad = rewrite(results, tmp_path / "results.mcap", metadata=_set_rooms(renamed, summary=False))
    assert run_view(ViewRequest((_log(results), bad), rrd=tmp_path / "x.rrd")) == 1
    assert _err_lines(capsys) == [
        f"streamplace: {bad}: its streamplace.results metadata names the rooms {renamed}, "
        f"its streamplace.summary {json.dumps(rooms)}; the room indices of its messages "
        "cannot be named"
    ]
