"""Tours through a floor plan, like COLD's standard and extended paths.

COLD's robots drove a standard path (odd sequence numbers) through part of a lab and an
extended path (even numbers) through all of it (Ullah et al. 2007). A tour starts in the
corridor, visits the rooms of its route in order of roadmap distance, one or two points in
each, and comes back: routes between rooms follow the PRM (:mod:`streamplace.twin.routes.roadmap`),
paths inside a room come from RRT*, and the result is smoothed, then driven and sampled
(:mod:`streamplace.twin.routes.motion`).
"""

from __future__ import annotations

import itertools
import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from streamplace.cold import path_kind
from streamplace.twin.plans.grid import FloorPlan
from streamplace.twin.routes.motion import Leg, MotionConfig, Tour, drive_legs
from streamplace.twin.routes.roadmap import (
    FreeSpace,
    Roadmap,
    RoadmapConfig,
    RoadmapDoor,
    chaikin,
    clearance,
    find_doors,
    rrt_star,
    shortcut,
    trace_route,
)

__all__ = ["Tour", "TourConfig", "cold_route", "plan_tour"]

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TourConfig:
    """Robot and route parameters of a tour, and those of its planners and motion."""

    robot_radius: float = 0.3  # clearance kept from walls, m (COLD's robots are ~0.5 m wide)
    door_clearance: float = 0.12  # clearance kept from door jambs while crossing, m
    door_approach: float = 0.7  # approach points this far either side of a door's middle, m
    smoothing_passes: int = 3  # Chaikin corner-cutting passes
    waypoints_per_room: tuple[int, int] = (1, 2)  # points visited in a room (inclusive range)
    waypoint_clearance: float = 0.7  # visited points keep this far from walls, m
    roadmap: RoadmapConfig = field(default_factory=RoadmapConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)


def cold_route(plan: FloorPlan, sequence_number: int) -> tuple[str, ...]:
    """Rooms a COLD-like sequence visits: the extended path (even numbers) visits every
    room; the standard path (odd numbers) a fixed half of them, the same for every odd
    sequence of a lab (drawn from the lab name)."""
    rooms = [label for label in plan.labels if not label.startswith("CR")]
    if path_kind(sequence_number) == "extended":
        return tuple(rooms)
    rng = np.random.default_rng(zlib.crc32(plan.lab.encode()))
    keep = sorted(int(k) for k in rng.permutation(len(rooms))[: math.ceil(len(rooms) / 2)])
    return tuple(rooms[k] for k in keep)


def plan_tour(
    plan: FloorPlan,
    visit: Sequence[str],
    seed: int | Sequence[int],
    config: TourConfig | None = None,
) -> Tour:
    """Plan and sample a tour: from the corridor point nearest the map origin, into every
    room of ``visit`` (in order of roadmap distance), and back. Deterministic in ``seed``."""
    cfg = config if config is not None else TourConfig()
    rng = np.random.default_rng(seed)
    index = {label: k for k, label in enumerate(plan.labels)}
    unknown = [label for label in visit if label not in index]
    if unknown:
        raise ValueError(f"rooms {unknown} are not in the plan of {plan.lab}")
    site = _Site.of(plan, index, cfg)
    fixed = _fixed_points(site, visit, rng)
    roadmap, dist0 = _roadmap(site, fixed, visit, rng)
    order = _visit_order(site, visit, fixed, dist0)
    legs = _legs(site, _stops(site, order, roadmap, fixed, rng), rng)
    return drive_legs(plan, legs, tuple(order), rng, cfg.motion)


@dataclass(frozen=True, eq=False)
class _Site:
    """A plan as the tour planner sees it: where the robot's centre may be, and where it
    may cross a door."""

    plan: FloorPlan
    index: dict[str, int]  #: room label -> room index
    cfg: TourConfig
    clear: F64  #: (H, W) clearance of each free cell off the doorways, m
    cspace: npt.NDArray[np.bool_]  #: (H, W) the robot's centre may be there
    space: FreeSpace  #: ``cspace`` with its point and segment tests
    passage: FreeSpace  #: where a door may be crossed (``door_clearance`` from its jambs)

    @classmethod
    def of(cls, plan: FloorPlan, index: dict[str, int], cfg: TourConfig) -> _Site:
        free = plan.free()
        clear = clearance(plan, free & ~plan.doors)
        cspace = clear > cfg.robot_radius
        passage = FreeSpace(plan, clearance(plan, free) > cfg.door_clearance)
        return cls(plan, index, cfg, clear, cspace, FreeSpace(plan, cspace), passage)

    def room_cells(self, room: int) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
        """Rows and columns of the cells of ``room`` where the robot's centre may be."""
        rows, cols = np.nonzero(self.cspace & (self.plan.rooms == room))
        return rows, cols


