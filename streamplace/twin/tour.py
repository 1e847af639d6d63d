"""Tours through a floor plan, like COLD's standard and extended paths (issue 3, item 3).

The planner follows the sampling-based methods of Shkurti's review ("Intelligent Robot
Observers", 2013, sec. 3):

- a **PRM** (sec. 3.3, Alg. 4, s-PRM): one multi-query roadmap over the whole floor,
  nodes sampled uniformly in free configuration space and joined to their nearest
  neighbours within a radius when the straight local path is collision free; queries are
  answered with Dijkstra's algorithm. Doorways are not sampled: every door is one roadmap
  edge between an approach point on either side, so a route crosses doors only straight
  through their middle, and the robot can stop and turn in place there.
- **RRT*** (sec. 3.2, Fig. 3): single optimal paths inside a room, from the door to the
  points the robot visits; choose-parent and rewiring over the neighbours within
  ``r_n = min(gamma * sqrt(log n / n), eta)``.

Paths are shortcut (greedy visibility) and smoothed by Chaikin corner cutting where the
smoothed path stays free, then driven with a trapezoidal speed profile at 0.3-0.5 m/s,
turning in place at doorways and in rooms, and sampled like COLD's camera: every 0.204 s
with a little jitter.
"""

from __future__ import annotations

import heapq
import itertools
import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.twin.plan import OUTSIDE, FloorPlan

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TourConfig:
    """Robot, planner and timing parameters of a tour."""

    robot_radius: float = 0.3  # clearance kept from walls, m (COLD's robots are ~0.5 m wide)
    door_clearance: float = 0.12  # clearance kept from door jambs while crossing, m
    door_approach: float = 0.7  # approach points this far either side of a door's middle, m
    prm_density: float = 1.2  # PRM nodes per square metre of free configuration space
    prm_radius: float = 2.5  # PRM connection radius, m
    prm_neighbours: int = 40  # PRM: at most this many nearest neighbours within the radius
    rrt_iterations: int = 500  # RRT* samples per query
    rrt_step: float = 0.5  # RRT* steering distance eta, m
    rrt_goal_bias: float = 0.1  # RRT*: fraction of samples drawn at the goal
    smoothing_passes: int = 3  # Chaikin corner-cutting passes
    sharp_corner: float = 0.5  # rad; the robot stops and turns in place at sharper corners
    yaw_blend: float = 0.2  # m either side of a vertex over which the yaw turns smoothly
    waypoints_per_room: tuple[int, int] = (1, 2)  # points visited in a room (inclusive range)
    waypoint_clearance: float = 0.7  # visited points keep this far from walls, m
    speed: tuple[float, float] = (0.3, 0.5)  # cruising speed per stretch, m/s
    accel: float = 0.4  # linear acceleration, m/s^2
    turn_rate: tuple[float, float] = (0.35, 0.6)  # turning-in-place rate per turn, rad/s
    turn_accel: float = 1.2  # angular acceleration, rad/s^2
    frame_period: float = 0.204  # mean time between frames, s (COLD's median)
    frame_jitter: float = 0.003  # standard deviation of the frame period, s
    start_ns: int = 1_150_000_000_000_000_000  # first frame time, ns (June 2006, as COLD)


class Door(NamedTuple):
    """A doorway: its middle, the unit normal from room ``rooms[0]`` to ``rooms[1]``."""

    centre: tuple[float, float]
    normal: tuple[float, float]
    rooms: tuple[int, int]


@dataclass(frozen=True, eq=False)
class Tour:
    """A sampled drive through a plan: one entry per camera frame."""

    stamps_ns: npt.NDArray[np.int64]  #: (N,) capture times, whole microseconds
    poses: F64  #: (N, 3) true x, y (m) and yaw (rad, in (-pi, pi]), map frame
    yaw_rates: F64  #: (N,) rad/s, for motion blur
    labels: tuple[str, ...]  #: (N,) room label at each pose
    path: F64  #: (M, 2) the planned, smoothed path (all stretches joined)
    visits: tuple[str, ...]  #: rooms in the order visited


