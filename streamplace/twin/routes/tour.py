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

import numpy as np
import numpy.typing as npt

from streamplace.cold import path_kind
from streamplace.twin.plans.grid import FloorPlan
from streamplace.twin.routes.motion import Leg, MotionConfig, Tour, drive_legs
from streamplace.twin.routes.roadmap import (
    FreeSpace,
    Roadmap,
    RoadmapConfig,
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
    free = plan.free()
    clear = clearance(plan, free & ~plan.doors)
    cspace = clear > cfg.robot_radius
    space = FreeSpace(plan, cspace)
    passage = FreeSpace(plan, clearance(plan, free) > cfg.door_clearance)

    # Fixed roadmap points: the start, door approach points (pairs), visited-room waypoints.
    corridor = [k for k, label in enumerate(plan.labels) if label.startswith("CR")]
    start_room = corridor[0] if corridor else 0
    si, sj = np.nonzero(cspace & (plan.rooms == start_room))
    if len(si) == 0:
        raise ValueError(f"the start room of {plan.lab} has no room for the robot")
    sx, sy = plan.points_of(si, sj)
    k0 = int(np.argmin(np.hypot(sx, sy)))
    fixed: list[tuple[float, float]] = [(float(sx[k0]), float(sy[k0]))]
    door_pairs: list[tuple[int, int]] = []
    approach_of: dict[int, int] = {}  # fixed index of an approach point -> its room
    for door in find_doors(plan):
        ends = []
        for sign in (-1.0, 1.0):
            for dist in np.arange(cfg.door_approach, cfg.door_approach + 0.8, plan.resolution):
                p = (
                    door.centre[0] + sign * dist * door.normal[0],
                    door.centre[1] + sign * dist * door.normal[1],
                )
                if space.points_ok(np.array([p]))[0]:
                    ends.append(p)
                    break
        if len(ends) == 2:
            for p, room in zip(ends, door.rooms, strict=True):
                approach_of[len(fixed)] = room
                fixed.append(p)
            door_pairs.append((len(fixed) - 2, len(fixed) - 1))
    waypoints: dict[str, list[int]] = {}
    for label in visit:
        room = index[label]
        ci, cj = np.nonzero(cspace & (plan.rooms == room))
        if len(ci) == 0:
            raise ValueError(f"room {label} of {plan.lab} has no room for the robot")
        spacious = clear[ci, cj] >= cfg.waypoint_clearance
        pool = np.flatnonzero(spacious) if spacious.any() else [int(np.argmax(clear[ci, cj]))]
        lo, hi = cfg.waypoints_per_room
        count = int(rng.integers(lo, hi + 1))
        picks = rng.choice(pool, size=count, replace=len(pool) < count)
        waypoints[label] = []
        for c in picks:
            waypoints[label].append(len(fixed))
            fixed.append(plan.centre_of(int(ci[c]), int(cj[c])))
    cells = np.nonzero(cspace)
    targets = [w for label in visit for w in waypoints[label]]
    for attempt in range(4):  # a sparse roadmap may miss a narrow room: sample it denser
        dense = replace(cfg.roadmap, prm_density=cfg.roadmap.prm_density * 2**attempt)
        roadmap = Roadmap.build(
            space, passage, (cells[0], cells[1]), np.array(fixed), door_pairs, rng, dense
        )
        dist0, _ = roadmap.dijkstra(0)
        if np.isfinite(dist0[targets]).all():
            break
    for label in visit:
        if not np.isfinite(dist0[waypoints[label]]).all():
            raise ValueError(f"room {label} of {plan.lab} cannot be reached from the corridor")
    order = sorted(visit, key=lambda label: float(dist0[waypoints[label][0]]))

    stops: list[F64] = []  # polylines between turn-in-place stops
    current = 0

    def roadmap_legs(src: int, dst: int) -> int:
        """Append the roadmap route src -> dst, split at door approach points."""
        _, prev = roadmap.dijkstra(src)
        route = trace_route(prev, dst)
        run = [route[0]]
        for node in route[1:]:
            run.append(node)
            if node in approach_of:
                stops.append(roadmap.nodes[run])
                run = [node]
        if len(run) > 1:
            stops.append(roadmap.nodes[run])
        return dst

    for label in order:
        room = index[label]
        ri, rj = np.nonzero(cspace & (plan.rooms == room))
        region = (ri.astype(np.int64), rj.astype(np.int64))
        wps = waypoints[label]
        # Multi-query roadmap to the first point, whose last door gives the room's entry.
        before = len(stops)
        current = roadmap_legs(current, wps[0])
        entry_leg = stops.pop() if len(stops) > before else None
        entry = tuple(entry_leg[0]) if entry_leg is not None else tuple(roadmap.nodes[current])
        # Inside the room: single optimal paths by RRT*, door -> points -> door.
        inside = [entry] + [tuple(roadmap.nodes[w]) for w in wps] + [entry]
        for a, b in itertools.pairwise(inside):
            if math.dist(a, b) > 1e-6:
                stops.append(rrt_star(space, (a[0], a[1]), (b[0], b[1]), region, rng, cfg.roadmap))
        nearest_entry = int(np.argmin(np.hypot(*(roadmap.nodes - np.array(entry)).T)))
        current = nearest_entry
    roadmap_legs(current, 0)

    legs = []
    for pts in stops:
        if len(pts) < 2 or (float(np.hypot(*(pts[-1] - pts[0]))) < 1e-6 and len(pts) == 2):
            continue
        smooth = chaikin(space, shortcut(space, pts), cfg.smoothing_passes)
        legs.append(Leg(smooth, float(rng.uniform(*cfg.motion.speed))))
    return drive_legs(plan, legs, tuple(order), rng, cfg.motion)
