"""The twin's floor plan on the map: outline in twin.json, copied by pack, drawn by the sink."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from builders import small_config
from rerun.chunk import RrdReader

from streamplace.classifier.configs import DBNConfig
from streamplace.classifier.training import train_model
from streamplace.cold import TWIN_MARKER
from streamplace.logs import FLOORPLAN_METADATA, read_metadata
from streamplace.logs.pack import pack
from streamplace.replay import ReplayConfig, run_replay
from streamplace.twin import RenderRequest
from streamplace.twin.job import render_sequence
from streamplace.twin.plans.outline import outline
from streamplace.twin.plans.procedural import procedural_plan
from streamplace.viewer import RerunOutputs, RerunSink


def test_outline_walls_lie_on_walls_and_names_in_their_rooms() -> None:
    plan = procedural_plan(3)
    doc = outline(plan)
    walls = np.array(doc["walls"], dtype=np.float64)
    assert len(walls) > 10
    for x0, y0, x1, y1 in walls:
        for x, y in ((x0, y0), (x1, y1), ((x0 + x1) / 2, (y0 + y1) / 2)):
            i, j = plan.cell_of(x, y)
            assert plan.walls[i, j]
    names = {label for label, _, _ in doc["rooms"]}
    assert names == set(plan.labels)
    for label, x, y in doc["rooms"]:  # each name stands inside its own room
        assert plan.labels[plan.room_at(x, y)] == label


def test_turned_plans_are_turned_back() -> None:
    plan = procedural_plan(3)
    straight = np.array(outline(plan)["walls"])
    turned = np.array(outline(plan, np.pi / 2)["walls"])
    assert np.allclose(turned[:, 0], -straight[:, 1], atol=2e-3)
    assert np.allclose(turned[:, 1], straight[:, 0], atol=2e-3)


@pytest.fixture(scope="module")
def twin_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    root = tmp_path_factory.mktemp("floor")
    folder, _ = render_sequence(
        RenderRequest(root / "twin", procedural=3, condition="cloudy", every=40, progress=False)
    )
    log = root / "twin3.mcap"
    pack([folder], log, progress=False)
    model = root / "model.safetensors"
    train_model(
        [log],
        model,
        replace(small_config(DBNConfig(layers=(16, 8), epochs=(2, 2))), calibrated=False),
    )
    return folder, log, model


@pytest.mark.slow
def test_pack_copies_the_outline_into_the_log(twin_log) -> None:
    folder, log, _ = twin_log
    marker = json.loads((folder / TWIN_MARKER).read_text())
    records = [doc for name, doc in read_metadata(log) if name == FLOORPLAN_METADATA]
    assert len(records) == 1
    assert records[0]["sequence"] == "twin3/seq1_cloudy1"
    assert json.loads(records[0]["json"]) == marker["floorplan"]


def test_the_map_draws_walls_and_room_names(twin_log, tmp_path) -> None:
    folder, log, model = twin_log
    rrd = tmp_path / "t.rrd"
    with RerunSink(RerunOutputs(rrd=rrd)) as sink:
        run_replay([log], model, ReplayConfig(transitions="stay"), sinks=[sink])
    plan = json.loads((folder / TWIN_MARKER).read_text())["floorplan"]
    chunks = {c.entity_path: c for c in RrdReader(rrd).stream().collect().stream()}
    walls = chunks["/map/floor_plan/0/walls"]
    assert walls.is_static
    strips = walls.to_record_batch().column("LineStrips2D:strips").to_pylist()[0]
    assert len(strips) == len(plan["walls"])
    rooms = chunks["/map/floor_plan/0/rooms"].to_record_batch()
    assert sorted(rooms.column("Points2D:labels").to_pylist()[0]) == sorted(
        label for label, _, _ in plan["rooms"]
    )