class _Space:
    """A boolean grid over a plan's frame, with vectorized point and segment tests."""

    def __init__(self, plan: FloorPlan, ok: npt.NDArray[np.bool_]) -> None:
        self.ok = ok
        self.res = plan.resolution
        self.ox = plan.origin_x
        self.oy = plan.origin_y

    def points_ok(self, pts: F64) -> npt.NDArray[np.bool_]:
        j = np.floor((pts[..., 0] - self.ox) / self.res).astype(np.int64)
        i = np.floor((pts[..., 1] - self.oy) / self.res).astype(np.int64)
        h, w = self.ok.shape
        inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        out = np.zeros(i.shape, dtype=np.bool_)
        out[inside] = self.ok[i[inside], j[inside]]
        return out

    def segments_ok(self, a: F64, b: F64) -> npt.NDArray[np.bool_]:
        """For segments ``a[k] -> b[k]`` ((E, 2) each), whether every point is in the grid's
        True cells (checked every half cell)."""
        if len(a) == 0:
            return np.zeros(0, dtype=np.bool_)
        length = np.hypot(*(b - a).T)
        n = np.ceil(length / (self.res / 2)).astype(np.int64) + 1
        edge = np.repeat(np.arange(len(a)), n)
        starts = np.cumsum(n) - n
        t = (np.arange(int(n.sum())) - starts[edge]) / np.maximum(n[edge] - 1, 1)
        pts = a[edge] + t[:, None] * (b - a)[edge]
        good = self.points_ok(pts)
        bad = np.zeros(len(a), dtype=np.int64)
        np.add.at(bad, edge, ~good)
        return np.asarray(bad == 0, dtype=np.bool_)


def _clearance(plan: FloorPlan, mask: npt.NDArray[np.bool_]) -> F64:
    """Distance in metres from each True cell of ``mask`` to the nearest False cell."""
    padded = np.pad(mask, 1).astype(np.uint8)
    dist = cv2.distanceTransform(padded, cv2.DIST_L2, 5)[1:-1, 1:-1]
    return dist.astype(np.float64) * plan.resolution


def find_doors(plan: FloorPlan, probe: float = 0.5) -> list[Door]:
    """The doorways of ``plan``: connected door cells, their middle, the normal across the
    wall (perpendicular to the cells' principal axis), and the rooms on either side."""
    count, comp = cv2.connectedComponents(plan.doors.astype(np.uint8), connectivity=8)
    free = plan.free() & ~plan.doors
    out = []
    for k in range(1, count):
        ii, jj = np.nonzero(comp == k)
        xs = plan.origin_x + (jj + 0.5) * plan.resolution
        ys = plan.origin_y + (ii + 0.5) * plan.resolution
        cx, cy = float(xs.mean()), float(ys.mean())
        if len(xs) < 2:
            continue
        cov = np.cov(np.stack([xs, ys]))
        _, vecs = np.linalg.eigh(cov)
        along = vecs[:, 1]
        normal = (float(-along[1]), float(along[0]))
        sides = []
        for sign in (-1.0, 1.0):
            room = OUTSIDE
            for dist in np.arange(0.2, probe + 0.6, plan.resolution):
                x, y = cx + sign * dist * normal[0], cy + sign * dist * normal[1]
                i, j = plan.cell_of(x, y)
                h, w = plan.shape
                if 0 <= i < h and 0 <= j < w and free[i, j]:
                    room = int(plan.rooms[i, j])
                    break
            sides.append(room)
        if OUTSIDE not in sides and sides[0] != sides[1]:
            out.append(Door((cx, cy), normal, (sides[0], sides[1])))
    return out


