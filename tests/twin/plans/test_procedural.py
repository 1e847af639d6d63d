"""Procedural COLD-like labs from a seed (streamplace.twin.plans.procedural)."""

from __future__ import annotations

import numpy as np
import pytest

from streamplace.cold import CATEGORIES, PlaceLabel
from streamplace.twin.plans.grid import OUTSIDE, FloorPlan
from streamplace.twin.plans.procedural import ProceduralConfig, lab_name, procedural_plan
from streamplace.twin.routes.roadmap import find_doors

SEEDS = range(24)


def assert_closed(plan: FloorPlan) -> None:
    """Free floor never touches the outside; two rooms meet only across a wall or door."""
    rooms, free, barrier = plan.rooms, plan.free(), plan.walls | plan.doors
    assert not (plan.walls & plan.doors).any()
    for a, b in ((np.s_[:, :-1], np.s_[:, 1:]), (np.s_[:-1, :], np.s_[1:, :])):
        ra, rb = rooms[a], rooms[b]
        assert not ((free[a] & ~plan.doors[a]) & (rb == OUTSIDE)).any()
        assert not ((free[b] & ~plan.doors[b]) & (ra == OUTSIDE)).any()
        assert not (plan.doors[a] & (rb == OUTSIDE)).any()
        meet = (ra != rb) & (ra != OUTSIDE) & (rb != OUTSIDE)
        assert (barrier[a] | barrier[b])[meet].all()


def test_same_seed_same_lab() -> None:
    a, b = procedural_plan(5), procedural_plan(5)
    assert a.labels == b.labels and a.lab == b.lab == "twin5" == lab_name(5)
    for name in ("rooms", "walls", "doors"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert (a.origin_x, a.origin_y, a.resolution) == (b.origin_x, b.origin_y, b.resolution)
    others = [procedural_plan(s) for s in range(6, 12)]
    assert any(o.shape != a.shape or o.labels != a.labels for o in others)


def test_negative_seed_is_refused() -> None:
    with pytest.raises(ValueError, match="non-negative"):
        procedural_plan(-1)


@pytest.mark.parametrize("seed", SEEDS)
def test_lab_looks_like_a_cold_lab(seed: int) -> None:
    plan = procedural_plan(seed)
    cfg = ProceduralConfig()
    labels = [PlaceLabel.parse(text) for text in plan.labels]
    assert plan.labels[0] == "CR-A"
    assert cfg.min_rooms <= len(labels) <= cfg.max_rooms
    assert len(set(plan.labels)) == len(plan.labels)
    assert all(lab.category in CATEGORIES and lab.part == "A" for lab in labels)
    # two look-alike two-person offices, numbered as COLD numbers them
    assert "2PO1-A" in plan.labels and "2PO2-A" in plan.labels
    for must in ("PA-A", "TL-A", "ST-A"):
        assert must in plan.labels
    assert_closed(plan)
    res = plan.resolution
    area = np.bincount(plan.rooms[plan.rooms >= 0], minlength=len(labels)) * res * res
    assert (area[1:] >= 4.0).all() and (area[1:] <= 45.0).all(), dict(
        zip(plan.labels, area, strict=True)
    )
    # the corridor is 1.8-2.4 m wide (measured across its first stretch, which starts at
    # the origin and runs along +x), with a wall line on either side
    col = plan.cell_of(0.5, 0.0)[1]
    across = plan.rooms[:, col] == 0
    assert 1.8 - res <= np.count_nonzero(across) * res <= 2.4 + res
    rows = np.flatnonzero(across)
    assert plan.walls[rows.min(), col] and plan.walls[rows.max(), col]
    assert np.count_nonzero(plan.walls[rows, col]) == 2
    # every other room opens onto the corridor through exactly one doorway
    doors = find_doors(plan)
    pairs = sorted(tuple(sorted(d.rooms)) for d in doors)
    assert pairs == [(0, r) for r in range(1, len(labels))]
    for door in doors:  # normals are unit vectors across an axis-aligned wall
        assert np.hypot(*door.normal) == pytest.approx(1.0)
        assert min(abs(door.normal[0]), abs(door.normal[1])) < 1e-6
