"""A floor plan's outline for a viewer: its walls as straight segments and its rooms'
names at their centres, in the poses' (map) frame.

The outline goes into each rendered sequence's ``twin.json`` (key ``floorplan``), ``pack``
copies it into the log's metadata, and the Rerun map draws it under the trajectory. Walls are
the runs of at least two wall cells along a grid row or column, from centre to centre;
a room's name stands on its free cell nearest the room's centroid;
a plan turned into the path's dominant orientation (:mod:`streamplace.twin.plans.building`) is
turned back by ``rotation``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from streamplace.twin.plans.grid import FloorPlan


def _runs(line: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(first, last) index of each run of True of length >= 2."""
    padded = np.concatenate([[0], line.astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(padded))
    return [
        (int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= 2
    ]


def outline(plan: FloorPlan, rotation: float = 0.0) -> dict[str, object]:
    """``{"walls": [[x0, y0, x1, y1], ...], "rooms": [[label, x, y], ...]}``, metres in the
    map frame (the plan's frame turned by ``rotation`` radians), rounded to millimetres."""
    c, s = math.cos(rotation), math.sin(rotation)

    def to_map(x: float, y: float) -> tuple[float, float]:
        return round(c * x - s * y, 3), round(s * x + c * y, 3)

    walls: list[list[float]] = []
    for i, row in enumerate(plan.walls):
        for a, b in _runs(row):
            walls.append([*to_map(*plan.centre_of(i, a)), *to_map(*plan.centre_of(i, b))])
    for j, column in enumerate(plan.walls.T):
        for a, b in _runs(column):
            walls.append([*to_map(*plan.centre_of(a, j)), *to_map(*plan.centre_of(b, j))])
    rooms: list[list[object]] = []
    free = plan.free()
    for index, label in enumerate(plan.labels):
        rows, cols = np.nonzero(free & (plan.rooms == index))
        if rows.size == 0:
            continue
        x, y = plan.points_of(rows, cols)
        # the room's free cell nearest its centroid: inside the room, even an L-shaped one
        k = int(np.argmin((x - x.mean()) ** 2 + (y - y.mean()) ** 2))
        rooms.append([label, *to_map(float(x[k]), float(y[k]))])
    return {"walls": walls, "rooms": rooms}
