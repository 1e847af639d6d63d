"""Tests of the twin's scene builder: one lab, one look; furniture by category, off the path."""

from __future__ import annotations

import numpy as np
import pytest
from twinlab import RES, corridor_path, small_lab

from streamplace.twin.plans.grid import OUTSIDE, FloorPlan
from streamplace.twin.scene.build import Box, Scene, build_scene


@pytest.fixture(scope="module")
def lab() -> tuple[FloorPlan, np.ndarray, Scene]:
    plan = small_lab()
    keep = corridor_path(plan)
    return plan, keep, build_scene(plan, keep_free=keep)


def cells_of(plan: FloorPlan, box: Box) -> tuple[slice, slice]:
    i0 = int(np.floor((box.y0 - plan.origin_y) / RES + 1e-6))
    i1 = int(np.ceil((box.y1 - plan.origin_y) / RES - 1e-6))
    j0 = int(np.floor((box.x0 - plan.origin_x) / RES + 1e-6))
    j1 = int(np.ceil((box.x1 - plan.origin_x) / RES - 1e-6))
    return slice(i0, i1), slice(j0, j1)


def test_plan_from_rects_builds_walls_rooms_and_doors() -> None:
    plan = small_lab()
    assert plan.labels[0] == "CR-A"
    assert plan.room_at(12.0, 1.2) == 0
    assert plan.room_at(2.5, 4.5) == plan.labels.index("2PO1-A")
    assert plan.room_at(-5.0, 1.0) == OUTSIDE
    i, j = plan.cell_of(2.5, 2.35)
    assert plan.doors[i, j] and not plan.walls[i, j]
    i, j = plan.cell_of(4.0, 2.35)
    assert plan.walls[i, j] and not plan.doors[i, j]
    assert not (plan.doors & plan.walls).any()


def test_furniture_never_on_the_path_and_inside_its_room(lab) -> None:
    plan, keep, scene = lab
    furniture = [b for b in scene.boxes if b.kind != "lintel"]
    assert len(furniture) > 20
    for box in furniture:
        region = cells_of(plan, box)
        assert not keep[region].any(), box
        assert (plan.rooms[region] == box.room).all(), box
        assert not plan.walls[region].any(), box
        assert not plan.doors[region].any(), box
        assert 0.0 <= box.z0 < box.z1 <= scene.config.wall_height


def test_furniture_is_typical_of_each_category(lab) -> None:
    plan, _, scene = lab
    kinds: dict[str, set[str]] = {}
    for box in scene.boxes:
        if box.room != OUTSIDE:
            kinds.setdefault(plan.labels[box.room], set()).add(box.kind)
    for office in ("2PO1-A", "2PO2-A"):
        assert {"desk", "monitor", "chair"} <= kinds[office]
        assert sum(b.kind == "desk" and plan.labels[b.room] == office for b in scene.boxes) == 2
    assert kinds["PA-A"] & {"printer", "copier"}
    assert "sink" in kinds["TL-A"]
    assert "counter" in kinds["KT-A"]
    assert "stairs" in kinds["ST-A"]
    steps = sorted((b for b in scene.boxes if b.kind == "stairs"), key=lambda b: b.z1)
    assert len(steps) == 8 and steps[-1].z1 > steps[0].z1
    assert "stairs" not in kinds["CR-A"] and "desk" not in kinds["CR-A"]


def test_one_lab_one_look_independent_of_geometry() -> None:
    a = build_scene(small_lab())
    b = build_scene(small_lab(shift=0.7))  # rebuilt geometry, e.g. another sequence
    for label in a.plan.labels:
        la = a.looks[a.plan.labels.index(label)]
        lb = b.looks[b.plan.labels.index(label)]
        for ta, tb in zip(la, lb, strict=True):
            np.testing.assert_array_equal(a.textures[ta], b.textures[tb])

    # The furniture of a room has the same kinds and textures; its place may differ.
    def style(scene: Scene, label: str) -> list[tuple[str, bytes]]:
        room = scene.plan.labels.index(label)
        return sorted(
            (x.kind, scene.textures[x.texture].tobytes()) for x in scene.boxes if x.room == room
        )

    assert style(a, "PA-A") == style(b, "PA-A")


def test_another_lab_looks_different() -> None:
    a = build_scene(small_lab("saarbruecken"))
    b = build_scene(small_lab("freiburg"))
    k = a.plan.labels.index("PA-A")
    assert not np.array_equal(a.textures[a.looks[k].wall], b.textures[b.looks[k].wall])


def test_offices_look_alike_but_not_the_same(lab) -> None:
    plan, _, scene = lab

    def wall_mean(label: str) -> np.ndarray:
        return scene.textures[scene.looks[plan.labels.index(label)].wall].mean(axis=(0, 1))

    o1, o2 = wall_mean("2PO1-A"), wall_mean("2PO2-A")
    assert not np.array_equal(o1, o2)
    alike = float(np.abs(o1 - o2).sum())
    others = [float(np.abs(o1 - wall_mean(lb)).sum()) for lb in ("PA-A", "KT-A", "ST-A", "CR-A")]
    assert alike < 0.25
    assert alike < np.median(others)
    p1 = scene.textures[scene.looks[plan.labels.index("2PO1-A")].wall_poster]
    p2 = scene.textures[scene.looks[plan.labels.index("2PO2-A")].wall_poster]
    assert np.abs(p1 - p2).max() > 0.3  # their posters tell them apart


def test_doorways_on_the_path_cannot_close(lab) -> None:
    plan, _, scene = lab
    assert len(scene.doorways) == 6
    w = plan.shape[1]
    for door in scene.doorways:
        x = plan.origin_x + (float(np.mean(door.cells % w)) + 0.5) * RES
        assert door.closable == (abs(x - 2.5) > 0.6)


def test_build_scene_is_deterministic(lab) -> None:
    plan, keep, scene = lab
    again = build_scene(plan, keep_free=keep)
    assert again.boxes == scene.boxes
    assert all(np.array_equal(x, y) for x, y in zip(again.textures, scene.textures, strict=True))


def test_keep_free_must_match_the_plan() -> None:
    plan = small_lab()
    with pytest.raises(ValueError, match="shape"):
        build_scene(plan, keep_free=np.zeros((3, 3), bool))
