"""The twin's scene: per-room appearance and the furniture placed in each room.

"One lab, one look": COLD trains on one sequence and tests on another of
the same lab, so a room's textures, colours and furniture style are fixed by the lab and the
room label, through :func:`~streamplace.twin.textures.stable_seed`, never by the sequence or
the geometry. Rooms of one category in a lab (``2PO1``, ``2PO2``) share the category's style
and differ only by a small per-instance shift and by their posters, which is what makes
COLD's offices look alike (Ullah et al. 2007; thesis section 2.2 and figure 2.1).

Furniture (desks, monitors and chairs in offices, printers in printer areas, sinks and
cubicles in toilets, counters in kitchens, stairs in stairs areas, tables in conference
rooms ...) is a list of axis-aligned :class:`Box` records placed inside its room and never
on the robot's path (``keep_free``). Where it stands depends on the room's shape, which may
be rebuilt per sequence; what it is and how it looks does not.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.cold import CATEGORIES, PlaceLabel
from streamplace.twin import textures as tx
from streamplace.twin.plan import OUTSIDE, FloorPlan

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


class RoomLook(NamedTuple):
    """Texture indices that dress one room."""

    wall: int  #: plain wall
    wall_poster: int  #: the same wall with this room's poster or picture
    floor: int
    ceiling: int
    ceiling_lamp: int  #: ceiling panel holding a lamp


class Doorway(NamedTuple):
    """One doorway: its cells (flat indices into the plan grid) and whether a run may close it."""

    cells: npt.NDArray[np.int64]
    closable: bool  #: False when the robot's path (``keep_free``) crosses it


@dataclass(frozen=True)
class SceneConfig:
    """Knobs of the scene builder; defaults follow COLD's labs."""

    wall_height: float = 2.6  # metres, floor to ceiling, typical of COLD's office buildings
    path_margin: float = 0.25  # metres kept clear around keep_free cells (robot half-width)
    door_clearance: float = 0.7  # metres kept clear around doorways
    instance_shift: float = 0.03  # hue/value shift between rooms of one category (look-alike)
    poster_rate: float = 0.18  # fraction of wall metres that carry the room's poster
    attempts: int = 60  # placement tries per piece of furniture


@dataclass(frozen=True, eq=False)
class Scene:
    """A floor plan dressed with textures and furniture, ready for the renderer."""

    plan: FloorPlan
    keep_free: BoolGrid  #: (H, W) cells the robot passes; nothing is ever put there
    textures: tuple[tx.Texture, ...]
    looks: tuple[RoomLook, ...]  #: per room index
    boxes: tuple[Box, ...]
    doorways: tuple[Doorway, ...]
    window: int  #: texture of a window pane (exterior walls)
    frame: int  #: door frame texture
    door_leaf: int  #: closed door texture
    person: tuple[int, ...]  #: textures of people (run-to-run visitors)
    config: SceneConfig = field(default_factory=SceneConfig)


# --- room styles -----------------------------------------------------------------------------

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

