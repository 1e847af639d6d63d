"""Floor plans grown around real COLD trajectories (streamplace.twin.plans.grown)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from streamplace.cold import ColdFrame, PlaceLabel, Pose, format_image_name, open_sequence
from streamplace.errors import DatasetError
from streamplace.twin.plans.grid import OUTSIDE, FloorPlan
from streamplace.twin.plans.grown import (
    FloorplanConfig,
    frames_on_free,
    path_crossings,
    plan_from_frames,
    plan_from_places,
    room_walls,
)

SEQUENCES = [
    "freiburg/seq1_cloudy1",
    "freiburg/seq2_cloudy1",
    "freiburg/seq3_cloudy1",
    "saarbruecken/seq1_cloudy1",
    "saarbruecken/seq2_cloudy1",
    "saarbruecken/seq3_cloudy1",
    "saarbruecken/seq4_cloudy1",
]


def assert_closed(plan: FloorPlan) -> None:
    """Rooms are sealed: free floor never touches the outside, and two rooms meet only
    across a wall or a doorway (checked on every pair of 4-neighbours)."""
    rooms, free, barrier = plan.rooms, plan.free(), plan.walls | plan.doors
    assert not (plan.walls & plan.doors).any()
    assert not (plan.doors & (rooms == OUTSIDE)).any()
    for a, b in (
        (np.s_[:, :-1], np.s_[:, 1:]),
        (np.s_[:-1, :], np.s_[1:, :]),
    ):
        ra, rb = rooms[a], rooms[b]
        # free floor (not a doorway) next to the outside
        assert not ((free[a] & ~plan.doors[a]) & (rb == OUTSIDE)).any()
        assert not ((free[b] & ~plan.doors[b]) & (ra == OUTSIDE)).any()
        # two different rooms side by side: one of the two cells is a wall or a door
        meet = (ra != rb) & (ra != OUTSIDE) & (rb != OUTSIDE)
        assert (barrier[a] | barrier[b])[meet].all()
    # the outer edge of the grid is outside
    for edge in (rooms[0], rooms[-1], rooms[:, 0], rooms[:, -1]):
        assert (edge == OUTSIDE).all()


def frame(k: int, x: float, y: float, label: str) -> ColdFrame:
    stamp = 1_150_000_000_000_000_000 + k * 204_000_000
    pose = Pose(x, y, 0.0)
    return ColdFrame(k, stamp, pose, PlaceLabel.parse(label), Path(format_image_name(stamp, pose)))


def l_path() -> list[ColdFrame]:
    """Along a corridor (y = 0) from x = 0 to 6, then up into an office at x = 6."""
    out = [frame(k, 0.1 * k, 0.0, "CR-A") for k in range(61)]
    out += [frame(61 + k, 6.0, 0.1 * (k + 1), "CR-A" if k < 14 else "1PO-A") for k in range(35)]
    return out


def test_synthetic_path_gets_a_door_where_it_crosses() -> None:
    frames = l_path()
    plan = plan_from_frames("lab", frames)
    assert plan.labels == ("CR-A", "1PO-A")
    assert plan.resolution == pytest.approx(0.1)
    assert frames_on_free(plan, frames).all()
    assert_closed(plan)
    # the crossing happens between y = 1.4 and 1.5 at x = 6: doorway cells there ...
    crossing = [
        c
        for c, a, b in path_crossings(
            np.array([[f.pose.x, f.pose.y] for f in frames]),
            np.array([0 if f.label.text == "CR-A" else 1 for f in frames]),
        )
    ]
    assert len(crossing) == 1
    cx, cy = crossing[0]
    assert (cx, cy) == pytest.approx((6.0, 1.45), abs=1e-9)
    ii, jj = np.nonzero(plan.doors)
    xs = plan.origin_x + (jj + 0.5) * plan.resolution
    ys = plan.origin_y + (ii + 0.5) * plan.resolution
    assert len(xs) > 0
    assert np.hypot(xs - cx, ys - cy).max() <= 0.45 + 1e-9
    # ... and the doorway is about 0.9 m wide (the disc of door_radius across the wall)
    assert 0.6 <= xs.max() - xs.min() + plan.resolution <= 1.0
    # elsewhere, the office is walled off from the corridor: the wall line at the boundary
    # is closed 1 m to either side of the door
    for x in (cx - 1.0, cx + 1.0):
        col = plan.cell_of(x, cy)[1]
        column = plan.rooms[:, col]
        change = np.flatnonzero((column[:-1] == 0) & (column[1:] == 1))
        assert len(change) == 1
        assert plan.walls[change[0], col] and plan.walls[change[0] + 1, col]


def test_corridor_width_follows_the_growth_radius() -> None:
    frames = [frame(k, 0.1 * k, 0.0, "CR-A") for k in range(100)]
    plan = plan_from_frames("lab", frames)
    col = plan.cell_of(5.0, 0.0)[1]
    width = np.count_nonzero(plan.rooms[:, col] == 0) * plan.resolution
    # growth 1.0 m on each side (Chebyshev), one wall cell inside each side
    assert width == pytest.approx(2.1, abs=0.11)
    assert np.count_nonzero(plan.free()[:, col]) * plan.resolution == pytest.approx(1.9, abs=0.11)
    wider = plan_from_frames("lab", frames, FloorplanConfig(growth={"CR": 1.5}))
    col = wider.cell_of(5.0, 0.0)[1]
    assert np.count_nonzero(wider.rooms[:, col] == 0) * wider.resolution == pytest.approx(
        3.1, abs=0.11
    )


def test_room_walls_thickness() -> None:
    rooms = np.full((12, 14), OUTSIDE, np.int16)
    rooms[2:10, 2:7] = 0
    rooms[2:10, 7:12] = 1
    walls = room_walls(rooms, 1)
    row = walls[5]
    # outer wall one cell thick, two cells between the rooms
    assert list(np.flatnonzero(row)) == [2, 6, 7, 11]
    assert not walls[rooms == OUTSIDE].any()
    thick = room_walls(rooms, 2)
    assert list(np.flatnonzero(thick[5])) == [2, 3, 5, 6, 7, 8, 10, 11]


def test_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="places.lst"):
        plan_from_places(tmp_path / "nowhere.txt")
    seq = tmp_path / "lab" / "seq1_cloudy1" / "localization"
    seq.mkdir(parents=True)
    (seq / "places.lst").write_text("")
    with pytest.raises(DatasetError, match="no frames"):
        plan_from_places(seq / "places.lst")
    with pytest.raises(ValueError, match="at least one frame"):
        plan_from_frames("lab", [])


@pytest.mark.slow
@pytest.mark.parametrize("name", SEQUENCES)
def test_real_label_files(cold_samples: Path, name: str) -> None:
    places = cold_samples / name / "localization" / "places.lst"
    plan = plan_from_places(places)
    again = plan_from_places(places)
    assert np.array_equal(plan.rooms, again.rooms)
    assert np.array_equal(plan.walls, again.walls)
    assert np.array_equal(plan.doors, again.doors)
    seq = open_sequence(cold_samples / name)
    frames = list(seq.frames())
    assert plan.lab == seq.info.lab
    assert list(plan.labels) == seq.labels()
    # the recorded path stays on free floor, in the room of its label
    assert frames_on_free(plan, frames).all()
    ids = np.array([plan.labels.index(f.label.text) for f in frames])
    at = np.array([plan.room_at(f.pose.x, f.pose.y) for f in frames])
    assert np.mean(at == ids) >= 0.99
    assert_closed(plan)
    # every room is a plausible size: 4 m2 (a toilet) up to 100 m2 (a terminal room)
    area = np.bincount(plan.rooms[plan.rooms >= 0], minlength=len(plan.labels))
    area = area * plan.resolution**2
    assert (area >= 4.0).all() and (area <= 100.0).all(), dict(zip(plan.labels, area, strict=True))
    # every room is one piece (no specks left by ties of the Voronoi partition)
    for k in range(len(plan.labels)):
        count, _ = cv2.connectedComponents((plan.rooms == k).astype(np.uint8), connectivity=4)
        assert count == 2, plan.labels[k]
    # a doorway wherever the path goes from one room to the next
    xy = np.array([[f.pose.x, f.pose.y] for f in frames])
    ii, jj = np.nonzero(plan.doors)
    dx = plan.origin_x + (jj + 0.5) * plan.resolution
    dy = plan.origin_y + (ii + 0.5) * plan.resolution
    for (cx, cy), _, _ in path_crossings(xy, ids):
        assert np.hypot(dx - cx, dy - cy).min() <= 0.3


def test_wall_through_a_door_is_straight_and_at_the_crossing() -> None:
    plan = plan_from_frames("lab", l_path())
    boundary = []
    for x in (5.2, 5.6, 6.0, 6.4, 6.8):  # where both rooms reach the wall line
        col = plan.cell_of(x, 0.0)[1]
        column = plan.rooms[:, col]
        change = np.flatnonzero((column[:-1] == 0) & (column[1:] == 1))
        assert len(change) == 1, x
        boundary.append(plan.origin_y + (change[0] + 1) * plan.resolution)
    # one straight wall line (no 45-degree Voronoi steps) where the labels switch (y = 1.45)
    assert max(boundary) - min(boundary) < 1e-9
    assert boundary[0] == pytest.approx(1.45, abs=plan.resolution)


def test_door_sites_merge_nearby_crossings() -> None:
    from streamplace.twin.plans.grown import door_sites

    xy = np.array([[0.0, 0.0], [0.0, 1.0], [0.2, 1.0], [0.2, 0.0], [5.0, 0.0], [5.0, 1.0]])
    ids = np.array([0, 1, 1, 0, 0, 1])
    sites = door_sites(xy, ids)
    assert len(sites) == 2  # in and out through one door, then another door 5 m away
    assert sites[0].rooms == (0, 1) and sites[0].axis == (0.0, 1.0)
    assert sites[0].centre == pytest.approx((0.1, 0.5))
    assert sites[1].centre == pytest.approx((5.0, 0.5))
