"""The twin's scene: per-room appearance, and the furniture of :mod:`.furniture` placed.

"One lab, one look": COLD trains on one sequence and tests on another of
the same lab, so a room's textures, colours and furniture style are fixed by the lab and the
room label, through :func:`~streamplace.twin.scene.textures.stable_seed`, never by the sequence or
the geometry. Rooms of one category in a lab (``2PO1``, ``2PO2``) share the category's style
and differ only by a small per-instance shift and by their posters, which is what makes
COLD's offices look alike (Ullah et al. 2007; thesis section 2.2 and figure 2.1).

Furniture (:mod:`streamplace.twin.scene.furniture`) is a list of axis-aligned boxes placed inside
its room and never on the robot's path (``keep_free``). Where it stands depends on the
room's shape and the path; what it is and how it looks does not. One building per lab part
(:mod:`streamplace.twin.plans.building`) with one ``keep_free`` for all its paths gives every
sequence of the part the same scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.cold import CATEGORIES
from streamplace.twin.plans.grid import OUTSIDE, FloorPlan
from streamplace.twin.scene import textures as tx
from streamplace.twin.scene.furniture import Box, Placer, category_of, place_room

__all__ = ["Box", "Doorway", "RoomLook", "Scene", "SceneConfig", "build_scene", "plan_from_rects"]

BoolGrid = npt.NDArray[np.bool_]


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

_FLOORS: dict[str, str] = {
    "TL": "tiles",
    "KT": "tiles",
    "ST": "concrete",
    "CR": "lino",
    "LAB": "lino",
    "RL": "lino",
    "TR": "lino",
    "PA": "lino",
}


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
        wall=tx.hsv(
            hue, 0.05 + 0.35 * float(rng.random()), 0.4 + 0.55 * _rank(lab, "wall", category)
        ),
        floor=tx.hsv(
            float(rng.random()),
            0.1 + 0.4 * float(rng.random()),
            0.15 + 0.6 * _rank(lab, "floor", category),
        ),
        ceiling=tx.hsv(hue, 0.03, 0.8 + 0.15 * float(rng.random())),
        wood=tx.hsv(
            0.05 + 0.06 * float(rng.random()),
            0.3 + 0.4 * float(rng.random()),
            0.35 + 0.5 * float(rng.random()),
        ),
        fabric=tx.hsv(
            float(rng.random()), 0.3 + 0.6 * float(rng.random()), 0.2 + 0.5 * float(rng.random())
        ),
        metal=tx.hsv(
            float(rng.random()), 0.05 + 0.1 * float(rng.random()), 0.45 + 0.4 * float(rng.random())
        ),
        accent=tx.hsv(
            float(rng.random()),
            0.2 + 0.5 * float(rng.random()),
            0.2 + 0.7 * (1.0 - _rank(lab, "wall", category)),
        ),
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


def _room_textures(
    lab: str, label: str, lib: _Library, config: SceneConfig
) -> tuple[RoomLook, dict[str, int]]:
    """Textures of one room, fixed by (lab, label): walls, floor, ceiling and furniture."""
    category = category_of(label)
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
        "cork": lib.add(
            tx.poster(tx.concrete(crng, (0.6, 0.45, 0.3)), tx.stable_seed(lab, "notice", label))
        ),
        "stone": lib.add(tx.concrete(crng, (0.6, 0.6, 0.58))),
    }
    return look, furniture


def _doorways(plan: FloorPlan, keep_free: BoolGrid) -> tuple[Doorway, ...]:
    count, comp = cv2.connectedComponents(plan.doors.astype(np.uint8), connectivity=8)
    out: list[Doorway] = []
    flat_keep = keep_free.ravel()
    flat_comp = comp.ravel()
    for c in range(1, count):
        cells = np.flatnonzero(flat_comp == c).astype(np.int64)
        out.append(Doorway(cells, closable=not bool(flat_keep[cells].any())))
    return tuple(out)


def _lintels(
    plan: FloorPlan, doorways: tuple[Doorway, ...], frame: int, wall_height: float
) -> list[Box]:
    """The wall above each doorway, from 2.05 m to the ceiling, as a box."""
    out = []
    w = plan.shape[1]
    for door in doorways:
        ii, jj = door.cells // w, door.cells % w
        x0, y0 = plan.points_of(ii.min(), jj.min(), (0, 0))
        x1, y1 = plan.points_of(ii.max(), jj.max(), (1, 1))
        out.append(
            Box(
                float(x0),
                float(y0),
                float(x1),
                float(y1),
                2.05,
                wall_height,
                frame,
                OUTSIDE,
                "lintel",
                False,
            )
        )
    return out


def build_scene(
    plan: FloorPlan, *, keep_free: BoolGrid | None = None, config: SceneConfig | None = None
) -> Scene:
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
    placer = Placer(plan, keep, cfg.path_margin, cfg.door_clearance)
    for room, label in enumerate(plan.labels):
        place_room(placer, room, label, plan.lab, furniture[room])
    doorways = _doorways(plan, keep)
    boxes = placer.boxes + _lintels(plan, doorways, frame, cfg.wall_height)
    return Scene(
        plan,
        keep,
        tuple(lib.items),
        tuple(looks),
        tuple(boxes),
        doorways,
        window,
        frame,
        leaf,
        people,
        cfg,
    )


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


def plan_from_rects(
    lab: str,
    resolution: float,
    rooms: list[tuple[str, float, float, float, float]],
    doors: list[tuple[float, float, float, float]],
) -> FloorPlan:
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