class Roadmap:
    """An s-PRM over free configuration space (Shkurti 2013, sec. 3.3, Alg. 4)."""

    def __init__(self, nodes: F64, edges: list[list[tuple[int, float]]]) -> None:
        self.nodes = nodes
        self.edges = edges

    @classmethod
    def build(
        cls,
        space: _Space,
        passage: _Space,
        cells: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]],
        fixed: F64,
        door_pairs: list[tuple[int, int]],
        rng: np.random.Generator,
        cfg: TourConfig,
    ) -> Roadmap:
        """Sample nodes uniformly over ``cells`` (row, col of free cells) and add the
        ``fixed`` points (which come first); ``door_pairs`` index pairs of fixed points
        joined through a door, checked against ``passage`` instead of ``space``."""
        res = space.res
        area = len(cells[0]) * res * res
        n = max(int(cfg.prm_density * area), 10)
        pick = rng.choice(len(cells[0]), size=n, replace=len(cells[0]) < n)
        jitter = rng.random((n, 2))
        sampled = np.stack(
            [
                space.ox + (cells[1][pick] + jitter[:, 0]) * res,
                space.oy + (cells[0][pick] + jitter[:, 1]) * res,
            ],
            axis=1,
        )
        nodes = np.concatenate([fixed, sampled])
        diff = nodes[:, None, :] - nodes[None, :, :]
        dist = np.hypot(diff[..., 0], diff[..., 1])
        np.fill_diagonal(dist, np.inf)
        k = min(cfg.prm_neighbours, len(nodes) - 1)
        near = np.argpartition(dist, k - 1, axis=1)[:, :k]
        ii = np.repeat(np.arange(len(nodes)), k)
        jj = near.ravel()
        keep = dist[ii, jj] <= cfg.prm_radius
        pairs = np.unique(np.sort(np.stack([ii[keep], jj[keep]], axis=1), axis=1), axis=0)
        ok = space.segments_ok(nodes[pairs[:, 0]], nodes[pairs[:, 1]])
        edges: list[list[tuple[int, float]]] = [[] for _ in range(len(nodes))]
        for a, b in pairs[ok]:
            w = float(dist[a, b])
            edges[int(a)].append((int(b), w))
            edges[int(b)].append((int(a), w))
        if door_pairs:
            dp = np.array(door_pairs, dtype=np.int64)
            through = passage.segments_ok(nodes[dp[:, 0]], nodes[dp[:, 1]])
            for (a, b), good in zip(door_pairs, through, strict=True):
                if good:
                    w = float(dist[a, b])
                    edges[a].append((b, w))
                    edges[b].append((a, w))
        return cls(nodes, edges)

    def dijkstra(self, source: int) -> tuple[F64, npt.NDArray[np.int64]]:
        """Shortest distances from ``source`` and predecessors (-1 where none)."""
        n = len(self.nodes)
        dist = np.full(n, np.inf)
        prev = np.full(n, -1, dtype=np.int64)
        dist[source] = 0.0
        heap = [(0.0, source)]
        while heap:
            d, u = heapq.heappop(heap)
            if d > dist[u]:
                continue
            for v, w in self.edges[u]:
                nd = d + w
                if nd < dist[v]:
                    dist[v] = nd
                    prev[v] = u
                    heapq.heappush(heap, (nd, v))
        return dist, prev


def _trace(prev: npt.NDArray[np.int64], goal: int) -> list[int]:
    out = [goal]
    while prev[out[-1]] >= 0:
        out.append(int(prev[out[-1]]))
    return out[::-1]


def rrt_star(
    space: _Space,
    start: tuple[float, float],
    goal: tuple[float, float],
    region: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]],
    rng: np.random.Generator,
    cfg: TourConfig,
) -> F64:
    """An optimal path from ``start`` to ``goal`` by RRT* (Shkurti 2013, sec. 3.2, Fig. 3),
    sampling the cells ``region`` (row, col arrays) with goal bias. A free straight segment
    is returned at once (it is the optimum). Raises :class:`ValueError` if no path is found."""
    s = np.array(start, dtype=np.float64)
    g = np.array(goal, dtype=np.float64)
    if space.segments_ok(s[None], g[None])[0]:
        return np.stack([s, g])
    cap = cfg.rrt_iterations + 1
    nodes = np.zeros((cap, 2))
    parent = np.full(cap, -1, dtype=np.int64)
    cost = np.zeros(cap)
    children: list[set[int]] = [set() for _ in range(cap)]
    nodes[0] = s
    n = 1
    area = len(region[0]) * space.res**2
    gamma = 2.0 * math.sqrt(1.5 * area / math.pi)
    best, best_cost = -1, math.inf
    for _ in range(cfg.rrt_iterations):
        if rng.random() < cfg.rrt_goal_bias:
            x_rand = g
        else:
            c = int(rng.integers(len(region[0])))
            x_rand = np.array(
                [
                    space.ox + (region[1][c] + rng.random()) * space.res,
                    space.oy + (region[0][c] + rng.random()) * space.res,
                ]
            )
        d_all = np.hypot(*(nodes[:n] - x_rand).T)
        near_i = int(np.argmin(d_all))
        step = x_rand - nodes[near_i]
        length = float(np.hypot(*step))
        if length < 1e-9:
            continue
        x_new = nodes[near_i] + step * min(1.0, cfg.rrt_step / length)
        if not space.segments_ok(nodes[near_i][None], x_new[None])[0]:
            continue
        r = min(gamma * math.sqrt(math.log(n + 1) / (n + 1)), cfg.rrt_step * 2)
        d_new = np.hypot(*(nodes[:n] - x_new).T)
        near = np.flatnonzero(d_new <= max(r, cfg.rrt_step))
        free = space.segments_ok(nodes[near], np.repeat(x_new[None], len(near), axis=0))
        near, d_near = near[free], d_new[near[free]]
        if len(near) == 0:
            continue
        through = cost[near] + d_near
        p = int(near[int(np.argmin(through))])
        k = n
        nodes[k], parent[k], cost[k] = x_new, p, float(through.min())
        children[p].add(k)
        n += 1
        # Rewire: neighbours reached more cheaply through the new node change parent.
        for q_raw, dq in zip(near.tolist(), d_near.tolist(), strict=True):
            q = int(q_raw)
            delta = float(cost[q]) - (float(cost[k]) + float(dq))
            if q != p and delta > 1e-9:
                children[int(parent[q])].discard(q)
                parent[q] = k
                children[k].add(q)
                stack: list[int] = [q]
                while stack:
                    u = stack.pop()
                    cost[u] -= delta
                    stack.extend(children[u])
        d_goal = float(np.hypot(*(g - x_new)))
        if (
            d_goal <= cfg.rrt_step
            and cost[k] + d_goal < best_cost
            and space.segments_ok(x_new[None], g[None])[0]
        ):
            best, best_cost = k, cost[k] + d_goal
    if best < 0:
        raise ValueError(f"RRT* found no path from {start} to {goal}")
    # The tree may have been rewired after the goal link was found: re-pick the best.
    ends = np.flatnonzero(np.hypot(*(nodes[:n] - g).T) <= cfg.rrt_step)
    total = cost[ends] + np.hypot(*(nodes[ends] - g).T)
    linkable = space.segments_ok(nodes[ends], np.repeat(g[None], len(ends), axis=0))
    best = int(ends[linkable][int(np.argmin(total[linkable]))])
    chain = [best]
    while parent[chain[-1]] >= 0:
        chain.append(int(parent[chain[-1]]))
    return np.concatenate([nodes[chain[::-1]], g[None]])


