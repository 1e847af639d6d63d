"""Furniture: what stands in a room of each COLD category, and where it goes.

Desks, monitors and chairs in offices, printers in printer areas, sinks and cubicles in
toilets, counters in kitchens, stairs in stairs areas, tables in conference rooms (the
categories of Ullah et al. 2007; thesis figure 2.1 shows such rooms). Each piece is an
axis-aligned :class:`Box` placed inside its room, against a wall, at the room's most open
spot, or on or in front of another piece, never on the robot's path (``keep_free``) nor in
front of a doorway. What a room holds and how it looks is fixed by the lab and the room
label; where it stands follows the room's shape.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.cold import PlaceLabel
from streamplace.twin.plans.grid import OUTSIDE, FloorPlan
from streamplace.twin.scene import textures as tx

BoolGrid = npt.NDArray[np.bool_]


class Box(NamedTuple):
    """An axis-aligned piece of furniture: footprint in map metres, heights in metres."""

    x0: float
    y0: float
    x1: float
    y1: float
    z0: float  #: bottom above the floor (a sink or a wall cabinet floats)
    z1: float  #: top above the floor
    texture: int  #: index into :attr:`Scene.textures`, stretched over each face
    room: int  #: room index it stands in (OUTSIDE for door lintels)
    kind: str  #: "desk", "chair", "person", "lintel" ...
    movable: bool  #: moved a little between runs (chairs, bins, plants, small objects)


#: Furniture recipe entries: kind, width along the wall, depth, z0, z1, placement, count range,
#: movable. Placement is "wall", "center", "on:<kind>" or "front:<kind>".
_Item = tuple[str, float, float, float, float, str, tuple[int, int], bool]

_OFFICE: list[_Item] = [
    ("desk", 1.4, 0.75, 0.0, 0.74, "wall", (1, 1), False),
    ("monitor", 0.5, 0.18, 0.76, 1.14, "on:desk", (1, 1), False),
    ("chair", 0.5, 0.5, 0.0, 0.95, "front:desk", (1, 1), True),
    ("shelf", 0.9, 0.35, 0.0, 1.9, "wall", (1, 2), False),
    ("cabinet", 0.8, 0.45, 0.0, 1.1, "wall", (0, 1), False),
    ("bin", 0.3, 0.3, 0.0, 0.4, "wall", (0, 1), True),
]


def _offices(desks: int, more: int) -> list[_Item]:
    """The one-person office's recipe for a bigger office: ``desks`` times the desks,
    monitors and chairs, ``more`` more of everything else."""

    def count(kind: str, n: tuple[int, int]) -> tuple[int, int]:
        if kind in ("desk", "monitor", "chair"):
            return (n[0] * desks, n[1] * desks)
        return (n[0] + more, n[1] + more)

    return [(k, w, d, z0, z1, p, count(k, n), m) for k, w, d, z0, z1, p, n, m in _OFFICE]


RECIPES: dict[str, list[_Item]] = {
    "1PO": _OFFICE,
    "2PO": _offices(2, 0),
    "LO": _offices(4, 1),
    "PA": [
        ("copier", 1.0, 0.65, 0.0, 1.15, "wall", (1, 1), False),
        ("printer", 0.6, 0.5, 0.0, 1.0, "wall", (1, 2), False),
        ("cabinet", 0.8, 0.45, 0.0, 1.1, "wall", (1, 2), False),
        ("shelf", 0.9, 0.35, 0.0, 1.9, "wall", (0, 1), False),
        ("box", 0.4, 0.3, 0.0, 0.3, "wall", (0, 2), True),
    ],
    "TL": [
        ("sink", 0.55, 0.45, 0.78, 0.92, "wall", (1, 2), False),
        ("mirror", 0.6, 0.04, 1.2, 1.9, "on:sink", (1, 2), False),
        ("cubicle", 0.05, 1.3, 0.1, 2.0, "wall", (2, 3), False),
        ("bin", 0.3, 0.3, 0.0, 0.4, "wall", (0, 1), True),
    ],
    "KT": [
        ("counter", 2.4, 0.6, 0.0, 0.9, "wall", (1, 1), False),
        ("upper", 1.6, 0.35, 1.45, 2.15, "on:counter", (1, 1), False),
        ("fridge", 0.6, 0.65, 0.0, 1.8, "wall", (1, 1), False),
        ("table", 1.2, 0.8, 0.0, 0.74, "center", (0, 1), False),
        ("chair", 0.45, 0.45, 0.0, 0.9, "front:table", (0, 2), True),
    ],
    "ST": [
        ("stairs", 2.4, 1.2, 0.0, 1.4, "wall", (1, 1), False),
        ("plant", 0.4, 0.4, 0.0, 1.2, "wall", (0, 1), True),
    ],
    "CNR": [
        ("table", 3.0, 1.2, 0.0, 0.74, "center", (1, 1), False),
        ("chair", 0.5, 0.5, 0.0, 0.95, "front:table", (3, 6), True),
        ("whiteboard", 1.8, 0.04, 0.9, 2.0, "wall", (1, 1), False),
    ],
    "MR": [
        ("table", 2.0, 1.0, 0.0, 0.74, "center", (1, 1), False),
        ("chair", 0.5, 0.5, 0.0, 0.95, "front:table", (2, 4), True),
    ],
    "LAB": [
        ("bench", 2.0, 0.8, 0.0, 0.9, "wall", (2, 3), False),
        ("equipment", 0.5, 0.4, 0.9, 1.3, "on:bench", (2, 3), True),
        ("shelf", 0.9, 0.35, 0.0, 1.9, "wall", (1, 2), False),
        ("chair", 0.5, 0.5, 0.0, 0.95, "front:bench", (1, 2), True),
    ],
    "BO": [("shelf", 0.9, 0.35, 0.0, 1.9, "wall", (4, 6), False)],
    "CR": [
        ("noticeboard", 1.2, 0.03, 1.0, 1.8, "wall", (1, 2), False),
        ("cabinet", 0.8, 0.45, 0.0, 1.1, "wall", (0, 1), False),
        ("plant", 0.4, 0.4, 0.0, 1.2, "wall", (0, 2), True),
        ("bin", 0.3, 0.3, 0.0, 0.4, "wall", (0, 1), True),
    ],
}
RECIPES["TR"] = RECIPES["LAB"]
RECIPES["RL"] = RECIPES["LAB"]


def category_of(label: str) -> str:
    try:
        return PlaceLabel.parse(label).category
    except ValueError:
        return "CR"


_KIND_TEXTURE = {
    "desk": "desk",
    "table": "desk",
    "bench": "desk",
    "counter": "desk",
    "upper": "desk",
    "chair": "chair",
    "monitor": "monitor",
    "equipment": "monitor",
    "shelf": "shelf",
    "cabinet": "cabinet",
    "printer": "metal",
    "copier": "metal",
    "box": "dark",
    "sink": "white",
    "fridge": "white",
    "whiteboard": "white",
    "mirror": "mirror",
    "cubicle": "cabinet",
    "plant": "green",
    "bin": "dark",
    "noticeboard": "cork",
    "stairs": "stone",
}


class Placer:
    """Puts boxes into one plan's rooms without overlap, off the path and off doorways."""

    def __init__(
        self, plan: FloorPlan, keep_free: BoolGrid, path_margin: float, door_clearance: float
    ) -> None:
        self.plan = plan
        self.res = plan.resolution
        solid = plan.walls | (plan.rooms == OUTSIDE)
        self.solid = solid
        blocked = solid | plan.doors
        self.occ = blocked | _dilate(keep_free, path_margin / self.res)
        self.occ |= _dilate(plan.doors, door_clearance / self.res)
        self.boxes: list[Box] = []

    def cells(self, x0: float, y0: float, x1: float, y1: float) -> tuple[slice, slice] | None:
        p = self.plan
        i0 = int(np.floor((y0 - p.origin_y) / self.res + 1e-6))
        i1 = int(np.ceil((y1 - p.origin_y) / self.res - 1e-6))
        j0 = int(np.floor((x0 - p.origin_x) / self.res + 1e-6))
        j1 = int(np.ceil((x1 - p.origin_x) / self.res - 1e-6))
        h, w = p.shape
        if i0 < 0 or j0 < 0 or i1 > h or j1 > w or i1 <= i0 or j1 <= j0:
            return None
        return slice(i0, i1), slice(j0, j1)

    def fits(self, room: int, rect: tuple[float, float, float, float]) -> bool:
        region = self.cells(*rect)
        if region is None:
            return False
        return bool(np.all(self.plan.rooms[region] == room) and not self.occ[region].any())

    def take(self, box: Box, mark: bool = True) -> None:
        self.boxes.append(box)
        region = self.cells(box.x0, box.y0, box.x1, box.y1)
        if mark and region is not None:
            self.occ[region] = True

    def wall_slot(
        self, room: int, width: float, depth: float, rng: np.random.Generator
    ) -> tuple[float, float, float, float] | None:
        """A footprint with its back against a wall of ``room``; None if none fits."""
        p = self.plan
        free = (p.rooms == room) & ~self.solid
        cand: list[tuple[npt.NDArray[np.intp], npt.NDArray[np.intp], int]] = []
        for d, (di, dj) in enumerate(((0, 1), (0, -1), (1, 0), (-1, 0))):
            nb = np.roll(self.solid, (-di, -dj), axis=(0, 1))
            ii, jj = np.nonzero(free & nb & ~self.occ)
            cand.extend((ii[k : k + 1], jj[k : k + 1], d) for k in range(len(ii)))
        if not cand:
            return None
        order = rng.permutation(len(cand))[:200]
        gap = 0.02
        for k in order:
            ia, ja, d = cand[int(k)]
            i, j = int(ia[0]), int(ja[0])
            cx, cy = p.centre_of(i, j)
            x_lo, y_lo = (float(v) for v in p.points_of(i, j, (0, 0)))
            x_hi, y_hi = (float(v) for v in p.points_of(i, j, (1, 1)))
            if d == 0:
                xf = x_hi - gap
                rect = (xf - depth, cy - width / 2, xf, cy + width / 2)
            elif d == 1:
                xf = x_lo + gap
                rect = (xf, cy - width / 2, xf + depth, cy + width / 2)
            elif d == 2:
                yf = y_hi - gap
                rect = (cx - width / 2, yf - depth, cx + width / 2, yf)
            else:
                yf = y_lo + gap
                rect = (cx - width / 2, yf, cx + width / 2, yf + depth)
            if self.fits(room, rect):
                return rect
        return None

    def center_slot(
        self, room: int, width: float, depth: float
    ) -> tuple[float, float, float, float] | None:
        """A footprint at the most open spot of ``room``, its long side along the room's."""
        p = self.plan
        mask = ((p.rooms == room) & ~self.occ).astype(np.uint8)
        if not mask.any():
            return None
        dist = cv2.distanceTransform(mask, cv2.DIST_L2, 5)
        i, j = np.unravel_index(int(np.argmax(dist)), dist.shape)
        ii, jj = np.nonzero(p.rooms == room)
        along_x = (jj.max() - jj.min()) >= (ii.max() - ii.min())
        cx, cy = p.centre_of(int(i), int(j))
        hw, hd = (width / 2, depth / 2) if along_x else (depth / 2, width / 2)
        rect = (cx - hw, cy - hd, cx + hw, cy + hd)
        return rect if self.fits(room, rect) else None


