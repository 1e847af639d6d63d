"""The fittings of a floor grown from real label files: ceiling lamps and windows.

Office floors like COLD's light every room from its own ceiling panels, and their rooms
open onto an inner corridor and look out through windows on the far side (Ullah et al.
2007, figure 2; thesis figure 2.1: the night images are lit by the ceiling lamps). The
floor plan records both as grids (:attr:`FloorPlan.lamps`, :attr:`FloorPlan.windows`); the
renderer draws the lamp panels on the ceiling, lights the rooms from them at night, and
puts window panes in the facade walls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.twin.plans.grid import OUTSIDE, DoorSite, Grid


def facades(
    rooms: npt.NDArray[np.int16],
    walls: npt.NDArray[np.bool_],
    grid: Grid,
    labels: Sequence[str],
    doors: Sequence[DoorSite],
) -> npt.NDArray[np.bool_]:
    """Wall cells with windows: in each room that is not a corridor, the outer wall (facing
    the outside) on the side opposite its doors, as in an office floor whose rooms open onto
    an inner corridor and look out on the other side. A room without a door gets none."""
    h, w = rooms.shape
    out = np.zeros((h, w), np.bool_)
    outside = np.pad(rooms == OUTSIDE, 1, constant_values=True)
    for room, label in enumerate(labels):
        if label.startswith("CR"):
            continue
        centres = np.array([d.centre for d in doors if room in d.rooms])
        ii, jj = np.nonzero(rooms == room)
        if len(centres) == 0 or ii.size == 0:
            continue
        # from the room's middle toward its doors, in metres
        mid_x, mid_y = grid.points_of(float(ii.mean()), float(jj.mean()))
        dx = float(centres[:, 0].mean()) - float(mid_x)
        dy = float(centres[:, 1].mean()) - float(mid_y)
        if abs(dx) >= abs(dy):
            di, dj = 0, -1 if dx > 0 else 1
        else:
            di, dj = -1 if dy > 0 else 1, 0
        beyond = outside[1 + di : 1 + di + h, 1 + dj : 1 + dj + w]
        out |= walls & (rooms == room) & beyond
    return out


def room_lamps(
    rooms: npt.NDArray[np.int16],
    walls: npt.NDArray[np.bool_],
    grid: Grid,
    spacing: tuple[float, float],
) -> npt.NDArray[np.bool_]:
    """Ceiling lamp panels, room by room: 1 m squares (on whole metres, as the ceiling
    texture tiles) in a grid ``spacing`` apart (along, across) centred on each room's
    extent, the first spacing along the room's long side; a room too small for the grid
    gets one panel at its most open spot. Office buildings light every room from its own
    ceiling, which is what keeps COLD's rooms recognisable at night."""
    h, w = rooms.shape
    free = (rooms != OUTSIDE) & ~walls
    lamps = np.zeros((h, w), np.bool_)
    x_of, _ = grid.points_of(0, np.arange(w))
    _, y_of = grid.points_of(np.arange(h), 0)
    metre_x = np.floor(x_of).astype(np.int64)
    metre_y = np.floor(y_of).astype(np.int64)
    for room in range(int(rooms.max()) + 1):
        mine = free & (rooms == room)
        if not mine.any():
            continue
        ii, jj = np.nonzero(mine)
        x0, x1 = float(x_of[jj.min()]), float(x_of[jj.max()])
        y0, y1 = float(y_of[ii.min()]), float(y_of[ii.max()])
        along, across = spacing
        sx, sy = (along, across) if x1 - x0 >= y1 - y0 else (across, along)
        panels = np.zeros((h, w), np.bool_)
        for cx in _lamp_rows((x0 + x1) / 2, (x1 - x0) / 2, sx):
            for cy in _lamp_rows((y0 + y1) / 2, (y1 - y0) / 2, sy):
                on_x = metre_x == math.floor(cx)
                panels |= on_x[None, :] & (metre_y == math.floor(cy))[:, None]
        panels &= mine
        if not panels.any():
            dist = cv2.distanceTransform(mine.astype(np.uint8), cv2.DIST_L2, 3)
            i, j = np.unravel_index(int(np.argmax(dist)), dist.shape)
            panels = (metre_x == metre_x[j])[None, :] & (metre_y == metre_y[i])[:, None] & mine
        lamps |= panels
    return lamps


def _lamp_rows(centre: float, half: float, spacing: float) -> list[float]:
    """Lamp positions symmetric about ``centre``, ``spacing`` apart, at least 0.5 m inside
    ``centre +- half``."""
    n = max(int((2 * half - 1.0) // spacing) + 1, 1)
    return [centre + (k - (n - 1) / 2) * spacing for k in range(n)]
