"""Rooms as rectilinear polygons around the path the robot drove.

COLD's buildings are office floors with straight, axis-aligned walls (Ullah et al. 2007,
figure 2 of "The COLD Database"). A room grown around its labelled poses follows the path
and comes out wavy. Here each room is instead a union of a few axis-aligned rectangles
that cover its poses: the bounding box of the poses, grown by the room's radius, is split
in two along the cut that leaves the least total area, for as long as the box is mostly
empty (a corridor that turns a corner becomes two boxes, an office one). Where the boxes
of two rooms overlap, a cell goes to the room whose poses are nearest, as in a Voronoi
partition restricted to the rooms that cover the cell.

The dominant orientation of a path (:func:`dominant_orientation`) is the direction the
robot mostly drove along, modulo 90 degrees; the plan builder turns the poses by it first,
so that the boxes line up with the building's corridors.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.twin.plans.grid import OUTSIDE

F64 = npt.NDArray[np.float64]


class CellBlock(NamedTuple):
    """An axis-aligned block of grid cells: rows ``i0..i1`` and columns ``j0..j1``,
    inclusive."""

    i0: int
    j0: int
    i1: int
    j1: int

    @property
    def cells(self) -> int:
        return (self.i1 - self.i0 + 1) * (self.j1 - self.j0 + 1)

    def window(self, shape: tuple[int, int]) -> tuple[slice, slice]:
        """The block as array slices, clipped to a grid of ``shape``."""
        h, w = shape
        return (
            slice(max(self.i0, 0), min(self.i1 + 1, h)),
            slice(max(self.j0, 0), min(self.j1 + 1, w)),
        )


def dominant_orientation(paths: Sequence[F64], max_step: float = 0.6) -> float:
    """The direction the ``paths`` (each (N, 2), in time order) mostly run along, in radians
    within (-pi/4, pi/4]: the length-weighted circular mean of their step directions taken
    four-fold (so that driving along x, against x, along y and against y all count as one
    orientation). Steps longer than ``max_step`` (gaps) and standing still are left out;
    0.0 when no step counts."""
    total = 0j
    for xy in paths:
        if len(xy) < 2:
            continue
        step = np.diff(xy, axis=0)
        length = np.hypot(step[:, 0], step[:, 1])
        ok = (length > 0.02) & (length <= max_step)
        angle = np.arctan2(step[ok, 1], step[ok, 0])
        total += complex(np.sum(length[ok] * np.exp(4j * angle)))
    if abs(total) < 1e-9:
        return 0.0
    return float(np.angle(total)) / 4.0


def cover(
    cells: npt.NDArray[np.int64],
    reach: npt.NDArray[np.bool_],
    growth: int,
    *,
    min_fill: float = 0.72,
    max_depth: int = 6,
    min_gain: float = 0.1,
) -> list[CellBlock]:
    """Blocks covering the grid ``cells`` ((N, 2) rows and columns), each the bounding block
    of a subset grown by ``growth`` cells. A block is cut in two while less than
    ``min_fill`` of it is in ``reach`` (the cells within ``growth`` of the points) and the
    cut saves at least ``min_gain`` of its area."""
    out: list[CellBlock] = []
    _cover(cells, reach, growth, min_fill, max_depth, min_gain, out)
    return out


def _block(cells: npt.NDArray[np.int64], growth: int) -> CellBlock:
    lo = cells.min(axis=0) - growth
    hi = cells.max(axis=0) + growth
    return CellBlock(int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1]))


def _cover(
    cells: npt.NDArray[np.int64],
    reach: npt.NDArray[np.bool_],
    growth: int,
    min_fill: float,
    depth: int,
    min_gain: float,
    out: list[CellBlock],
) -> None:
    block = _block(cells, growth)
    window = block.window((int(reach.shape[0]), int(reach.shape[1])))
    fill = float(reach[window].sum()) / block.cells
    cut = _best_cut(cells, growth) if depth > 0 and fill < min_fill else None
    if cut is None or cut[0] > (1.0 - min_gain) * block.cells:
        out.append(block)
        return
    _, axis, value = cut
    low = cells[:, axis] <= value
    for part in (cells[low], cells[~low]):
        _cover(part, reach, growth, min_fill, depth - 1, min_gain, out)


def _best_cut(cells: npt.NDArray[np.int64], growth: int) -> tuple[int, int, int] | None:
    """(cells of the two grown blocks together, axis, last row or column of the lower part)
    of the cheapest cut across rows or columns; None when the cells cannot be cut."""
    best: tuple[int, int, int] | None = None
    for axis in (0, 1):
        order = np.argsort(cells[:, axis], kind="stable")
        p = cells[order]
        coord = p[:, axis]
        gaps = np.flatnonzero(np.diff(coord) > 0)
        if gaps.size == 0:
            continue
        lo_fwd = np.minimum.accumulate(p, axis=0)
        hi_fwd = np.maximum.accumulate(p, axis=0)
        lo_back = np.minimum.accumulate(p[::-1], axis=0)[::-1]
        hi_back = np.maximum.accumulate(p[::-1], axis=0)[::-1]
        span_a = hi_fwd[gaps] - lo_fwd[gaps] + 2 * growth + 1
        span_b = hi_back[gaps + 1] - lo_back[gaps + 1] + 2 * growth + 1
        cost = span_a[:, 0] * span_a[:, 1] + span_b[:, 0] * span_b[:, 1]
        k = int(np.argmin(cost))
        if best is None or int(cost[k]) < best[0]:
            best = (int(cost[k]), axis, int(coord[gaps[k]]))
    return best


def rectilinear_rooms(
    cells: npt.NDArray[np.int64],
    pt_rooms: npt.NDArray[np.int64],
    shape: tuple[int, int],
    growth: npt.NDArray[np.int64],
) -> npt.NDArray[np.int16]:
    """(H, W) room index per cell of a grid of ``shape``, from the grid ``cells`` ((N, 2)
    rows and columns) of the path's points, of rooms ``pt_rooms``, and each room's growth
    in cells: each room the union of its :func:`cover` blocks; where blocks of two rooms
    overlap, a straight cut between their points (:func:`split_overlap`), or else the room
    with the nearest point (Chebyshev distance, ties to the lower index); OUTSIDE where no
    block reaches."""
    h, w = shape
    n_rooms = len(growth)
    best = np.full((h, w), np.inf, np.float32)
    rooms = np.full((h, w), OUTSIDE, np.int16)
    blocks: list[tuple[int, CellBlock]] = []
    for room in range(n_rooms):
        mine = pt_rooms == room
        if not mine.any():
            continue
        seeds = np.ones((h, w), np.uint8)
        seeds[cells[mine, 0], cells[mine, 1]] = 0
        dist = cv2.distanceTransform(seeds, cv2.DIST_C, 3)
        reach = dist <= growth[room]
        covered = np.zeros((h, w), np.bool_)
        for block in cover(cells[mine], reach, int(growth[room])):
            covered[block.window(shape)] = True
            blocks.append((room, block))
        nearer = covered & (dist < best)
        best[nearer] = dist[nearer]
        rooms[nearer] = room
    for k, (room_a, a) in enumerate(blocks):
        for room_b, b in blocks[k + 1 :]:
            if room_a != room_b:
                split_overlap(rooms, cells, pt_rooms, (room_a, a), (room_b, b))
    return rooms


def split_overlap(
    rooms: npt.NDArray[np.int16],
    cells: npt.NDArray[np.int64],
    pt_rooms: npt.NDArray[np.int64],
    first: tuple[int, CellBlock],
    second: tuple[int, CellBlock],
) -> None:
    """Where the blocks of two rooms overlap, put the boundary between the rooms on one
    straight grid line across the overlap's thinner side, midway between the two rooms'
    points in their blocks (in place). Left to the Voronoi partition where the points of
    the two rooms interleave along that side, or where a third room holds the cells."""
    (ra, a), (rb, b) = first, second
    i0, i1 = max(a.i0, b.i0), min(a.i1, b.i1)
    j0, j1 = max(a.j0, b.j0), min(a.j1, b.j1)
    if i0 > i1 or j0 > j1:
        return
    axis = 0 if (i1 - i0) <= (j1 - j0) else 1  # cut across rows (a horizontal line) or columns
    inside_a = _inside(cells, a) & (pt_rooms == ra)
    inside_b = _inside(cells, b) & (pt_rooms == rb)
    if not inside_a.any() or not inside_b.any():
        return
    ca, cb = cells[inside_a, axis], cells[inside_b, axis]
    if ca.max() < cb.min():
        low, high, low_room, high_room = int(ca.max()), int(cb.min()), ra, rb
    elif cb.max() < ca.min():
        low, high, low_room, high_room = int(cb.max()), int(ca.min()), rb, ra
    else:
        return
    cut = (low + high) // 2  # the last row (or column) of the lower room
    window = rooms[i0 : i1 + 1, j0 : j1 + 1]
    index = np.arange(i0, i1 + 1)[:, None] if axis == 0 else np.arange(j0, j1 + 1)[None, :]
    pair = (window == ra) | (window == rb)
    window[pair & (index <= cut)] = low_room
    window[pair & (index > cut)] = high_room


def _inside(cells: npt.NDArray[np.int64], box: CellBlock) -> npt.NDArray[np.bool_]:
    inside: npt.NDArray[np.bool_] = (
        (cells[:, 0] >= box.i0)
        & (cells[:, 0] <= box.i1)
        & (cells[:, 1] >= box.j0)
        & (cells[:, 1] <= box.j1)
    )
    return inside
