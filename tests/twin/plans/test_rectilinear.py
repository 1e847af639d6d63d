"""Rooms as rectilinear boxes (streamplace.twin.plans.rectilinear) and the fittings of plans from
real label files: lamps per room and windows on facades (streamplace.twin.plans.fittings)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from streamplace.twin.plans.building import build, read_label_file
from streamplace.twin.plans.grid import OUTSIDE
from streamplace.twin.plans.rectilinear import cover, dominant_orientation


def l_cells(arm: int = 60) -> np.ndarray:
    """Grid cells of an L-shaped path: along row 10, then up column 10 + arm."""
    along = [(10, 10 + k) for k in range(arm)]
    up = [(10 + k, 10 + arm) for k in range(arm)]
    return np.array(along + up, dtype=np.int64)


def test_an_l_shaped_path_is_covered_by_two_boxes() -> None:
    cells = l_cells()
    growth = 5
    seeds = np.ones((100, 100), np.uint8)
    seeds[cells[:, 0], cells[:, 1]] = 0
    reach = cv2.distanceTransform(seeds, cv2.DIST_C, 3) <= growth
    blocks = cover(cells, reach, growth)
    assert len(blocks) == 2
    covered = np.zeros((100, 100), bool)
    for b in blocks:
        covered[b.window((100, 100))] = True
    assert covered[cells[:, 0], cells[:, 1]].all()
    # far less floor than the bounding box of the L would give
    assert covered.sum() < 0.45 * (60 + 2 * growth + 1) ** 2
    # a straight path: one box
    straight = cells[:60]
    assert len(cover(straight, reach, growth)) == 1


@pytest.mark.parametrize("degrees", [-30.0, -4.0, 0.0, 7.5, 40.0])
def test_dominant_orientation_is_the_driving_direction_modulo_90(degrees: float) -> None:
    a = math.radians(degrees)
    steps = np.array([[math.cos(a), math.sin(a)]] * 50 + [[-math.sin(a), math.cos(a)]] * 30)
    xy = np.cumsum(0.1 * steps, axis=0)
    expected = (degrees + 45.0) % 90.0 - 45.0
    assert math.degrees(dominant_orientation([xy])) == pytest.approx(expected, abs=1e-6)
    assert dominant_orientation([xy[:1]]) == 0.0


def test_real_plans_light_every_room_and_glaze_only_facades(cold_samples: Path) -> None:
    lab = cold_samples / "saarbruecken"
    files = [
        read_label_file(lab / s / "localization" / "places.lst")
        for s in ("seq3_cloudy1", "seq4_cloudy1")
    ]
    plan = build(files).plan
    assert plan.lamps is not None and plan.windows is not None
    free = plan.free()
    assert not (plan.lamps & ~free).any()
    for room, label in enumerate(plan.labels):
        assert (plan.lamps & (plan.rooms == room)).any(), label
    assert not (plan.windows & ~plan.walls).any()
    corridor = plan.labels.index("CR-B")
    assert not (plan.windows & (plan.rooms == corridor)).any()
    # windows face the outside
    outside = np.pad(plan.rooms == OUTSIDE, 1, constant_values=True)
    ii, jj = np.nonzero(plan.windows)
    beside = (
        outside[ii, jj + 1]
        | outside[ii + 2, jj + 1]
        | outside[ii + 1, jj]
        | outside[ii + 1, jj + 2]
    )
    assert beside.all() and len(ii) > 0
