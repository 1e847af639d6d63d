"""The demo end to end, on a short clip of the embedded default."""

from __future__ import annotations

import json
from pathlib import Path

import cv2

from streamplace.classifier.modelfile import load_model
from streamplace.demo import DemoConfig, run_demo
from streamplace.logs import iter_frames


def test_demo_end_to_end(tmp_path: Path) -> None:
    config = DemoConfig(every=25, epochs=(3, 2), test_runs=((1, "night", 2),))
    assert run_demo(tmp_path, config, progress=False) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    model = load_model(tmp_path / "model.safetensors")
    assert report["rooms"] == list(model.labels)
    assert "CR" in model.labels
    (test,) = report["tests"]
    assert test["log"] == "twin3-seq1_night2.mcap"
    frames = list(iter_frames(tmp_path / test["log"]))
    assert test["frames"] == len(frames) > 10
    assert 0.0 <= test["accuracy"] <= 1.0
    assert 0.0 <= test["accepted"] <= 1.0
    assert all(f.label is not None for f in frames)
    filters = cv2.imread(str(tmp_path / "filters.png"))
    assert filters is not None
    assert filters.shape[0] > 24
    # A second run reuses the renders and gives the same figures (everything is seeded).
    assert run_demo(tmp_path, config, progress=False) == 0
    assert json.loads((tmp_path / "report.json").read_text()) == report
