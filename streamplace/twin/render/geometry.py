"""What the twin's camera hands the shading, and the fixed facts both read.

- the surface classes of a pixel (``FLOOR`` ... ``FURNITURE``) and the materials of a wall
  cell (``PLAIN`` ... ``LEAF``);
- :class:`CameraConfig`: COLD's camera (Ullah et al. 2007: 640x480, 68.9 x 54.4 degrees);
- :class:`Geometry`: one view's per-pixel depth, room, surface, texel, cell and shading;
- :class:`BoxArrays`: a run's furniture boxes as arrays, for the camera's slab test;
- where window panes (:func:`window_open`) and lamp panels (:func:`lamp_cells`) fall on the
  *padded* grid (the plan's grid with a solid border of one cell, :func:`padded_centres`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from streamplace.twin.scene import textures as tx
from streamplace.twin.scene.build import Scene
from streamplace.twin.scene.furniture import Box

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

#: Surface classes of :attr:`Geometry.surface`.
FLOOR, CEILING, WALL, WINDOW, DOOR, FURNITURE = 0, 1, 2, 3, 4, 5

_TT = tx.TEXTURE_SIZE * tx.TEXTURE_SIZE
#: Wall-cell materials of :attr:`Camera.material`.
PLAIN, EXTERIOR, FRAME, LEAF = 0, 1, 2, 3


@dataclass(frozen=True)
class CameraConfig:
    """The camera; defaults follow COLD."""

    width: int = 640  # pixels, COLD std_cam
    height: int = 480  # pixels, COLD std_cam
    hfov_deg: float = 68.9  # horizontal field of view, COLD std_cam
    vfov_deg: float = 54.4  # vertical field of view, COLD std_cam
    camera_height: float = 1.0  # metres above the floor, about that of COLD's robots
    near: float = 0.05  # metres; nearer surfaces are clipped
    layers: int = 4  # furniture boxes drawn per column (nearest first)
    chunk: int = 48  # grid cells traversed per vectorized step of the wall caster
    exposure_s: float = 0.04  # shutter time for motion blur, seconds


class Geometry(NamedTuple):
    """Per-pixel geometry of one view; the same for every condition of one run."""

    depth: F32  #: (H, W) perpendicular depth in metres
    room: npt.NDArray[np.int16]  #: (H, W) room index of the surface seen (OUTSIDE: none)
    surface: npt.NDArray[np.uint8]  #: (H, W) FLOOR, CEILING, WALL, WINDOW, DOOR, FURNITURE
    texel: npt.NDArray[np.int32]  #: (H, W) index into the atlas
    cell: npt.NDArray[np.int32]  #: (H, W) padded plan cell the surface lies in
    shade: F32  #: (H, W) orientation shading of the surface


class BoxArrays(NamedTuple):
    """The boxes of a run as arrays, one entry per box, for the slab test."""

    x0: F64
    y0: F64
    x1: F64
    y1: F64
    z0: F64
    z1: F64
    texel: npt.NDArray[np.int32]  #: atlas offset of the box's texture
    room: npt.NDArray[np.int16]
    lintel: npt.NDArray[np.bool_]  #: a door lintel (drawn as a door)
    cx: F64  #: footprint centre
    cy: F64
    radius: F64  #: half the footprint's diagonal

    @property
    def size(self) -> int:
        return len(self.x0)

    @classmethod
    def of(cls, boxes: tuple[Box, ...]) -> BoxArrays:
        x0 = np.array([b.x0 for b in boxes], np.float64)
        y0 = np.array([b.y0 for b in boxes], np.float64)
        x1 = np.array([b.x1 for b in boxes], np.float64)
        y1 = np.array([b.y1 for b in boxes], np.float64)
        return cls(
            x0,
            y0,
            x1,
            y1,
            np.array([b.z0 for b in boxes], np.float64),
            np.array([b.z1 for b in boxes], np.float64),
            np.array([b.texture * _TT for b in boxes], np.int32),
            np.array([b.room for b in boxes], np.int16),
            np.array([b.kind == "lintel" for b in boxes], bool),
            (x0 + x1) / 2,
            (y0 + y1) / 2,
            np.hypot(x1 - x0, y1 - y0) / 2,
        )


def padded_centres(scene: Scene) -> tuple[F64, F64]:
    """Map x of the padded grid's columns and y of its rows, at the cells' centres."""
    plan = scene.plan
    h, w = plan.shape
    xc, _ = plan.points_of(0, np.arange(w + 2) - 1)
    _, yc = plan.points_of(np.arange(h + 2) - 1, 0)
    return xc, yc


def lamp_cells(scene: Scene, xc: F64, yc: F64) -> npt.NDArray[np.bool_]:
    """(H + 2, W + 2) lamp panels on the padded grid whose cell centres are ``xc``
    (columns) and ``yc`` (rows): the plan's own lamps, or else the regular pattern."""
    plan = scene.plan
    if plan.lamps is None:
        return lamp_pattern(xc[None, :], yc[:, None])
    out = np.zeros((len(yc), len(xc)), np.bool_)
    out[1:-1, 1:-1] = plan.lamps
    return out


def window_open(u: npt.NDArray[np.floating[Any]]) -> npt.NDArray[np.bool_]:
    """Window panes along an exterior wall: 1.0 m of glass in every 2.5 m."""
    m = np.mod(u, 2.5)
    out: npt.NDArray[np.bool_] = (m > 0.75) & (m < 1.75)
    return out


def lamp_pattern(
    x: npt.NDArray[np.floating[Any]], y: npt.NDArray[np.floating[Any]]
) -> npt.NDArray[np.bool_]:
    """Ceiling lamp panels: one square metre in every 3 m (x) by 2 m (y)."""
    out: npt.NDArray[np.bool_] = (np.floor(x).astype(np.int64) % 3 == 1) & (
        np.floor(y).astype(np.int64) % 2 == 0
    )
    return out
