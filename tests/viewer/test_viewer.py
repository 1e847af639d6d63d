"""The Rerun timeline of a replay: the file, its entities and rows, and its figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rrdread import Recording, read, rerun_cli
from viewerlab import CORRUPT, PAUSE, ROUTE

from streamplace.logs import iter_frames
from streamplace.viewer import paths as P  # noqa: N812
from streamplace.viewer.colours import NO_LABEL, NON_ROOM_COLOURS, rgba, room_colour

N = 2 * len(ROUTE)
PER_FRAME = [
    P.CAMERA,
    P.TINY,
    P.POSTERIOR_BARS,
    P.BELIEF_BARS,
    P.POSTERIOR_SERIES,
    P.BELIEF_SERIES,
    P.CONFIDENCE,
    P.ENTROPY,
    P.POSE,
    P.HEADING,
    *(P.track(name) for name in P.TRACK_NAMES),
]


@pytest.fixture(scope="module")
def rec(replayed: tuple[Path, Path, dict[str, object]]) -> Recording:
    return read(replayed[0])


def states(rec: Recording, name: str) -> list[str]:
    return [row["StateChange:state"][0] for row in rec.rows["/" + P.track(name)]]


def test_the_file_verifies(replayed: tuple[Path, Path, dict[str, object]]) -> None:
    rrd = replayed[0]
    done = rerun_cli("rrd", "verify", str(rrd), cwd=rrd.parent)
    assert done.returncode == 0, done.stderr
    assert not list(rrd.parent.glob(".*partial"))  # no temporary file left behind


@pytest.mark.slow
def test_every_entity_has_one_row_per_frame_on_both_timelines(rec: Recording, vlab) -> None:
    log_times = [f.log_time_ns for f in iter_frames(vlab[0])]
    for entity in PER_FRAME:
        assert rec.frames("/" + entity) == list(range(N)), entity
        assert rec.column("/" + entity, P.TIME_TIMELINE) == log_times, entity
    assert any(e.startswith("/" + P.TRAJECTORY) for e in rec.rows)
    assert "/" + P.EVENTS in rec.rows


def test_static_data_is_logged_once_and_static(rec: Recording, figures_rooms) -> None:
    rooms = figures_rooms
    context = rec.static["/"]["AnnotationContext:context"][0]
    infos = [c["class_description"]["info"] for c in context][: len(rooms)]
    assert [(i["id"], i["label"], i["color"]) for i in infos] == [
        (i, room, rgba(room_colour(i))) for i, room in enumerate(rooms)
    ]
    for name in P.TRACK_NAMES:
        config = rec.static["/" + P.track(name)]
        assert config["StateConfiguration:values"][: len(rooms)] == list(rooms)
        # the same colour for a room on every track, and in the series
        assert config["StateConfiguration:colors"][: len(rooms)] == [
            rgba(room_colour(i)) for i in range(len(rooms))
        ]
        assert set(config["StateConfiguration:values"][len(rooms) :]) == set(NON_ROOM_COLOURS)
    for series in (P.POSTERIOR_SERIES, P.BELIEF_SERIES):
        assert rec.static["/" + series]["SeriesLines:names"] == list(rooms)
        assert rec.static["/" + series]["SeriesLines:colors"] == [
            rgba(room_colour(i)) for i in range(len(rooms))
        ]
    assert "SeriesLines:names" in rec.static["/" + P.THRESHOLD]
    assert "LineStrips2D:strips" in rec.static["/" + P.ROUTE]
    assert "TextDocument:text" in rec.static["/" + P.SUMMARY]
    assert rec.blueprints == 1  # the default layout travels with the recording


@pytest.fixture(scope="module")
def figures_rooms(replayed: tuple[Path, Path, dict[str, object]]) -> list[str]:
    rooms = replayed[2]["rooms"]
    assert isinstance(rooms, list)
    return [str(r) for r in rooms]


def test_image_bytes_are_the_logs_jpeg_bytes(rec: Recording, vlab) -> None:
    jpegs = [f.jpeg for f in iter_frames(vlab[0])]
    blobs = [bytes(cell[0]) for cell in rec.column("/" + P.CAMERA, "EncodedImage:blob")]
    assert blobs == jpegs
    assert all(m == ["image/jpeg"] for m in rec.column("/" + P.CAMERA, "EncodedImage:media_type"))


def test_decision_tracks_give_the_replays_figures(
    rec: Recording, replayed: tuple[Path, Path, dict[str, object]]
) -> None:
    figures: dict[str, Any] = replayed[2]
    truth = np.array(states(rec, "truth"))
    labelled = truth != NO_LABEL
    assert labelled.sum() == figures["labelled"]
    rooms = set(figures["rooms"])
    for name, expected in figures["accuracy"].items():
        got = np.array(states(rec, name))
        if name == "accepted":
            kept = labelled & np.isin(got, list(rooms))
            assert kept.sum() / labelled.sum() == pytest.approx(figures["acceptance"])
            assert (got[kept] == truth[kept]).mean() == pytest.approx(expected), name
        else:
            assert (got[labelled] == truth[labelled]).mean() == pytest.approx(expected), name
    # each room change of the filter is a line in the events
    filtered = states(rec, "filtered")
    changes = sum(1 for i in range(1, N) if filtered[i] != filtered[i - 1] and i != len(ROUTE))
    texts = [t[0] for t in rec.column("/" + P.EVENTS, "TextLog:text")]
    assert sum(t.startswith("filtered room") for t in texts) == changes


def test_events_mark_skipped_frames_gaps_and_rejections(
    rec: Recording, replayed: tuple[Path, Path, dict[str, object]]
) -> None:
    events = list(
        zip(
            rec.frames("/" + P.EVENTS),
            [t[0] for t in rec.column("/" + P.EVENTS, "TextLog:text")],
            [lv[0] for lv in rec.column("/" + P.EVENTS, "TextLog:level")],
            strict=True,
        )
    )
    skipped = [e for e in events if "skipped" in e[1]]
    assert [(f, lv) for f, _, lv in skipped] == [(CORRUPT, "ERROR")]
    gaps = [e for e in events if e[1].startswith("gap in the log")]
    assert [f for f, _, _ in gaps] == [len(ROUTE) + PAUSE]
    assert "12.2 s" in gaps[0][1]
    starts = [f for f, t, _ in events if t.startswith("drive ")]
    assert starts == [0, len(ROUTE)]
    # every rejected frame lies in exactly one reported rejection run
    accepted = states(rec, "accepted")
    rejected = {i for i, s in enumerate(accepted) if s == "rejected"}
    covered: set[int] = set()
    for f, text, level in events:
        if text.startswith("rejected"):
            assert level == "WARN"
            span = text.split(":")[0].split()[-1] if "(" not in text else text.split()[2]
            first, _, last = span.partition("-")
            covered |= set(range(int(first), int(last or first) + 1))
            assert f == int(first)
    assert covered == rejected
    assert replayed[2]["skipped"] == 1


@pytest.mark.slow
def test_view_rebuilds_the_same_recording_from_the_results(
    rec: Recording, replayed: tuple[Path, Path, dict[str, object]], tmp_path: Path, capsys
) -> None:
    from streamplace.cli.view import ViewRequest, run_view

    _, results, _ = replayed
    out = tmp_path / "view.rrd"
    assert run_view(ViewRequest((results,), rrd=out)) == 0, capsys.readouterr().err
    assert rerun_cli("rrd", "verify", str(out), cwd=tmp_path).returncode == 0
    again = read(out)
    assert again.recording_ids == rec.recording_ids  # derived from the inputs
    assert set(again.rows) == set(rec.rows)
    for entity, rows in rec.rows.items():
        assert again.rows[entity] == rows, entity
    for entity, values in rec.static.items():
        if entity != "/__properties":
            assert again.static[entity] == values, entity


@pytest.mark.slow
def test_two_replays_give_the_same_recording(rec: Recording, vlab, tmp_path: Path, capsys) -> None:
    from streamplace.cli.replay import ReplayRequest, run_replay_command

    log, model = vlab
    out = tmp_path / "again.rrd"
    assert (
        run_replay_command(ReplayRequest((log,), model, rrd=out, progress=False, smooth=True)) == 0
    )
    capsys.readouterr()
    again = read(out)
    assert again.recording_ids == rec.recording_ids
    assert again.rows == rec.rows
    assert again.static == rec.static


def test_capture_time_and_frame_are_the_only_timelines(rec: Recording) -> None:
    for entity, rows in rec.rows.items():
        extra = set(rows[0]) - {P.FRAME_TIMELINE, P.TIME_TIMELINE}
        assert not {"log_time", "log_tick"} & extra, entity


def test_results_and_json_agree(replayed: tuple[Path, Path, dict[str, object]]) -> None:
    from streamplace.logs import read_metadata

    meta = dict(read_metadata(replayed[1]))
    assert json.loads(meta["streamplace.summary"]["json"])["accuracy"] == replayed[2]["accuracy"]