class _Fixed(NamedTuple):
    """The fixed points of the roadmap: the start (index 0), the door approach points and
    the waypoints of the visited rooms."""

    points: list[tuple[float, float]]
    door_pairs: list[tuple[int, int]]  #: approach points joined through a door
    approach_of: dict[int, int]  #: index of an approach point -> its room
    waypoints: dict[str, list[int]]  #: visited room -> indices of its waypoints


def _fixed_points(site: _Site, visit: Sequence[str], rng: np.random.Generator) -> _Fixed:
    """The start, a pair of approach points per door and the waypoints of ``visit``."""
    points = [_start(site)]
    door_pairs, approach_of = _door_approaches(site, points)
    waypoints = _waypoints(site, visit, rng, points)
    return _Fixed(points, door_pairs, approach_of, waypoints)


def _start(site: _Site) -> tuple[float, float]:
    """The point of the corridor (else of room 0) nearest the map origin."""
    plan = site.plan
    corridor = [k for k, label in enumerate(plan.labels) if label.startswith("CR")]
    si, sj = site.room_cells(corridor[0] if corridor else 0)
    if len(si) == 0:
        raise ValueError(f"the start room of {plan.lab} has no room for the robot")
    sx, sy = plan.points_of(si, sj)
    k0 = int(np.argmin(np.hypot(sx, sy)))
    return (float(sx[k0]), float(sy[k0]))


def _door_approaches(
    site: _Site, points: list[tuple[float, float]]
) -> tuple[list[tuple[int, int]], dict[int, int]]:
    """Append an approach point on either side of each door that has room for both; return
    the pairs (indices into ``points``) and the room of each approach point."""
    door_pairs: list[tuple[int, int]] = []
    approach_of: dict[int, int] = {}
    for door in find_doors(site.plan):
        ends = [p for p in (_approach(site, door, sign) for sign in (-1.0, 1.0)) if p is not None]
        if len(ends) == 2:
            for p, room in zip(ends, door.rooms, strict=True):
                approach_of[len(points)] = room
                points.append(p)
            door_pairs.append((len(points) - 2, len(points) - 1))
    return door_pairs, approach_of


def _approach(site: _Site, door: RoadmapDoor, sign: float) -> tuple[float, float] | None:
    """The first point free for the robot ``door_approach`` to 0.8 m further from the
    door's middle, on the side ``sign`` of its normal; None if there is none."""
    start, resolution = site.cfg.door_approach, site.plan.resolution
    for dist in np.arange(start, start + 0.8, resolution):
        p = (
            door.centre[0] + sign * dist * door.normal[0],
            door.centre[1] + sign * dist * door.normal[1],
        )
        if site.space.points_ok(np.array([p]))[0]:
            return p
    return None


def _waypoints(
    site: _Site, visit: Sequence[str], rng: np.random.Generator, points: list[tuple[float, float]]
) -> dict[str, list[int]]:
    """Append the points visited in each room of ``visit`` (``waypoints_per_room`` of them,
    ``waypoint_clearance`` from the walls where the room allows); return their indices."""
    cfg, plan = site.cfg, site.plan
    waypoints: dict[str, list[int]] = {}
    for label in visit:
        ci, cj = site.room_cells(site.index[label])
        if len(ci) == 0:
            raise ValueError(f"room {label} of {plan.lab} has no room for the robot")
        spacious = site.clear[ci, cj] >= cfg.waypoint_clearance
        pool = np.flatnonzero(spacious) if spacious.any() else [int(np.argmax(site.clear[ci, cj]))]
        lo, hi = cfg.waypoints_per_room
        count = int(rng.integers(lo, hi + 1))
        picks = rng.choice(pool, size=count, replace=len(pool) < count)
        waypoints[label] = []
        for c in picks:
            waypoints[label].append(len(points))
            points.append(plan.centre_of(int(ci[c]), int(cj[c])))
    return waypoints


