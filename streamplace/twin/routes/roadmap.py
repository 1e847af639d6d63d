"""Roadmap planning over a floor plan: where the robot can go, and how.

The planners of Shkurti's review ("Intelligent Robot Observers", 2013, sec. 3):

- a **PRM** (sec. 3.3, Alg. 4, s-PRM): one multi-query roadmap over the whole floor,
  nodes sampled uniformly in free configuration space and joined to their nearest
  neighbours within a radius when the straight local path is collision free; queries are
  answered with Dijkstra's algorithm. Doorways are not sampled: every door is one roadmap
  edge between an approach point on either side, so a route crosses doors only straight
  through their middle.
- **RRT*** (sec. 3.2, Fig. 3): single optimal paths inside a room, from the door to the
  points the robot visits; choose-parent and rewiring over the neighbours within
  ``r_n = min(gamma * sqrt(log n / n), eta)``.

Paths are shortcut (greedy visibility) and smoothed by Chaikin corner cutting where the
smoothed path stays free. Configuration space is a :class:`FreeSpace`: the plan's cells
where the robot's centre may be, from :func:`clearance`.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.twin.plans.grid import OUTSIDE, FloorPlan

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RoadmapConfig:
    """Parameters of the PRM and of RRT*."""

    prm_density: float = 1.2  # PRM nodes per square metre of free configuration space
    prm_radius: float = 2.5  # PRM connection radius, m
    prm_neighbours: int = 40  # PRM: at most this many nearest neighbours within the radius
    rrt_iterations: int = 500  # RRT* samples per query
    rrt_step: float = 0.5  # RRT* steering distance eta, m
    rrt_goal_bias: float = 0.1  # RRT*: fraction of samples drawn at the goal


class RoadmapDoor(NamedTuple):
    """A doorway as the roadmap crosses it: its middle, the unit normal from room
    ``rooms[0]`` to ``rooms[1]``."""

    centre: tuple[float, float]
    normal: tuple[float, float]
    rooms: tuple[int, int]


class FreeSpace:
    """A boolean grid over a plan's frame (True where the robot's centre may be), with
    vectorized point and segment tests."""

    def __init__(self, plan: FloorPlan, ok: npt.NDArray[np.bool_]) -> None:
        self.plan = plan
        self.ok = ok
        self.res = plan.resolution

    def points_ok(self, pts: F64) -> npt.NDArray[np.bool_]:
        """For points ``pts`` (..., 2), whether each lies in a True cell."""
        i, j = self.plan.cells_of(pts)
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


def clearance(plan: FloorPlan, mask: npt.NDArray[np.bool_]) -> F64:
    """Distance in metres from each True cell of ``mask`` to the nearest False cell."""
    padded = np.pad(mask, 1).astype(np.uint8)
    dist = cv2.distanceTransform(padded, cv2.DIST_L2, 5)[1:-1, 1:-1]
    return dist.astype(np.float64) * plan.resolution


def find_doors(plan: FloorPlan, probe: float = 0.5) -> list[RoadmapDoor]:
    """The doorways of ``plan``: connected door cells, their middle, the normal across the
    wall (perpendicular to the cells' principal axis), and the rooms on either side."""
    count, comp = cv2.connectedComponents(plan.doors.astype(np.uint8), connectivity=8)
    free = plan.free() & ~plan.doors
    out = []
    for k in range(1, count):
        ii, jj = np.nonzero(comp == k)
        xs, ys = plan.points_of(ii, jj)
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
            out.append(RoadmapDoor((cx, cy), normal, (sides[0], sides[1])))
    return out


class Roadmap:
    """An s-PRM over free configuration space (Shkurti 2013, sec. 3.3, Alg. 4)."""

    def __init__(self, nodes: F64, edges: list[list[tuple[int, float]]]) -> None:
        self.nodes = nodes
        self.edges = edges

    @classmethod
    def build(
        cls,
        space: FreeSpace,
        passage: FreeSpace,
        cells: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]],
        fixed: F64,
        door_pairs: list[tuple[int, int]],
        rng: np.random.Generator,
        cfg: RoadmapConfig,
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
            space.plan.points_of(cells[0][pick], cells[1][pick], (jitter[:, 0], jitter[:, 1])),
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


def trace_route(prev: npt.NDArray[np.int64], goal: int) -> list[int]:
    """The node indices from the source of a :meth:`Roadmap.dijkstra` run to ``goal``."""
    out = [goal]
    while prev[out[-1]] >= 0:
        out.append(int(prev[out[-1]]))
    return out[::-1]


class _Tree:
    """An RRT* tree of at most ``cap`` nodes: positions, parents, costs from the root (path
    length) and children, so that a rewired subtree's costs can follow."""

    def __init__(self, root: F64, cap: int) -> None:
        self.nodes = np.zeros((cap, 2))
        self.parent = np.full(cap, -1, dtype=np.int64)
        self.cost = np.zeros(cap)
        self.children: list[set[int]] = [set() for _ in range(cap)]
        self.nodes[0] = root
        self.n = 1

    def add(self, x: F64, parent: int, cost: float) -> int:
        """Add node ``x`` under ``parent`` at ``cost``; return its index."""
        k = self.n
        self.nodes[k], self.parent[k], self.cost[k] = x, parent, cost
        self.children[parent].add(k)
        self.n += 1
        return k

    def rewire(self, k: int, p: int, near: npt.NDArray[np.int64], d_near: F64) -> None:
        """Neighbours ``near`` (at distances ``d_near``) of the new node ``k`` (parent ``p``)
        reached more cheaply through it change parent; their subtrees' costs follow."""
        for q_raw, dq in zip(near.tolist(), d_near.tolist(), strict=True):
            q = int(q_raw)
            delta = float(self.cost[q]) - (float(self.cost[k]) + float(dq))
            if q != p and delta > 1e-9:
                self.children[int(self.parent[q])].discard(q)
                self.parent[q] = k
                self.children[k].add(q)
                stack: list[int] = [q]
                while stack:
                    u = stack.pop()
                    self.cost[u] -= delta
                    stack.extend(self.children[u])

    def chain(self, end: int) -> list[int]:
        """The node indices from the root to ``end``."""
        chain = [end]
        while self.parent[chain[-1]] >= 0:
            chain.append(int(self.parent[chain[-1]]))
        return chain[::-1]