def _dilate(mask: BoolGrid, radius_cells: float) -> BoolGrid:
    r = int(np.ceil(radius_cells))
    if r <= 0 or not mask.any():
        return mask.copy()
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return cv2.dilate(mask.astype(np.uint8), kernel).astype(bool)


def place_room(placer: Placer, room: int, label: str, lab: str, furniture: dict[str, int]) -> None:
    category = category_of(label)
    rng = np.random.default_rng(tx.stable_seed(lab, "furniture", label))
    placed: dict[str, list[Box]] = {}
    for kind, width, depth, z0, z1, where, (lo, hi), movable in RECIPES.get(category, []):
        count = int(rng.integers(lo, hi + 1))
        texture = furniture[_KIND_TEXTURE[kind]]
        for n in range(count):
            rect: tuple[float, float, float, float] | None = None
            if where == "wall":
                rect = placer.wall_slot(room, width, depth, rng)
            elif where == "center":
                rect = placer.center_slot(room, width, depth)
            elif where.startswith(("on:", "front:")):
                hosts = placed.get(where.split(":")[1], [])
                if hosts:
                    rect = _relative(
                        placer,
                        room,
                        hosts[n % len(hosts)],
                        width,
                        depth,
                        where.startswith("on:"),
                        n // len(hosts),
                    )
            if rect is None:
                continue
            if kind == "stairs":
                _stairs(placer, room, rect, texture)
            else:
                box = Box(*rect, z0, z1, texture, room, kind, movable)
                placer.take(box, mark=not where.startswith("on:"))
                placed.setdefault(kind, []).append(box)