def shortcut(space: _Space, pts: F64) -> F64:
    """Greedy visibility shortcutting: from each kept point jump to the farthest later point
    that a free straight segment reaches."""
    if len(pts) <= 2:
        return pts
    out = [0]
    i = 0
    while i < len(pts) - 1:
        later = np.arange(len(pts) - 1, i, -1)
        ok = space.segments_ok(np.repeat(pts[i][None], len(later), axis=0), pts[later])
        i = int(later[int(np.argmax(ok))]) if ok.any() else i + 1
        out.append(i)
    return pts[out]


def chaikin(space: _Space, pts: F64, passes: int) -> F64:
    """Chaikin corner cutting (end points fixed); the unsmoothed path where a pass would
    leave free space."""
    for _ in range(passes):
        if len(pts) <= 2:
            return pts
        q = 0.75 * pts[:-1] + 0.25 * pts[1:]
        r = 0.25 * pts[:-1] + 0.75 * pts[1:]
        inner = np.stack([q, r], axis=1).reshape(-1, 2)[1:-1]
        cand = np.concatenate([pts[:1], inner, pts[-1:]])
        if not space.segments_ok(cand[:-1], cand[1:]).all():
            return pts
        pts = cand
    return pts


def cold_route(plan: FloorPlan, sequence_number: int) -> tuple[str, ...]:
    """Rooms a COLD-like sequence visits: the extended path (even numbers) visits every
    room; the standard path (odd numbers) a fixed half of them, the same for every odd
    sequence of a lab (drawn from the lab name)."""
    rooms = [label for label in plan.labels if not label.startswith("CR")]
    if sequence_number % 2 == 0:
        return tuple(rooms)
    rng = np.random.default_rng(zlib.crc32(plan.lab.encode()))
    keep = sorted(int(k) for k in rng.permutation(len(rooms))[: math.ceil(len(rooms) / 2)])
    return tuple(rooms[k] for k in keep)