RECIPES: dict[str, list[_Item]] = {
    "1PO": _OFFICE,
    "2PO": [(k, w, d, z0, z1, p, (n[0] * 2, n[1] * 2) if k in ("desk", "monitor", "chair")
             else n, m) for k, w, d, z0, z1, p, n, m in _OFFICE],
    "LO": [(k, w, d, z0, z1, p, (n[0] * 4, n[1] * 4) if k in ("desk", "monitor", "chair")
            else (n[0] + 1, n[1] + 1), m) for k, w, d, z0, z1, p, n, m in _OFFICE],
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

_FLOORS: dict[str, str] = {"TL": "tiles", "KT": "tiles", "ST": "concrete", "CR": "lino",
                           "LAB": "lino", "RL": "lino", "TR": "lino", "PA": "lino"}


def _category(label: str) -> str:
    try:
        return PlaceLabel.parse(label).category
    except ValueError:
        return "CR"


class _Style(NamedTuple):
    wall: tx.RGB
    floor: tx.RGB
    ceiling: tx.RGB
    wood: tx.RGB
    fabric: tx.RGB
    metal: tx.RGB
    accent: tx.RGB
    design: str


def _rank(lab: str, what: str, category: str) -> float:
    """The category's place in [0, 1] in a lab-wide random order of all categories: spreads
    one property (wall or floor brightness) evenly over the categories of a lab, so rooms of
    different categories differ in grey level, not only in hue."""
    order = np.random.default_rng(tx.stable_seed(lab, "rank", what)).permutation(len(CATEGORIES))
    names = sorted(CATEGORIES)
    k = names.index(category) if category in CATEGORIES else 0
    return float(order[k]) / (len(names) - 1)


def _category_style(lab: str, category: str) -> _Style:
    """Colours shared by every room of one category in one lab."""
    rng = np.random.default_rng(tx.stable_seed(lab, "category", category))
    hue = float(rng.random())
    return _Style(
        wall=tx.hsv(hue, 0.05 + 0.35 * float(rng.random()),
                    0.4 + 0.55 * _rank(lab, "wall", category)),
        floor=tx.hsv(float(rng.random()), 0.1 + 0.4 * float(rng.random()),
                     0.15 + 0.6 * _rank(lab, "floor", category)),
        ceiling=tx.hsv(hue, 0.03, 0.8 + 0.15 * float(rng.random())),
        wood=tx.hsv(0.05 + 0.06 * float(rng.random()), 0.3 + 0.4 * float(rng.random()),
                    0.35 + 0.5 * float(rng.random())),
        fabric=tx.hsv(float(rng.random()), 0.3 + 0.6 * float(rng.random()),
                      0.2 + 0.5 * float(rng.random())),
        metal=tx.hsv(float(rng.random()), 0.05 + 0.1 * float(rng.random()),
                     0.45 + 0.4 * float(rng.random())),
        accent=tx.hsv(float(rng.random()), 0.2 + 0.5 * float(rng.random()),
                      0.2 + 0.7 * (1.0 - _rank(lab, "wall", category))),
        design=_design(lab, category),
    )


def _design(lab: str, category: str) -> str:
    """The wall design of a category: toilets and kitchens are tiled; other categories get
    the designs in a lab-wide random order, so neighbouring categories differ."""
    if category in ("TL", "KT"):
        return "tiles"
    others = [d for d in tx.WALL_DESIGNS if d != "tiles"]
    return others[round(_rank(lab, "design", category) * 13) % len(others)]


def _shift(colour: tx.RGB, rng: np.random.Generator, amount: float) -> tx.RGB:
    """A small per-instance change of a colour: the same category, not the same room."""
    delta = amount * rng.standard_normal(3)
    return (
        float(np.clip(colour[0] + delta[0], 0, 1)),
        float(np.clip(colour[1] + delta[1], 0, 1)),
        float(np.clip(colour[2] + delta[2], 0, 1)),
    )


class _Library:
    """Collects textures and hands out their indices."""

    def __init__(self) -> None:
        self.items: list[tx.Texture] = []

    def add(self, texture: tx.Texture) -> int:
        self.items.append(texture)
        return len(self.items) - 1


def _room_textures(lab: str, label: str, lib: _Library,
                   config: SceneConfig) -> tuple[RoomLook, dict[str, int]]:
    """Textures of one room, fixed by (lab, label): walls, floor, ceiling and furniture."""
    category = _category(label)
    style = _category_style(lab, category)
    crng = np.random.default_rng(tx.stable_seed(lab, "category-texture", category))
    irng = np.random.default_rng(tx.stable_seed(lab, "room", label))
    wall_c = _shift(style.wall, irng, config.instance_shift)
    floor_c = _shift(style.floor, irng, config.instance_shift)
    design = style.design
    accent = _shift(style.accent, irng, config.instance_shift)
    wall = tx.wall(crng, wall_c, accent, design, config.wall_height)
    kind = _FLOORS.get(category, "carpet" if crng.random() < 0.6 else "planks")
    if kind == "tiles":
        floor = tx.tiles(crng, floor_c, int(crng.integers(3, 6)), (0.55, 0.55, 0.55))
    elif kind == "concrete":
        floor = tx.concrete(crng, floor_c)
    elif kind == "planks":
        floor = tx.planks(crng, floor_c)
    elif kind == "lino":
        floor = tx.concrete(crng, floor_c) * 0.5 + tx.tiles(crng, floor_c, 2, floor_c) * 0.5
    else:
        floor = tx.carpet(crng, floor_c)
    look = RoomLook(
        wall=lib.add(wall),
        wall_poster=lib.add(tx.poster(wall, tx.stable_seed(lab, "poster", label))),
        floor=lib.add(floor.astype(np.float32)),
        ceiling=lib.add(tx.ceiling_panels(crng, style.ceiling, lamp=False)),
        ceiling_lamp=lib.add(tx.ceiling_panels(crng, style.ceiling, lamp=True)),
    )
    wood = _shift(style.wood, irng, config.instance_shift)
    fabric = _shift(style.fabric, irng, 2 * config.instance_shift)
    metal = style.metal
    furniture = {
        "desk": lib.add(tx.planks(crng, wood, 3)),
        "chair": lib.add(tx.flat(fabric, crng, 0.08)),
        "monitor": lib.add(tx.screen(irng, tx.hsv(0.55 + 0.1 * float(irng.random()), 0.5, 0.8))),
        "shelf": lib.add(tx.books(irng)),
        "cabinet": lib.add(tx.flat(metal, crng)),
        "metal": lib.add(tx.flat(tx.hsv(0.1, 0.08, 0.8), crng, 0.05)),
        "white": lib.add(tx.flat((0.93, 0.93, 0.92), crng, 0.01)),
        "mirror": lib.add(tx.flat((0.75, 0.8, 0.85), crng, 0.1)),
        "green": lib.add(tx.carpet(crng, tx.hsv(0.3, 0.6, 0.35), 0.4)),
        "dark": lib.add(tx.flat((0.15, 0.15, 0.16), crng, 0.05)),
        "cork": lib.add(tx.poster(tx.concrete(crng, (0.6, 0.45, 0.3)),
                                  tx.stable_seed(lab, "notice", label))),
        "stone": lib.add(tx.concrete(crng, (0.6, 0.6, 0.58))),
    }
    return look, furniture


_KIND_TEXTURE = {
    "desk": "desk", "table": "desk", "bench": "desk", "counter": "desk", "upper": "desk",
    "chair": "chair", "monitor": "monitor", "equipment": "monitor", "shelf": "shelf",
    "cabinet": "cabinet", "printer": "metal", "copier": "metal", "box": "dark",
    "sink": "white", "fridge": "white", "whiteboard": "white", "mirror": "mirror",
    "cubicle": "cabinet", "plant": "green", "bin": "dark", "noticeboard": "cork",
    "stairs": "stone",
}


# --- placement -------------------------------------------------------------------------------

class _Placer:
    """Puts boxes into one plan's rooms without overlap, off the path and off doorways."""

    def __init__(self, plan: FloorPlan, keep_free: BoolGrid, config: SceneConfig) -> None:
        self.plan = plan
        self.res = plan.resolution
        solid = plan.walls | (plan.rooms == OUTSIDE)
        self.solid = solid
        blocked = solid | plan.doors
        self.occ = blocked | _dilate(keep_free, config.path_margin / self.res)
        self.occ |= _dilate(plan.doors, config.door_clearance / self.res)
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

    def wall_slot(self, room: int, width: float, depth: float,
                  rng: np.random.Generator) -> tuple[float, float, float, float] | None:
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

    def center_slot(self, room: int, width: float,
                    depth: float) -> tuple[float, float, float, float] | None:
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


def _place_room(placer: _Placer, room: int, label: str, lab: str,
                furniture: dict[str, int]) -> None:
    category = _category(label)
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
                    rect = _relative(placer, room, hosts[n % len(hosts)], width, depth,
                                     where.startswith("on:"), n // len(hosts))
            if rect is None:
                continue
            if kind == "stairs":
                _stairs(placer, room, rect, texture)
            else:
                box = Box(*rect, z0, z1, texture, room, kind, movable)
                placer.take(box, mark=not where.startswith("on:"))
                placed.setdefault(kind, []).append(box)


def _relative(placer: _Placer, room: int, host: Box, width: float, depth: float, on: bool,
              k: int) -> tuple[float, float, float, float] | None:
    """A footprint on top of ``host`` (against its back) or in front of it (a chair)."""
    hx, hy = (host.x0 + host.x1) / 2, (host.y0 + host.y1) / 2
    wide_x = (host.x1 - host.x0) >= (host.y1 - host.y0)
    # The host's back is the side nearest a wall: test which side has solid cells beyond it.
    p = placer.plan
    if wide_x:
        below = placer.cells(host.x0, host.y0 - 2 * p.resolution, host.x1, host.y0)
        back_low = below is not None and bool(placer.solid[below].any())
        sign = 1.0 if back_low else -1.0  # +1: front faces +y
        if on:
            yb = host.y0 if back_low else host.y1
            return (hx - width / 2, min(yb, yb + sign * depth), hx + width / 2,
                    max(yb, yb + sign * depth))
        off = [0.0, -0.45, 0.45][k % 3] * (host.x1 - host.x0)
        yf = (host.y1 if back_low else host.y0) + sign * 0.1
        rect = (hx + off - width / 2, min(yf, yf + sign * depth), hx + off + width / 2,
                max(yf, yf + sign * depth))
    else:
        left = placer.cells(host.x0 - 2 * p.resolution, host.y0, host.x0, host.y1)
        back_low = left is not None and bool(placer.solid[left].any())
        sign = 1.0 if back_low else -1.0
        if on:
            xb = host.x0 if back_low else host.x1
            return (min(xb, xb + sign * depth), hy - width / 2, max(xb, xb + sign * depth),
                    hy + width / 2)
        off = [0.0, -0.45, 0.45][k % 3] * (host.y1 - host.y0)
        xf = (host.x1 if back_low else host.x0) + sign * 0.1
        rect = (min(xf, xf + sign * depth), hy + off - width / 2, max(xf, xf + sign * depth),
                hy + off + width / 2)
    return rect if placer.fits(room, rect) else None


def _stairs(placer: _Placer, room: int, rect: tuple[float, float, float, float],
            texture: int) -> None:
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


def _doorways(plan: FloorPlan, keep_free: BoolGrid) -> tuple[Doorway, ...]:
    count, comp = cv2.connectedComponents(plan.doors.astype(np.uint8), connectivity=8)
    out: list[Doorway] = []
    flat_keep = keep_free.ravel()
    flat_comp = comp.ravel()
    for c in range(1, count):
        cells = np.flatnonzero(flat_comp == c).astype(np.int64)
        out.append(Doorway(cells, closable=not bool(flat_keep[cells].any())))
    return tuple(out)


def _lintels(plan: FloorPlan, doorways: tuple[Doorway, ...], frame: int,
             wall_height: float) -> list[Box]:
    """The wall above each doorway, from 2.05 m to the ceiling, as a box."""
    out = []
    w = plan.shape[1]
    for door in doorways:
        ii, jj = door.cells // w, door.cells % w
        x0, y0 = plan.points_of(ii.min(), jj.min(), (0, 0))
        x1, y1 = plan.points_of(ii.max(), jj.max(), (1, 1))
        out.append(Box(float(x0), float(y0), float(x1), float(y1),
                       2.05, wall_height, frame, OUTSIDE, "lintel", False))
    return out


def build_scene(plan: FloorPlan, *, keep_free: BoolGrid | None = None,
                config: SceneConfig | None = None) -> Scene:
    """Dress ``plan``: textures per room from (lab, label), furniture typical of each
    category, never on ``keep_free`` (the robot's path) nor in front of a doorway."""
    cfg = config or SceneConfig()
    keep = np.zeros(plan.shape, bool) if keep_free is None else np.asarray(keep_free, bool)
    if keep.shape != plan.shape:
        raise ValueError("keep_free must have the plan's shape")
    lib = _Library()
    looks: list[RoomLook] = []
    furniture: list[dict[str, int]] = []
    cache: dict[str, tuple[RoomLook, dict[str, int]]] = {}
    for label in plan.labels:
        if label not in cache:
            cache[label] = _room_textures(plan.lab, label, lib, cfg)
        looks.append(cache[label][0])
        furniture.append(cache[label][1])
    grng = np.random.default_rng(tx.stable_seed(plan.lab, "shared"))
    window = lib.add(tx.flat((0.85, 0.9, 0.97), grng, 0.05))
    frame = lib.add(tx.flat(tx.hsv(0.08, 0.35, 0.45), grng, 0.05))
    leaf = lib.add(tx.planks(grng, tx.hsv(0.07, 0.45, 0.55), 2))
    people = tuple(
        lib.add(_person(np.random.default_rng(tx.stable_seed(plan.lab, "person", k))))
        for k in range(4)
    )
    placer = _Placer(plan, keep, cfg)
    for room, label in enumerate(plan.labels):
        _place_room(placer, room, label, plan.lab, furniture[room])
    doorways = _doorways(plan, keep)
    boxes = placer.boxes + _lintels(plan, doorways, frame, cfg.wall_height)
    return Scene(plan, keep, tuple(lib.items), tuple(looks), tuple(boxes), doorways,
                 window, frame, leaf, people, cfg)


def _person(rng: np.random.Generator) -> tx.Texture:
    """A standing person seen front-on: head, shirt, trousers (top of texture is the head)."""
    n = tx.TEXTURE_SIZE
    tex = np.zeros((n, n, 3), np.float32)
    shirt = tx.hsv(float(rng.random()), 0.5 * float(rng.random()), 0.3 + 0.6 * float(rng.random()))
    trousers = tx.hsv(0.6, 0.3 * float(rng.random()), 0.1 + 0.3 * float(rng.random()))
    skin = tx.hsv(0.07, 0.3 + 0.3 * float(rng.random()), 0.4 + 0.5 * float(rng.random()))
    tex[: n // 8] = skin
    tex[n // 8 : n // 2] = shirt
    tex[n // 2 :] = trousers
    return tex


def plan_from_rects(lab: str, resolution: float,
                    rooms: list[tuple[str, float, float, float, float]],
                    doors: list[tuple[float, float, float, float]]) -> FloorPlan:
    """A FloorPlan from axis-aligned room rectangles ``(label, x0, y0, x1, y1)`` (metres) and
    doorway rectangles cut through the walls: walls one cell thick on every room's border.

    Handy for hand-made labs (tests, benchmarks); real and procedural labs come from
    :mod:`streamplace.twin` plan builders."""
    x_min = min(r[1] for r in rooms) - resolution
    y_min = min(r[2] for r in rooms) - resolution
    x_max = max(r[3] for r in rooms) + resolution
    y_max = max(r[4] for r in rooms) + resolution
    w = int(np.ceil((x_max - x_min) / resolution))
    h = int(np.ceil((y_max - y_min) / resolution))
    grid = np.full((h, w), OUTSIDE, np.int16)
    walls = np.zeros((h, w), bool)
    labels: list[str] = []
    for k, (label, x0, y0, x1, y1) in enumerate(rooms):
        i0, i1 = round((y0 - y_min) / resolution), round((y1 - y_min) / resolution)
        j0, j1 = round((x0 - x_min) / resolution), round((x1 - x_min) / resolution)
        grid[i0:i1, j0:j1] = k
        walls[i0:i1, [j0, j1 - 1]] = True
        walls[[i0, i1 - 1], j0:j1] = True
        labels.append(label)
    door = np.zeros((h, w), bool)
    for x0, y0, x1, y1 in doors:
        i0, i1 = round((y0 - y_min) / resolution), round((y1 - y_min) / resolution)
        j0, j1 = round((x0 - x_min) / resolution), round((x1 - x_min) / resolution)
        door[i0:i1, j0:j1] = True
    door &= walls
    walls &= ~door
    return FloorPlan(lab, resolution, x_min, y_min, grid, walls, door, tuple(labels))
