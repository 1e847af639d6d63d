"""Floor plans of the twin: a 2-D occupancy grid of rooms, walls and doorways.

This module holds the data contract shared by the plan builders (from a real
``places.lst`` or procedural, from a seed), the tour planner and the renderer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

#: Cell value of ``FloorPlan.rooms`` outside every room (solid, never visible).
OUTSIDE = -1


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

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding map point (x, y); may lie outside the grid."""
        return (
            int(np.floor((y - self.origin_y) / self.resolution)),
            int(np.floor((x - self.origin_x) / self.resolution)),
        )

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