def _relative(
    placer: Placer, room: int, host: Box, width: float, depth: float, on: bool, k: int
) -> tuple[float, float, float, float] | None:
    """A footprint on top of ``host`` (against its back) or in front of it (a chair)."""
    # Axis a runs along the host's long side, b across it (x and y, or y and x).
    wide_x = (host.x1 - host.x0) >= (host.y1 - host.y0)
    a0, b0, a1, b1 = (
        (host.x0, host.y0, host.x1, host.y1) if wide_x else (host.y0, host.x0, host.y1, host.x1)
    )

    def rect(ra0: float, rb0: float, ra1: float, rb1: float) -> tuple[float, float, float, float]:
        return (ra0, rb0, ra1, rb1) if wide_x else (rb0, ra0, rb1, ra1)

    # The host's back is the side nearest a wall: test which side has solid cells beyond it.
    beyond = placer.cells(*rect(a0, b0 - 2 * placer.plan.resolution, a1, b0))
    back_low = beyond is not None and bool(placer.solid[beyond].any())
    sign = 1.0 if back_low else -1.0  # +1: the front faces +b
    mid = (a0 + a1) / 2
    if on:
        back = b0 if back_low else b1
        return rect(
            mid - width / 2,
            min(back, back + sign * depth),
            mid + width / 2,
            max(back, back + sign * depth),
        )
    off = [0.0, -0.45, 0.45][k % 3] * (a1 - a0)
    front = (b1 if back_low else b0) + sign * 0.1
    spot = rect(
        mid + off - width / 2,
        min(front, front + sign * depth),
        mid + off + width / 2,
        max(front, front + sign * depth),
    )
    return spot if placer.fits(room, spot) else None


def _stairs(
    placer: Placer, room: int, rect: tuple[float, float, float, float], texture: int
) -> None:
    """A flight of eight steps, 0.17 m each, rising along the footprint's long side."""
    x0, y0, x1, y1 = rect
    steps = 8
    along_x = (x1 - x0) >= (y1 - y0)
    for k in range(steps):
        a, b = k / steps, (k + 1) / steps
        if along_x:
            r = (x0 + a * (x1 - x0), y0, x0 + b * (x1 - x0), y1)
        else:
            r = (x0, y0 + a * (y1 - y0), x1, y0 + b * (y1 - y0))
        placer.take(Box(*r, 0.0, 0.17 * (k + 1), texture, room, "stairs", False))