def _sample(
    space: FreeSpace,
    goal: F64,
    region: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]],
    rng: np.random.Generator,
    cfg: RoadmapConfig,
) -> F64:
    """The goal with probability ``rrt_goal_bias``, else a uniform point of ``region``."""
    if rng.random() < cfg.rrt_goal_bias:
        return goal
    c = int(rng.integers(len(region[0])))
    across_x = rng.random()
    across_y = rng.random()
    return np.array(space.plan.points_of(region[0][c], region[1][c], (across_x, across_y)))


def _steer(tree: _Tree, space: FreeSpace, x_rand: F64, cfg: RoadmapConfig) -> F64 | None:
    """The point at most ``rrt_step`` from the tree's node nearest ``x_rand``, towards it;
    None if the straight step is not free."""
    nodes = tree.nodes[: tree.n]
    near_i = int(np.argmin(np.hypot(*(nodes - x_rand).T)))
    step = x_rand - nodes[near_i]
    length = float(np.hypot(*step))
    if length < 1e-9:
        return None
    x_new: F64 = nodes[near_i] + step * min(1.0, cfg.rrt_step / length)
    if not space.segments_ok(nodes[near_i][None], x_new[None])[0]:
        return None
    return x_new


def _extend(
    tree: _Tree, space: FreeSpace, x_rand: F64, gamma: float, cfg: RoadmapConfig
) -> int | None:
    """Steer towards ``x_rand``, choose the new node's cheapest parent among its free
    neighbours within ``r_n = min(gamma * sqrt(log n / n), 2 eta)`` (at least eta), add
    it and rewire; return its index, or None if nothing was added."""
    x_new = _steer(tree, space, x_rand, cfg)
    if x_new is None:
        return None
    n = tree.n
    r = min(gamma * math.sqrt(math.log(n + 1) / (n + 1)), cfg.rrt_step * 2)
    d_new = np.hypot(*(tree.nodes[:n] - x_new).T)
    near = np.flatnonzero(d_new <= max(r, cfg.rrt_step))
    free = space.segments_ok(tree.nodes[near], np.repeat(x_new[None], len(near), axis=0))
    near, d_near = near[free], d_new[near[free]]
    if len(near) == 0:
        return None
    through = tree.cost[near] + d_near
    p = int(near[int(np.argmin(through))])
    k = tree.add(x_new, p, float(through.min()))
    tree.rewire(k, p, near, d_near)
    return k


def rrt_star(
    space: FreeSpace,
    start: tuple[float, float],
    goal: tuple[float, float],
    region: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]],
    rng: np.random.Generator,
    cfg: RoadmapConfig,
) -> F64:
    """An optimal path from ``start`` to ``goal`` by RRT* (Shkurti 2013, sec. 3.2, Fig. 3),
    sampling the cells ``region`` (row, col arrays) with goal bias. A free straight segment
    is returned at once (it is the optimum). Raises :class:`ValueError` if no path is found."""
    s = np.array(start, dtype=np.float64)
    g = np.array(goal, dtype=np.float64)
    if space.segments_ok(s[None], g[None])[0]:
        return np.stack([s, g])
    tree = _Tree(s, cfg.rrt_iterations + 1)
    area = len(region[0]) * space.res**2
    gamma = 2.0 * math.sqrt(1.5 * area / math.pi)
    best_cost = math.inf
    for _ in range(cfg.rrt_iterations):
        k = _extend(tree, space, _sample(space, g, region, rng, cfg), gamma, cfg)
        if k is None:
            continue
        x_new = tree.nodes[k]
        d_goal = float(np.hypot(*(g - x_new)))
        if (
            d_goal <= cfg.rrt_step
            and tree.cost[k] + d_goal < best_cost
            and space.segments_ok(x_new[None], g[None])[0]
        ):
            best_cost = tree.cost[k] + d_goal
    if best_cost == math.inf:
        raise ValueError(f"RRT* found no path from {start} to {goal}")
    return _best_path(tree, space, g, cfg)


def _best_path(tree: _Tree, space: FreeSpace, goal: F64, cfg: RoadmapConfig) -> F64:
    """The cheapest path through a node within ``rrt_step`` of ``goal`` that links to it
    freely: the tree may have been rewired after the goal link was found."""
    nodes = tree.nodes[: tree.n]
    ends = np.flatnonzero(np.hypot(*(nodes - goal).T) <= cfg.rrt_step)
    total = tree.cost[ends] + np.hypot(*(nodes[ends] - goal).T)
    linkable = space.segments_ok(nodes[ends], np.repeat(goal[None], len(ends), axis=0))
    best = int(ends[linkable][int(np.argmin(total[linkable]))])
    return np.concatenate([nodes[tree.chain(best)], goal[None]])


def shortcut(space: FreeSpace, pts: F64) -> F64:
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


def chaikin(space: FreeSpace, pts: F64, passes: int) -> F64:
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
