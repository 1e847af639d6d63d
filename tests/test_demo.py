"""The demo end to end, on a short clip of the embedded default."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest

from streamplace.classifier.modelfile import load_model
from streamplace.demo import DemoConfig, run_demo
from streamplace.logs import iter_frames


@pytest.mark.slow
def test_demo_end_to_end(tmp_path: Path, capsys) -> None:
    config = DemoConfig(every=25, epochs=(3, 2), test_runs=((1, "night", 2), (1, "sunny", 2)))
    assert run_demo(tmp_path, config, progress=False) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    model = load_model(tmp_path / "model.safetensors")
    assert report["rooms"] == list(model.labels)
    assert "CR" in model.labels
    assert sorted(report["tests"]) == ["twin3-seq1_night2.mcap", "twin3-seq1_sunny2.mcap"]
    for other in report["tests"].values():  # each drive's figures are its own
        assert other["frames"] == other["labelled"] > 10
        assert 0.0 < other["accuracy"]["per_frame"] <= 1.0
    name = "twin3-seq1_night2.mcap"
    test = report["tests"][name]
    frames = list(iter_frames(tmp_path / name))
    assert test["frames"] == len(frames) > 10
    assert set(test["accuracy"]) >= {"per_frame", "accepted", "filtered", "lagged", "smoothed"}
    assert all(0.0 <= a <= 1.0 for a in test["accuracy"].values() if a is not None)
    assert 0.0 <= test["acceptance"] <= 1.0
    assert all(f.label is not None for f in frames)
    assert (tmp_path / "demo.results.mcap").is_file()
    assert (tmp_path / "report" / "report.md").is_file()
    # the timeline: a complete .rrd, one row per replayed frame on the camera
    from rerun.chunk import RrdReader

    rows = sum(
        chunk.to_record_batch().num_rows
        for chunk in RrdReader(tmp_path / "demo.rrd").stream().collect().stream()
        if chunk.entity_path == "/camera/image" and not chunk.is_static
    )
    assert rows == sum(t["frames"] for t in report["tests"].values())
    filters = cv2.imread(str(tmp_path / "filters.png"))
    assert filters is not None
    assert filters.shape[0] > 24
    # A second run reuses what it built, says so, and gives the same figures.
    assert run_demo(tmp_path, config, progress=False) == 0
    assert json.loads((tmp_path / "report.json").read_text()) == report
    out = capsys.readouterr().out
    assert "reusing" in out and f"reusing {tmp_path / 'model.safetensors'}" in out
    assert f"rerun {tmp_path / 'demo.rrd'}" in out
