"""Floor plans grown from real COLD ``places.lst`` files.

The COLD label files hold the robot's localization pose in every image name, so the rooms
can be rebuilt around the path the robot really drove (Ullah et al. 2007, "The COLD
Database"): each room is a union of axis-aligned boxes around its labelled points, grown
by the room's radius (:mod:`streamplace.twin.plans.rectilinear`); where boxes of two rooms
overlap, a cell belongs to the room of its nearest labelled point (a discrete Voronoi
partition); walls stand where two rooms meet and around the outside, and a doorway opens
wherever the path crosses from one room into another. Near each doorway the boundary
between its two rooms is made one straight wall line across the direction the robot
crossed in (COLD's labels switch at the door), instead of the Voronoi partition's
45-degree steps. Lamps and windows come from :mod:`streamplace.twin.plans.fittings`. The path,
timestamps and labels themselves are not touched: the renderer draws them exactly as
recorded.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.cold import ColdFrame, open_sequence
from streamplace.errors import DatasetError
from streamplace.twin.plans.fittings import facades, room_lamps
from streamplace.twin.plans.grid import OUTSIDE, DoorSite, FloorPlan, Grid
from streamplace.twin.plans.rectilinear import rectilinear_rooms


def _default_growth() -> dict[str, float]:
    # Corridors grow 1.0 m either side of the path, so they come out about 2 m wide; stairs
    # areas and printer areas are open spaces beside the corridor; offices and the rest are
    # rooms of several metres that the robot only drives partly into.
    return {"CR": 1.0, "ST": 1.4, "PA": 1.4, "TL": 1.3}


@dataclass(frozen=True)
class FloorplanConfig:
    """How a floor plan is grown around a real trajectory."""

    resolution: float = 0.1  # metres per grid cell (the FloorPlan contract asks 0.05-0.1)
    growth: dict[str, float] = field(default_factory=_default_growth)  # radius by category, m
    default_growth: float = 1.6  # radius for categories not in ``growth``, m
    wall_cells: int = 1  # wall cells on each side of a room boundary (0.2 m between rooms)
    door_radius: float = 0.45  # half width of a doorway opened where the path crosses, m
    max_link: float = 0.6  # consecutive poses closer than this are joined by a line, m
    fragment_cells: int = 25  # detached bits of a room up to this size join their surroundings
    straight_width: float = 2.5  # the wall through a doorway is straight this far either side, m
    lamp_spacing: tuple[float, float] = (2.0, 2.0)  # ceiling lamps along, across a room, m


def plan_from_places(places: Path | str, config: FloorplanConfig | None = None) -> FloorPlan:
    """Build the floor plan of the sequence whose label file is ``places``.

    ``places`` is ``<lab>/seq<N>_<cond><K>/localization/places.lst``; the lab name comes
    from that path, as :func:`streamplace.cold.open_sequence` reads it.
    """
    places = Path(places)
    if places.name != "places.lst" or places.parent.name != "localization":
        raise DatasetError(
            f"{places}: expected a label file at <lab>/seq<N>_<cond><K>/localization/places.lst"
        )
    sequence = open_sequence(places.parent.parent)
    frames = list(sequence.frames())
    if not frames:
        raise DatasetError(f"{places}: label file has no frames")
    return plan_from_frames(sequence.info.lab, frames, config)


def plan_from_frames(
    lab: str, frames: Sequence[ColdFrame], config: FloorplanConfig | None = None
) -> FloorPlan:
    """Grow a :class:`FloorPlan` around the labelled poses of ``frames`` (in time order).

    Room indices follow the labels' order of first appearance. Every frame's own cell is
    free floor in the frame's room, unless a frame of another room shares the cell (a
    doorway crossing inside one cell): then the cell holds one of the two rooms.
    """
    if not frames:
        raise ValueError("plan_from_frames needs at least one frame")
    return plan_from_paths(lab, [frames], config)


def plan_from_paths(
    lab: str, paths: Sequence[Sequence[ColdFrame]], config: FloorplanConfig | None = None
) -> FloorPlan:
    """One :class:`FloorPlan` around several recorded paths of one building (each in time
    order, all in one pose frame), as :func:`plan_from_frames` builds it around one. A path
    is never joined to the next: the robot did not drive from the end of one sequence to
    the start of another. Room indices follow the labels' first appearance, path by path.
    """
    cfg = config if config is not None else FloorplanConfig()
    frames = [f for path in paths for f in path]
    if not frames:
        raise ValueError("plan_from_paths needs at least one frame")
    labels: dict[str, int] = {}
    for frame in frames:
        labels.setdefault(frame.label.text, len(labels))
    label_ids = np.array([labels[f.label.text] for f in frames], dtype=np.int64)
    xy = np.array([[f.pose.x, f.pose.y] for f in frames], dtype=np.float64)
    path_ids = np.repeat(np.arange(len(paths)), [len(p) for p in paths])
    categories = [text.split("-")[0].rstrip("0123456789") for text in labels]
    growth = np.array([cfg.growth.get(c, cfg.default_growth) for c in categories])

    res = cfg.resolution
    margin = float(growth.max()) + (cfg.wall_cells + 2) * res
    origin_x = math.floor((xy[:, 0].min() - margin) / res) * res
    origin_y = math.floor((xy[:, 1].min() - margin) / res) * res
    width = math.ceil((xy[:, 0].max() + margin - origin_x) / res) + 1
    height = math.ceil((xy[:, 1].max() + margin - origin_y) / res) + 1

    pts, pt_rooms = densify_path(
        xy, label_ids, step=res / 2, max_link=cfg.max_link, path_ids=path_ids
    )
    grid = Grid(origin_x, origin_y, res)
    rows, cols = grid.cells_of(pts)

    # Each room a union of axis-aligned boxes around its points; where boxes overlap, the
    # room of the nearest point (a Voronoi partition restricted to the covering rooms).
    growth_cells = np.round(growth / res).astype(np.int64)
    cells = np.stack([rows, cols], axis=1)
    rooms = rectilinear_rooms(cells, pt_rooms, (height, width), growth_cells)
    merge_fragments(rooms, cfg.fragment_cells)
    sites = door_sites(xy, label_ids, path_ids=path_ids)
    for door in sites:
        straighten(rooms, grid, door, pts, pt_rooms, float(growth.max()), cfg.straight_width)
    merge_fragments(rooms, cfg.fragment_cells)

    walls = room_walls(rooms, cfg.wall_cells)
    doors = np.zeros_like(walls)
    for (cx, cy), a, b in path_crossings(xy, label_ids, path_ids=path_ids):
        open_door(rooms, walls, doors, grid, (cx, cy), (a, b), cfg)
    # The recorded path must stay on free floor: where it still touches a wall (two rooms'
    # paths pass within a wall's width of each other), that wall cell becomes a doorway.
    on_path = np.zeros_like(walls)
    on_path[rows, cols] = True
    stray = on_path & walls
    walls &= ~stray
    doors |= stray
    return FloorPlan(
        lab=lab,
        resolution=res,
        origin_x=origin_x,
        origin_y=origin_y,
        rooms=rooms,
        walls=walls,
        doors=doors,
        labels=tuple(labels),
        lamps=room_lamps(rooms, walls, grid, cfg.lamp_spacing),
        windows=facades(rooms, walls, grid, list(labels), sites),
    )


def densify_path(
    xy: npt.NDArray[np.float64],
    label_ids: npt.NDArray[np.int64],
    *,
    step: float,
    max_link: float,
    path_ids: npt.NDArray[np.int64] | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """Points every ``step`` metres along the path, each with a room id.

    Consecutive poses closer than ``max_link`` are joined by a straight line; a segment
    between two rooms gives its first half to the earlier room and its second half to the
    later one, so the boundary between them falls midway, where the robot crossed. Poses
    of different ``path_ids`` (recorded paths) are never joined.
    """
    out_xy: list[npt.NDArray[np.float64]] = [xy]
    out_id: list[npt.NDArray[np.int64]] = [label_ids]
    seg = np.diff(xy, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    linked = (length > step) & (length <= max_link) & _same_path(path_ids, len(xy))
    for k in np.flatnonzero(linked):
        n = math.ceil(length[k] / step)
        t = np.arange(1, n) / n
        out_xy.append(xy[k] + t[:, None] * seg[k])
        out_id.append(np.where(t < 0.5, label_ids[k], label_ids[k + 1]))
    return np.concatenate(out_xy), np.concatenate(out_id)


def _same_path(path_ids: npt.NDArray[np.int64] | None, n: int) -> npt.NDArray[np.bool_]:
    """(n - 1,) True where pose k and pose k + 1 belong to one recorded path."""
    if path_ids is None:
        return np.ones(max(n - 1, 0), dtype=np.bool_)
    same: npt.NDArray[np.bool_] = path_ids[1:] == path_ids[:-1]
    return same


def door_sites(
    xy: npt.NDArray[np.float64],
    label_ids: npt.NDArray[np.int64],
    merge: float = 1.0,
    path_ids: npt.NDArray[np.int64] | None = None,
) -> list[DoorSite]:
    """Crossings between the same two rooms within ``merge`` metres are one doorway (also
    across recorded paths; a pose and the next pose of another path are no crossing)."""
    groups: list[tuple[list[npt.NDArray[np.float64]], tuple[float, float], tuple[int, int]]] = []
    n = len(xy)
    switch = (label_ids[1:] != label_ids[:-1]) & _same_path(path_ids, n)
    for k in np.flatnonzero(switch).tolist():
        a, b = int(label_ids[k]), int(label_ids[k + 1])
        mid = (xy[k] + xy[k + 1]) / 2
        step = xy[k + 1] - xy[k]
        if float(np.hypot(*step)) < 0.02:  # standing still at the switch: look around it
            step = xy[min(k + 3, n - 1)] - xy[max(k - 2, 0)]
        if abs(step[0]) >= abs(step[1]):
            axis = (math.copysign(1.0, float(step[0])), 0.0)
        else:
            axis = (0.0, math.copysign(1.0, float(step[1])))
        if a > b:  # orient every site from the lower room index to the higher
            a, b, axis = b, a, (-axis[0], -axis[1])
        for centres, _, pair in groups:
            if pair == (a, b) and float(np.hypot(*(np.mean(centres, axis=0) - mid))) <= merge:
                centres.append(mid)
                break
        else:
            groups.append(([mid], axis, (a, b)))
    out = []
    for centres, axis, pair in groups:
        c = np.mean(centres, axis=0)
        out.append(DoorSite((float(c[0]), float(c[1])), axis, pair))
    return out


def straighten(
    rooms: npt.NDArray[np.int16],
    grid: Grid,
    door: DoorSite,
    pts: npt.NDArray[np.float64],
    pt_rooms: npt.NDArray[np.int64],
    depth: float,
    width: float,
) -> None:
    """Make the boundary between the door's two rooms a straight wall line through the
    doorway, across the axis the robot crossed along, for ``width`` metres either side (in
    place). Buildings have straight walls; the Voronoi partition leaves 45-degree steps.
    Skipped where a labelled point would end up on the wrong side."""
    a, b = door.rooms
    (cx, cy), (ax, ay) = door.centre, door.axis
    h, w = rooms.shape
    reach_x = depth if ax else width
    reach_y = depth if ay else width
    res = grid.resolution
    j0 = max(math.floor((cx - reach_x - grid.origin_x) / res), 0)
    j1 = min(math.ceil((cx + reach_x - grid.origin_x) / res) + 1, w)
    i0 = max(math.floor((cy - reach_y - grid.origin_y) / res), 0)
    i1 = min(math.ceil((cy + reach_y - grid.origin_y) / res) + 1, h)
    if i0 >= i1 or j0 >= j1:
        return
    near = (
        (np.abs(pts[:, 0] - cx) <= reach_x)
        & (np.abs(pts[:, 1] - cy) <= reach_y)
        & ((pt_rooms == a) | (pt_rooms == b))
    )
    side = (pts[near, 0] - cx) * ax + (pts[near, 1] - cy) * ay
    wrong = (side > res) & (pt_rooms[near] == a) | (side < -res) & (pt_rooms[near] == b)
    if wrong.any():
        return
    win = rooms[i0:i1, j0:j1]
    jj, ii = np.meshgrid(np.arange(j0, j1), np.arange(i0, i1))
    px, py = grid.points_of(ii, jj)
    s = (px - cx) * ax + (py - cy) * ay
    t = (px - cx) * -ay + (py - cy) * ax
    # A cell changes room only within the other room's extent along the wall, so that no
    # sliver of one room runs along the other's wall beyond its end.
    new = win.copy()
    for room, other, mine in ((b, a, s > 0), (a, b, s <= 0)):
        own = (win == room) & mine
        if not own.any():
            continue
        lo, hi = float(t[own].min()), float(t[own].max())
        new[(win == other) & mine & (t >= lo) & (t <= hi)] = room
    win[...] = new


def merge_fragments(rooms: npt.NDArray[np.int16], max_cells: int) -> None:
    """Give detached pieces of a room (not its largest piece) of at most ``max_cells`` cells
    to the room (or the outside) that borders them most, in place. Ties of the discrete
    Voronoi partition leave such specks along room boundaries."""
    kernel = np.ones((3, 3), dtype=np.uint8)
    for room in range(int(rooms.max()) + 1):
        count, comp, stats, _ = cv2.connectedComponentsWithStats(
            (rooms == room).astype(np.uint8), connectivity=4
        )
        if count <= 2:
            continue
        largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        for k in range(1, count):
            if k == largest or stats[k, cv2.CC_STAT_AREA] > max_cells:
                continue
            piece = comp == k
            ring = (cv2.dilate(piece.astype(np.uint8), kernel) > 0) & ~piece
            values, counts = np.unique(rooms[ring], return_counts=True)
            rooms[piece] = values[int(np.argmax(counts))]


def path_crossings(
    xy: npt.NDArray[np.float64],
    label_ids: npt.NDArray[np.int64],
    path_ids: npt.NDArray[np.int64] | None = None,
) -> list[tuple[tuple[float, float], int, int]]:
    """Where the path goes from one room to another: (midpoint, from room, to room), deduplicated
    to one entry per 0.1 m cell and room pair."""
    seen: dict[tuple[int, int, int, int], tuple[tuple[float, float], int, int]] = {}
    switch = (label_ids[1:] != label_ids[:-1]) & _same_path(path_ids, len(xy))
    for k in np.flatnonzero(switch):
        mid = (xy[k] + xy[k + 1]) / 2
        a, b = int(label_ids[k]), int(label_ids[k + 1])
        key = (round(mid[0] * 10), round(mid[1] * 10), min(a, b), max(a, b))
        seen.setdefault(key, ((float(mid[0]), float(mid[1])), a, b))
    return list(seen.values())


def room_walls(rooms: npt.NDArray[np.int16], thickness: int) -> npt.NDArray[np.bool_]:
    """Wall cells: room cells within ``thickness`` cells (square neighbourhood) of a cell of
    another room or of the outside. Between two rooms the wall is ``2 * thickness`` cells."""
    kernel = np.ones((2 * thickness + 1, 2 * thickness + 1), dtype=np.uint8)
    padded = np.pad(rooms, thickness, constant_values=OUTSIDE)
    low = cv2.erode(padded, kernel, borderType=cv2.BORDER_REPLICATE)
    high = cv2.dilate(padded, kernel, borderType=cv2.BORDER_REPLICATE)
    sl = slice(thickness, -thickness) if thickness else slice(None)
    mixed = (low[sl, sl] != rooms) | (high[sl, sl] != rooms)
    return np.asarray(mixed & (rooms != OUTSIDE), dtype=np.bool_)


def open_door(
    rooms: npt.NDArray[np.int16],
    walls: npt.NDArray[np.bool_],
    doors: npt.NDArray[np.bool_],
    grid: Grid,
    centre: tuple[float, float],
    pair: tuple[int, int],
    cfg: FloorplanConfig,
) -> None:
    """Turn the wall cells between rooms ``pair`` within ``door_radius`` of ``centre`` into
    doorway cells (in place). Walls to the outside or to third rooms stay closed."""
    h, w = rooms.shape
    r_cells = math.ceil(cfg.door_radius / grid.resolution) + cfg.wall_cells + 1
    ci, cj = grid.cell_of(*centre)
    i0, i1 = max(ci - r_cells, 0), min(ci + r_cells + 1, h)
    j0, j1 = max(cj - r_cells, 0), min(cj + r_cells + 1, w)
    if i0 >= i1 or j0 >= j1:
        return
    win = rooms[i0:i1, j0:j1]
    kernel = np.ones((2 * cfg.wall_cells + 3, 2 * cfg.wall_cells + 3), dtype=np.uint8)
    near_a = cv2.dilate((win == pair[0]).astype(np.uint8), kernel) > 0
    near_b = cv2.dilate((win == pair[1]).astype(np.uint8), kernel) > 0
    ii, jj = np.mgrid[i0:i1, j0:j1]
    px, py = grid.points_of(ii, jj)
    disc = np.hypot(px - centre[0], py - centre[1]) <= cfg.door_radius
    hit = disc & near_a & near_b & walls[i0:i1, j0:j1] & ((win == pair[0]) | (win == pair[1]))
    walls[i0:i1, j0:j1] &= ~hit
    doors[i0:i1, j0:j1] |= hit


def frames_on_free(plan: FloorPlan, frames: Iterable[ColdFrame]) -> npt.NDArray[np.bool_]:
    """For each frame, whether its pose lies on a free cell of ``plan`` (a check for tests
    and callers that bring their own plan)."""
    free = plan.free()
    h, w = plan.shape
    out = []
    for frame in frames:
        i, j = plan.cell_of(frame.pose.x, frame.pose.y)
        out.append(0 <= i < h and 0 <= j < w and bool(free[i, j]))
    return np.array(out, dtype=np.bool_)
