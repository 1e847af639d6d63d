"""Floor plans of the twin: a 2-D occupancy grid of rooms, walls and doorways.

This module holds the data contract shared by the plan builders (from a real
``places.lst`` or procedural, from a seed), the tour planner and the renderer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

#: Cell value of ``FloorPlan.rooms`` outside every room (solid, never visible).
OUTSIDE = -1

#: How far into a cell a point lies: (across x, across y), each 0 (the low side) to 1.
Across = tuple[npt.ArrayLike, npt.ArrayLike]
#: A cell's centre.
CENTRE: Across = (0.5, 0.5)


class Grid(NamedTuple):
    """Where a grid lies in the map frame: row ``i``, column ``j`` covers the square with
    corner ``(origin_x + j * resolution, origin_y + i * resolution)``. The one home of the
    cell <-> metre conversion."""

    origin_x: float  #: map x of the corner of cell (0, 0)
    origin_y: float  #: map y of the corner of cell (0, 0)
    resolution: float  #: metres per cell

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding map point (x, y); may lie outside the grid."""
        return (
            int(np.floor((y - self.origin_y) / self.resolution)),
            int(np.floor((x - self.origin_x) / self.resolution)),
        )

    def cells_of(self, xy: F64) -> tuple[I64, I64]:
        """Rows and columns of the cells holding the points ``xy`` (..., 2)."""
        cols = np.floor((xy[..., 0] - self.origin_x) / self.resolution).astype(np.int64)
        rows = np.floor((xy[..., 1] - self.origin_y) / self.resolution).astype(np.int64)
        return rows, cols

    def points_of(
        self, rows: npt.ArrayLike, cols: npt.ArrayLike, at: Across = CENTRE
    ) -> tuple[F64, F64]:
        """Map (x, y) of the points a fraction ``at`` (across x, across y) into the cells
        ``rows``, ``cols``: by default their centres; (0, 0) is the low corner. The inverse
        of :meth:`cells_of`."""
        x = self.origin_x + (np.asarray(cols) + np.asarray(at[0])) * self.resolution
        y = self.origin_y + (np.asarray(rows) + np.asarray(at[1])) * self.resolution
        return np.asarray(x, np.float64), np.asarray(y, np.float64)

    def centre_of(self, i: int, j: int) -> tuple[float, float]:
        """Map (x, y) of the centre of cell (i, j): the inverse of :meth:`cell_of`."""
        x, y = self.points_of(i, j)
        return float(x), float(y)


class DoorSite(NamedTuple):
    """Where the path crosses between two rooms: the middle of the crossings, the axis the
    robot crossed along (a unit vector along x or y, pointing from ``rooms[0]`` to
    ``rooms[1]``)."""

    centre: tuple[float, float]
    axis: tuple[float, float]
    rooms: tuple[int, int]


@dataclass(frozen=True, eq=False)
class FloorPlan:
    """A lab's floor as a grid. Row ``i``, column ``j`` covers the square with corner
    ``(origin_x + j * resolution, origin_y + i * resolution)`` in the map frame (metres).

    A cell is in exactly one of three states: free floor of a room (``rooms >= 0`` and not a
    wall), a wall (``walls``), or outside (``rooms == OUTSIDE``, treated as solid). Door cells
    are free cells in a wall line, with ``doors`` set; they keep the room index of one side.
    """

    lab: str  #: lab name, e.g. "saarbruecken"; with the room label it fixes a room's look
    resolution: float  #: metres per cell
    origin_x: float  #: map x of the corner of cell (0, 0)
    origin_y: float  #: map y of the corner of cell (0, 0)
    rooms: npt.NDArray[np.int16]  #: (H, W) room index per cell, OUTSIDE where none
    walls: npt.NDArray[np.bool_]  #: (H, W) True where a wall stands
    doors: npt.NDArray[np.bool_]  #: (H, W) True on doorway cells (free, in a wall line)
    labels: tuple[str, ...]  #: room index -> COLD label, e.g. "2PO1-A"
    #: (H, W) True under a ceiling lamp panel; None: the renderer's regular lamp pattern
    lamps: npt.NDArray[np.bool_] | None = None
    #: (H, W) True on wall cells of an outer wall with windows; None: the renderer's rule
    #: (every wall between a room, not a corridor, and the outside)
    windows: npt.NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        shape = self.rooms.shape
        if self.walls.shape != shape or self.doors.shape != shape:
            raise ValueError("rooms, walls and doors must have one shape")
        for name in ("lamps", "windows"):
            grid = getattr(self, name)
            if grid is not None and grid.shape != shape:
                raise ValueError(f"{name} must have the shape of rooms")
        if self.resolution <= 0:
            raise ValueError("resolution must be positive")

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.rooms.shape[0]), int(self.rooms.shape[1]))

    @property
    def grid(self) -> Grid:
        """Where the plan's grid lies (cell <-> metre conversions)."""
        return Grid(self.origin_x, self.origin_y, self.resolution)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding map point (x, y); may lie outside the grid."""
        return self.grid.cell_of(x, y)

    def cells_of(self, xy: F64) -> tuple[I64, I64]:
        """Rows and columns of the cells holding the points ``xy`` (..., 2)."""
        return self.grid.cells_of(xy)

    def points_of(
        self, rows: npt.ArrayLike, cols: npt.ArrayLike, at: Across = CENTRE
    ) -> tuple[F64, F64]:
        """Map (x, y) a fraction ``at`` into cells (rows, cols): see :meth:`Grid.points_of`."""
        return self.grid.points_of(rows, cols, at)

    def centre_of(self, i: int, j: int) -> tuple[float, float]:
        """Map (x, y) of the centre of cell (i, j): the inverse of :meth:`cell_of`."""
        return self.grid.centre_of(i, j)

    def free(self) -> npt.NDArray[np.bool_]:
        """(H, W) True where the robot may stand: inside a room and not a wall."""
        free: npt.NDArray[np.bool_] = (self.rooms != OUTSIDE) & ~self.walls
        return free

    def room_at(self, x: float, y: float) -> int:
        """Room index at map point (x, y), OUTSIDE off the grid or outside every room."""
        i, j = self.cell_of(x, y)
        h, w = self.shape
        if not (0 <= i < h and 0 <= j < w):
            return OUTSIDE
        return int(self.rooms[i, j])


def keep_free_mask(plan: FloorPlan, xy: F64, radius: float) -> npt.NDArray[np.bool_]:
    """(H, W) True on cells within ``radius`` metres of any point of ``xy`` ((N, 2)): the
    floor a path needs, which the scene builder must leave clear of furniture."""
    mask = np.zeros(plan.shape, dtype=np.uint8)
    h, w = plan.shape
    i, j = plan.cells_of(xy)
    inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
    mask[i[inside], j[inside]] = 1
    r = max(math.ceil(radius / plan.resolution), 0)
    if r:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        return np.asarray(cv2.dilate(mask, kernel) > 0, dtype=np.bool_)
    return mask.astype(np.bool_)
