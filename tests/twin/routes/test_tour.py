"""Tours (PRM + RRT*, smoothing, timing) and drifting odometry (streamplace.twin.routes:
tour, roadmap, motion, odometry)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from streamplace.cold import Pose, format_odom_line, read_odometry
from streamplace.twin.plans.grid import OUTSIDE, FloorPlan, keep_free_mask
from streamplace.twin.plans.procedural import procedural_plan
from streamplace.twin.routes.odometry import OdometryConfig, drifting_odometry
from streamplace.twin.routes.roadmap import (
    FreeSpace,
    RoadmapConfig,
    chaikin,
    clearance,
    rrt_star,
    shortcut,
)
from streamplace.twin.routes.tour import Tour, TourConfig, cold_route, plan_tour

CASES = [(seed, number) for seed in (0, 1, 2, 3) for number in (1, 2)]


def tour_of(seed: int, number: int) -> tuple[FloorPlan, Tour]:
    plan = procedural_plan(seed)
    return plan, plan_tour(plan, cold_route(plan, number), [seed, number])


@pytest.fixture(scope="module")
def tours() -> dict[tuple[int, int], tuple[FloorPlan, Tour]]:
    return {case: tour_of(*case) for case in CASES}


def segment_free(plan: FloorPlan, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return FreeSpace(plan, plan.free()).segments_ok(a, b)


@pytest.mark.parametrize("case", CASES)
def test_tour_stays_on_free_floor_and_crosses_walls_only_at_doors(tours, case) -> None:
    plan, tour = tours[case]
    xy = tour.poses[:, :2]
    # every frame, and the straight line between consecutive frames, is on free floor: doors
    # are the only free cells in a wall line, so the robot never passes through a wall
    assert segment_free(plan, xy[:-1], xy[1:]).all()
    assert segment_free(plan, tour.path[:-1], tour.path[1:]).all()
    rooms = np.array([plan.room_at(x, y) for x, y in xy])
    assert (rooms != OUTSIDE).all()
    assert tour.labels == tuple(plan.labels[r] for r in rooms)
    # room changes happen on or right next to doorway cells
    changes = np.flatnonzero(rooms[1:] != rooms[:-1])
    door_i, door_j = np.nonzero(plan.doors)
    dx = plan.origin_x + (door_j + 0.5) * plan.resolution
    dy = plan.origin_y + (door_i + 0.5) * plan.resolution
    for k in changes:
        mid = (xy[k] + xy[k + 1]) / 2
        assert np.hypot(dx - mid[0], dy - mid[1]).min() <= 0.25


@pytest.mark.parametrize("case", CASES)
def test_tour_timing_and_speeds(tours, case) -> None:
    _, tour = tours[case]
    cfg = TourConfig()
    stamps = tour.stamps_ns
    assert stamps[0] == cfg.motion.start_ns
    assert (stamps % 1000 == 0).all()  # COLD times are whole microseconds
    dt = np.diff(stamps) / 1e9
    assert (dt > 0).all()
    assert np.median(dt) == pytest.approx(0.204, abs=0.002)
    assert dt.min() >= 0.204 * 0.85 - 1e-6 and dt.max() <= 0.204 * 1.15 + 1e-6
    speed = np.hypot(*np.diff(tour.poses[:, :2], axis=0).T) / dt
    assert speed.max() <= 0.5 + 1e-6
    moving = speed > 0.05
    assert 0.3 <= np.median(speed[moving]) <= 0.5
    # frames like COLD's sequences: hundreds to a few thousand, minutes long
    assert 500 <= len(stamps) <= 4000
    # turning in place: some steps rotate without moving, and turns are gentle
    dyaw = np.abs(np.angle(np.exp(1j * np.diff(tour.poses[:, 2]))))
    still = speed < 1e-6
    assert (still & (dyaw > 0.02)).sum() >= 10
    # (the real COLD label files turn at up to about 1.07 rad/s)
    assert np.abs(tour.yaw_rates).max() <= 1.0
    # while driving, the robot faces where it goes (no sideways motion)
    step = np.diff(tour.poses[:, :2], axis=0)
    fast = np.hypot(*step.T) > 0.03
    heading = np.arctan2(step[fast, 1], step[fast, 0])
    mid_yaw = tour.poses[:-1, 2][fast] + np.angle(np.exp(1j * np.diff(tour.poses[:, 2])))[fast] / 2
    assert np.abs(np.angle(np.exp(1j * (heading - mid_yaw)))).max() < 0.3


@pytest.mark.parametrize("case", CASES)
def test_turns_in_place_at_doorways(tours, case) -> None:
    plan, tour = tours[case]
    xy = tour.poses[:, :2]
    in_door = np.array([plan.doors[plan.cell_of(x, y)] for x, y in xy])
    entries = np.flatnonzero(in_door[1:] & ~in_door[:-1]) + 1
    assert len(entries) >= 2 * len(tour.visits)  # in and out of every visited room
    still = np.concatenate([[False], np.hypot(*np.diff(xy, axis=0).T) < 1e-6])
    turning = np.concatenate([[False], np.abs(np.diff(np.unwrap(tour.poses[:, 2]))) > 1e-3])
    for k in entries:
        # just before stepping through, the robot stood within ~1 m of the door turning
        before = slice(max(k - 20, 0), k)
        near = np.hypot(*(xy[before] - xy[k]).T) <= 1.2
        assert (still[before] & turning[before] & near).any(), k


def test_routes_follow_cold_standard_and_extended_paths() -> None:
    plan = procedural_plan(4)
    rooms = [label for label in plan.labels if not label.startswith("CR")]
    extended = cold_route(plan, 2)
    standard = cold_route(plan, 1)
    assert set(extended) == set(rooms) and cold_route(plan, 4) == extended
    assert set(standard) < set(extended)
    assert len(standard) == math.ceil(len(rooms) / 2)
    assert cold_route(plan, 3) == standard  # every odd sequence of a lab takes one path
    tour = plan_tour(plan, standard, [4, 1])
    assert set(tour.visits) == set(standard)
    seen = set(tour.labels)
    assert set(standard) <= seen and seen <= set(standard) | {"CR-A"}


def test_same_seed_same_tour_and_other_seed_another() -> None:
    plan = procedural_plan(2)
    visit = cold_route(plan, 2)
    a = plan_tour(plan, visit, [2, 2])
    b = plan_tour(plan, visit, [2, 2])
    assert np.array_equal(a.stamps_ns, b.stamps_ns)
    assert np.array_equal(a.poses, b.poses) and a.labels == b.labels
    c = plan_tour(plan, visit, [2, 4])
    assert len(c.stamps_ns) != len(a.stamps_ns) or not np.array_equal(c.poses, a.poses)


def test_unknown_room_is_refused() -> None:
    with pytest.raises(ValueError, match="not in the plan"):
        plan_tour(procedural_plan(0), ["XX-A"], 0)


def wall_room() -> FloorPlan:
    """A 10 x 6 m room with a wall from the floor's bottom edge up to y = 4 at x = 5."""
    res = 0.1
    h, w = 64, 104
    rooms = np.full((h, w), OUTSIDE, np.int16)
    rooms[2:62, 2:102] = 0
    walls = np.zeros((h, w), bool)
    walls[2:62, 2] = walls[2:62, 101] = walls[2, 2:102] = walls[61, 2:102] = True
    walls[2:42, 52:54] = True  # x in [5.0, 5.2), y in [0, 4.0) (origin at cell (2, 2))
    return FloorPlan("lab", res, -0.2, -0.2, rooms, walls, np.zeros((h, w), bool), ("LAB-A",))


