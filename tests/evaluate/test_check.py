"""``streamplace check``: a replay against its golden; it must fail on any real change."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from replaylab import T0, drive, odometry

from streamplace.classifier.modelfile import load_model, save_model
from streamplace.cli import CheckRequest, run_check
from streamplace.logs import SequenceMeta, create_log

pytestmark = pytest.mark.slow  # each test replays the lab and writes its golden


@pytest.fixture
def golden(lab, tmp_path, capsys) -> Path:
    log, model = lab
    path = tmp_path / "clip.json"
    assert run_check(CheckRequest(log, model, path, update=True)) == 0
    assert "nothing changed" in capsys.readouterr().out
    return path


def test_golden_pins_decisions_posteriors_and_figures(golden) -> None:
    doc = json.loads(golden.read_text())
    assert doc["format"] == "streamplace-golden"
    assert len(doc["frames"]) == 240
    first = doc["frames"][0]
    assert set(first) >= {"frame", "time_ns", "truth", "posterior", "per_frame", "filtered"}
    assert first["smoothed"] in doc["rooms"]
    assert set(doc["figures"]["accuracy"]) >= {"per_frame", "filtered", "smoothed"}


def test_an_unchanged_replay_matches(lab, golden, capsys) -> None:
    log, model = lab
    assert run_check(CheckRequest(log, model, golden)) == 0
    assert "matches" in capsys.readouterr().out


def test_one_changed_weight_fails(lab, golden, tmp_path, capsys) -> None:
    log, model = lab
    m = load_model(model)
    weights = m.softmax.weights.clone()
    weights[3, 0] += 0.5
    changed = replace(m, softmax=replace(m.softmax, weights=weights))
    path = tmp_path / "changed.safetensors"
    save_model(changed, path)
    assert run_check(CheckRequest(log, path, golden)) == 1
    err = capsys.readouterr().err
    assert "differs from" in err
    assert "model " in err  # the model file changed ...
    assert "posterior moved" in err  # ... and so did what it believes


def test_another_stay_probability_fails(lab, golden, capsys) -> None:
    log, model = lab
    assert run_check(CheckRequest(log, model, golden, transitions="stay", stay=0.5)) == 1
    err = capsys.readouterr().err
    assert "settings transitions: learned -> stay" in err
    assert ": filtered " in err  # frames whose filtered decision changed are listed


def test_one_changed_frame_image_fails(lab, golden, tmp_path, capsys) -> None:
    log, model = lab
    (tmp_path / "changed").mkdir()
    clip = tmp_path / "changed" / log.name  # the clip re-recorded under its name:
    # the same two drives, but frame 50 of the first one shows another room
    from replaylab import ROUTE, room_jpeg

    with create_log(clip) as writer:
        for name, seed, start in [
            ("seq1_cloudy2", 2, T0 + 3_600 * 10**9),
            ("seq1_cloudy3", 3, T0 + 7_200 * 10**9),
        ]:
            frames = list(drive(seed, start))
            if seed == 2:
                other = room_jpeg(2, 50, np.random.default_rng(99))
                frames[50] = frames[50]._replace(jpeg=other)
            meta = SequenceMeta("COLD twin", "saarbruecken", name, "cloudy", "A", "test")
            writer.add_sequence(meta, frames, odometry(start, len(ROUTE)))
    assert run_check(CheckRequest(clip, model, golden)) == 1
    err = capsys.readouterr().err
    assert "frame 50 (t=" in err and "posterior moved" in err


def test_update_says_what_changed(lab, golden, capsys) -> None:
    log, model = lab
    assert run_check(CheckRequest(log, model, golden, update=True, threshold=0.9)) == 0
    out = capsys.readouterr().out
    assert "change(s)" in out and "threshold" in out
    assert run_check(CheckRequest(log, model, golden)) == 0  # the new golden holds the new settings


def test_bad_golden_is_one_line(lab, tmp_path, capsys) -> None:
    log, model = lab
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert run_check(CheckRequest(log, model, bad)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{bad}: not a golden file" in err
    assert run_check(CheckRequest(log, model, tmp_path / "none.json")) == 2
    assert "no such golden file" in capsys.readouterr().err