class _Leg(NamedTuple):
    points: F64  # (K, 2) polyline
    speed: float  # cruising speed, m/s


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
    clear = _clearance(plan, free & ~plan.doors)
    cspace = clear > cfg.robot_radius
    space = _Space(plan, cspace)
    passage = _Space(plan, _clearance(plan, free) > cfg.door_clearance)

    # Fixed roadmap points: the start, door approach points (pairs), visited-room waypoints.
    corridor = [k for k, label in enumerate(plan.labels) if label.startswith("CR")]
    start_room = corridor[0] if corridor else 0
    si, sj = np.nonzero(cspace & (plan.rooms == start_room))
    if len(si) == 0:
        raise ValueError(f"the start room of {plan.lab} has no room for the robot")
    sx = plan.origin_x + (sj + 0.5) * plan.resolution
    sy = plan.origin_y + (si + 0.5) * plan.resolution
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
            fixed.append(
                (
                    plan.origin_x + (cj[c] + 0.5) * plan.resolution,
                    plan.origin_y + (ci[c] + 0.5) * plan.resolution,
                )
            )
    cells = np.nonzero(cspace)
    targets = [w for label in visit for w in waypoints[label]]
    for attempt in range(4):  # a sparse roadmap may miss a narrow room: sample it denser
        dense = replace(cfg, prm_density=cfg.prm_density * 2**attempt)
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
        route = _trace(prev, dst)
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
                stops.append(rrt_star(space, (a[0], a[1]), (b[0], b[1]), region, rng, cfg))
        nearest_entry = int(np.argmin(np.hypot(*(roadmap.nodes - np.array(entry)).T)))
        current = nearest_entry
    roadmap_legs(current, 0)

    legs = []
    for pts in stops:
        if len(pts) < 2 or (float(np.hypot(*(pts[-1] - pts[0]))) < 1e-6 and len(pts) == 2):
            continue
        smooth = chaikin(space, shortcut(space, pts), cfg.smoothing_passes)
        legs.append(_Leg(smooth, float(rng.uniform(*cfg.speed))))
    return _sample(plan, legs, tuple(order), rng, cfg)


def _trapezoid(distance: float, vmax: float, accel: float) -> tuple[float, float, float]:
    """(ramp time, peak speed, total time) of a rest-to-rest trapezoidal profile."""
    if distance <= 0:
        return 0.0, 0.0, 0.0
    if distance >= vmax * vmax / accel:
        ramp = vmax / accel
        return ramp, vmax, 2 * ramp + (distance - vmax * ramp) / vmax
    peak = math.sqrt(distance * accel)
    ramp = peak / accel
    return ramp, peak, 2 * ramp


def _progress(t: F64, ramp: float, peak: float, total: float, accel: float) -> F64:
    """Distance covered at times ``t`` (0 <= t <= total) of a trapezoidal profile."""
    a = 0.5 * accel * np.minimum(t, ramp) ** 2
    cruise = peak * np.clip(t - ramp, 0.0, max(total - 2 * ramp, 0.0))
    td = np.clip(t - (total - ramp), 0.0, ramp)
    dec = peak * td - 0.5 * accel * td**2
    return np.asarray(a + cruise + dec, dtype=np.float64)