def test_rrt_star_goes_round_the_wall_near_optimally() -> None:
    plan = wall_room()
    cfg = TourConfig()
    search = RoadmapConfig(rrt_iterations=1500)
    space = FreeSpace(plan, clearance(plan, plan.free()) > cfg.robot_radius)
    ri, rj = np.nonzero(space.ok)
    region = (ri.astype(np.int64), rj.astype(np.int64))
    start, goal = (2.0, 1.0), (8.0, 1.0)
    path = rrt_star(space, start, goal, region, np.random.default_rng(3), search)
    assert tuple(path[0]) == start and tuple(path[-1]) == goal
    assert space.segments_ok(path[:-1], path[1:]).all()
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    # the shortest path passes the wall's tip, kept robot_radius away: (5.1, 4.0 + 0.3)
    tip = np.array([5.1, 4.0 + cfg.robot_radius])
    best = float(np.hypot(*(tip - start)) + np.hypot(*(goal - tip)))
    assert best * 0.98 <= length <= best * 1.2
    # shortcutting and smoothing keep it free and never make it longer than the RRT* path
    smooth = chaikin(space, shortcut(space, path), 3)
    assert space.segments_ok(smooth[:-1], smooth[1:]).all()
    assert float(np.hypot(*np.diff(smooth, axis=0).T).sum()) <= length + 1e-9
    # a free straight line is returned as it is: it is the optimum
    direct = rrt_star(space, (1.0, 5.0), (9.0, 5.0), region, np.random.default_rng(0), search)
    assert direct.shape == (2, 2)
    # no way through: an error, not a path through the wall
    sealed = wall_room()
    sealed.walls[2:62, 52:54] = True
    sealed_space = FreeSpace(sealed, clearance(sealed, sealed.free()) > cfg.robot_radius)
    with pytest.raises(ValueError, match="no path"):
        rrt_star(
            sealed_space,
            start,
            goal,
            region,
            np.random.default_rng(0),
            RoadmapConfig(rrt_iterations=200),
        )