def _roadmap(
    site: _Site, fixed: _Fixed, visit: Sequence[str], rng: np.random.Generator
) -> tuple[Roadmap, F64]:
    """The PRM through the fixed points, and the distances on it from the start; a sparse
    roadmap that misses a waypoint (a narrow room) is sampled again, denser."""
    cells = np.nonzero(site.cspace)
    targets = [w for label in visit for w in fixed.waypoints[label]]
    base = site.cfg.roadmap
    for attempt in range(4):  # a sparse roadmap may miss a narrow room: sample it denser
        dense = replace(base, prm_density=base.prm_density * 2**attempt)
        roadmap = Roadmap.build(
            site.space,
            site.passage,
            (cells[0], cells[1]),
            np.array(fixed.points),
            fixed.door_pairs,
            rng,
            dense,
        )
        dist0, _ = roadmap.dijkstra(0)
        if np.isfinite(dist0[targets]).all():
            break
    return roadmap, dist0


def _visit_order(site: _Site, visit: Sequence[str], fixed: _Fixed, dist0: F64) -> list[str]:
    """The rooms of ``visit`` by roadmap distance of their first waypoint from the start."""
    for label in visit:
        if not np.isfinite(dist0[fixed.waypoints[label]]).all():
            raise ValueError(f"room {label} of {site.plan.lab} cannot be reached from the corridor")
    return sorted(visit, key=lambda label: float(dist0[fixed.waypoints[label][0]]))


def _route_legs(roadmap: Roadmap, approach_of: dict[int, int], src: int, dst: int) -> list[F64]:
    """The roadmap route ``src`` -> ``dst`` as polylines split at door approach points."""
    _, prev = roadmap.dijkstra(src)
    route = trace_route(prev, dst)
    legs: list[F64] = []
    run = [route[0]]
    for node in route[1:]:
        run.append(node)
        if node in approach_of:
            legs.append(roadmap.nodes[run])
            run = [node]
    if len(run) > 1:
        legs.append(roadmap.nodes[run])
    return legs


def _stops(
    site: _Site,
    order: list[str],
    roadmap: Roadmap,
    fixed: _Fixed,
    rng: np.random.Generator,
) -> list[F64]:
    """The polylines between turn-in-place stops: to each room of ``order`` on the
    multi-query roadmap (whose last door gives the room's entry), inside it by RRT* (entry
    -> waypoints -> entry), and back to the start."""
    stops: list[F64] = []
    current = 0
    for label in order:
        ri, rj = site.room_cells(site.index[label])
        region = (ri.astype(np.int64), rj.astype(np.int64))
        wps = fixed.waypoints[label]
        legs = _route_legs(roadmap, fixed.approach_of, current, wps[0])
        stops.extend(legs)
        entry_leg = stops.pop() if legs else None
        entry = tuple(entry_leg[0]) if entry_leg is not None else tuple(roadmap.nodes[wps[0]])
        inside = [entry] + [tuple(roadmap.nodes[w]) for w in wps] + [entry]
        for a, b in itertools.pairwise(inside):
            if math.dist(a, b) > 1e-6:
                path = rrt_star(
                    site.space, (a[0], a[1]), (b[0], b[1]), region, rng, site.cfg.roadmap
                )
                stops.append(path)
        current = int(np.argmin(np.hypot(*(roadmap.nodes - np.array(entry)).T)))
    stops.extend(_route_legs(roadmap, fixed.approach_of, current, 0))
    return stops


def _legs(site: _Site, stops: list[F64], rng: np.random.Generator) -> list[Leg]:
    """The stops' polylines shortcut and smoothed, each at a cruising speed of its own."""
    legs = []
    for pts in stops:
        if len(pts) < 2 or (float(np.hypot(*(pts[-1] - pts[0]))) < 1e-6 and len(pts) == 2):
            continue
        smooth = chaikin(site.space, shortcut(site.space, pts), site.cfg.smoothing_passes)
        legs.append(Leg(smooth, float(rng.uniform(*site.cfg.motion.speed))))
    return legs