def _sample(
    plan: FloorPlan,
    legs: list[_Leg],
    visits: tuple[str, ...],
    rng: np.random.Generator,
    cfg: TourConfig,
) -> Tour:
    """Turn legs into timed motion (turn in place, then drive) and sample it as frames.

    A leg is split at corners sharper than ``sharp_corner`` (where smoothing could not cut
    them): the robot stops there and turns in place. Elsewhere its yaw follows the heading
    of each straight piece and blends into the next one over ``yaw_blend`` either side of
    a vertex."""
    # Each primitive: (kind, duration, scalars, table). A turn's scalars are (yaw0, dyaw,
    # ramp, peak); a drive's are (ramp, peak) and its table rows (arc, x, y, yaw).
    prims: list[tuple[str, float, tuple[float, ...], F64 | None]] = []
    yaw: float | None = None
    for leg in legs:
        seg = np.diff(leg.points, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        keep = seg_len > 1e-9
        pts = np.concatenate([leg.points[:1], leg.points[1:][keep]])
        if len(pts) < 2:
            continue
        heads = np.unwrap(np.arctan2(*np.diff(pts, axis=0).T[::-1]))
        cut = np.flatnonzero(np.abs(np.diff(heads)) > cfg.sharp_corner) + 1  # vertex indices
        bounds = [0, *cut.tolist(), len(pts) - 1]
        for b0, b1 in itertools.pairwise(bounds):
            run = pts[b0 : b1 + 1]
            seg = np.diff(run, axis=0)
            seg_len = np.hypot(seg[:, 0], seg[:, 1])
            head = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
            if yaw is not None:
                turn = math.remainder(float(head[0]) - yaw, math.tau)
                if abs(turn) > 1e-3:
                    rate = float(rng.uniform(*cfg.turn_rate))
                    ramp, peak, total = _trapezoid(abs(turn), rate, cfg.turn_accel)
                    prims.append(("turn", total, (yaw, turn, ramp, peak), None))
                head = head - head[0] + yaw + turn
            arc = np.concatenate([[0.0], np.cumsum(seg_len)])
            blend = np.minimum(cfg.yaw_blend, 0.45 * seg_len)
            y_arc = np.stack([arc[:-1] + blend, arc[1:] - blend], axis=1).ravel()
            y_arc = np.concatenate([[0.0], y_arc, [arc[-1]]])
            y_val = np.concatenate([head[:1], np.repeat(head, 2), head[-1:]])
            ramp, peak, total = _trapezoid(float(arc[-1]), leg.speed, cfg.accel)
            u = np.union1d(arc, y_arc)  # both tables are exact on the union of breakpoints
            table = np.column_stack(
                [
                    u,
                    np.interp(u, arc, run[:, 0]),
                    np.interp(u, arc, run[:, 1]),
                    np.interp(u, y_arc, y_val),
                ]
            )
            prims.append(("drive", total, (ramp, peak), table))
            yaw = float(head[-1])
    if not prims:
        raise ValueError(f"the tour of {plan.lab} is empty")
    durations = np.array([p[1] for p in prims])
    begins = np.concatenate([[0.0], np.cumsum(durations)])
    horizon = float(begins[-1])
    n_est = int(horizon / cfg.frame_period * 1.2) + 16
    periods = np.clip(
        rng.normal(cfg.frame_period, cfg.frame_jitter, n_est),
        cfg.frame_period * 0.85,
        cfg.frame_period * 1.15,
    )
    micros = np.round(np.concatenate([[0.0], np.cumsum(periods)]) * 1e6).astype(np.int64)
    micros = micros[micros <= int(horizon * 1e6)]
    times = micros / 1e6
    which = np.clip(np.searchsorted(begins, times, side="right") - 1, 0, len(prims) - 1)
    poses = np.zeros((len(times), 3))
    last_xy = np.zeros(2)
    for k, (kind, total, data, tab) in enumerate(prims):
        sel = which == k
        local = np.clip(times[sel] - begins[k], 0.0, total)
        if kind == "drive":
            assert tab is not None
            table = tab
            ramp, peak = data
            s = _progress(local, ramp, peak, total, cfg.accel)
            poses[sel, 0] = np.interp(s, table[:, 0], table[:, 1])
            poses[sel, 1] = np.interp(s, table[:, 0], table[:, 2])
            poses[sel, 2] = np.interp(s, table[:, 0], table[:, 3])
            last_xy = table[-1, 1:3]
        else:
            yaw0, turn, ramp, peak = data
            done = _progress(local, ramp, peak, total, cfg.turn_accel)
            poses[sel, 0:2] = last_xy
            poses[sel, 2] = yaw0 + math.copysign(1.0, turn) * done
    yaw_unwrapped = np.unwrap(poses[:, 2])
    rates = np.gradient(yaw_unwrapped, times) if len(times) > 1 else np.zeros(len(times))
    poses[:, 2] = np.angle(np.exp(1j * poses[:, 2]))
    labels = tuple(plan.labels[max(plan.room_at(x, y), 0)] for x, y, _ in poses)
    path = np.concatenate([leg.points for leg in legs])
    return Tour(
        stamps_ns=cfg.start_ns + micros * 1000,
        poses=poses,
        yaw_rates=np.asarray(rates, dtype=np.float64),
        labels=labels,
        path=path,
        visits=visits,
    )


def keep_free_mask(plan: FloorPlan, xy: F64, radius: float) -> npt.NDArray[np.bool_]:
    """(H, W) True on cells within ``radius`` metres of any point of ``xy`` ((N, 2)): the
    floor a path needs, which the scene builder must leave clear of furniture."""
    mask = np.zeros(plan.shape, dtype=np.uint8)
    h, w = plan.shape
    j = np.floor((xy[:, 0] - plan.origin_x) / plan.resolution).astype(np.int64)
    i = np.floor((xy[:, 1] - plan.origin_y) / plan.resolution).astype(np.int64)
    inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
    mask[i[inside], j[inside]] = 1
    r = max(math.ceil(radius / plan.resolution), 0)
    if r:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        return np.asarray(cv2.dilate(mask, kernel) > 0, dtype=np.bool_)
    return mask.astype(np.bool_)