def test_keep_free_mask_covers_the_path() -> None:
    plan = procedural_plan(1)
    xy = np.array([[1.0, 0.0], [3.0, 0.0]])
    mask = keep_free_mask(plan, xy, 0.3)
    i, j = plan.cell_of(1.0, 0.0)
    assert mask[i, j] and mask[i + 2, j] and mask[i - 2, j]
    assert not mask[i + 5, j] and not mask[plan.cell_of(2.0, 0.0)]
    assert mask.sum() == pytest.approx(2 * np.pi * 0.3**2 / 0.01, rel=0.5)


# ----------------------------------------------------------------------------- odometry


def straight(n: int, step: float) -> np.ndarray:
    return np.column_stack([np.arange(n) * step, np.zeros(n), np.zeros(n)])


def test_odometry_starts_at_origin_and_is_deterministic() -> None:
    _, tour = tour_of(1, 1)
    a = drifting_odometry(tour.poses, 7)
    assert a.shape == tour.poses.shape
    assert np.array_equal(a[0], [0.0, 0.0, 0.0])
    assert np.array_equal(a, drifting_odometry(tour.poses, 7))
    assert not np.array_equal(a, drifting_odometry(tour.poses, 8))
    # odometry steps follow the true steps closely (the same length within a few percent)
    true_len = np.hypot(*np.diff(tour.poses[:, :2], axis=0).T).sum()
    odo_len = np.hypot(*np.diff(a[:, :2], axis=0).T).sum()
    assert odo_len == pytest.approx(true_len, rel=0.05)


def test_odometry_does_not_drift_at_rest() -> None:
    poses = np.tile([3.0, -2.0, 1.0], (50, 1))
    assert np.array_equal(drifting_odometry(poses, 1), np.zeros((50, 3)))


def test_odometry_drift_grows_with_distance() -> None:
    poses = straight(1001, 0.1)  # 100 m straight ahead from the origin, yaw 0
    err10, err100 = [], []
    for seed in range(30):
        odo = drifting_odometry(poses, seed)
        err = np.hypot(*(odo[:, :2] - poses[:, :2]).T)
        err10.append(err[100])
        err100.append(err[1000])
    assert 0.0 < np.mean(err10) < np.mean(err100)
    assert np.mean(err100) > 5 * np.mean(err10)
    assert 0.3 < np.mean(err100) < 10.0  # drift of a few percent of the distance
    noiseless = OdometryConfig(0, 0, 0, 0, 0, 0)
    assert np.allclose(drifting_odometry(poses, 0, noiseless), poses, atol=1e-9)


def test_odometry_is_exact_without_noise_on_a_curve() -> None:
    t = np.linspace(0, 2 * np.pi, 400)
    poses = np.column_stack([np.cos(t) * 2, np.sin(t) * 2, t + np.pi / 2])
    odo = drifting_odometry(poses, 0, OdometryConfig(0, 0, 0, 0, 0, 0))
    # the odometry frame is the first pose: rotate and shift the truth into it
    c, s = np.cos(-poses[0, 2]), np.sin(-poses[0, 2])
    rel = poses[:, :2] - poses[0, :2]
    expect = np.column_stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]])
    assert np.allclose(odo[:, :2], expect, atol=1e-9)
    assert np.allclose(
        np.angle(np.exp(1j * (odo[:, 2] - (poses[:, 2] - poses[0, 2])))), 0, atol=1e-9
    )


def test_odometry_round_trips_through_odom_tdf(tmp_path: Path) -> None:
    _, tour = tour_of(0, 1)
    odo = drifting_odometry(tour.poses, 3)
    path = tmp_path / "odom.tdf"
    path.write_text(
        "".join(
            format_odom_line(int(t), Pose(*map(float, p))) + "\n"
            for t, p in zip(tour.stamps_ns, odo, strict=True)
        )
    )
    back = list(read_odometry(path))
    assert [s.stamp_ns for s in back] == tour.stamps_ns.tolist()
    assert np.allclose([list(s.pose) for s in back], odo, atol=1e-6)
