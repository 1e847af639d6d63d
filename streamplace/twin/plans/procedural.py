"""Procedural COLD-like labs from a seed.

A lab is a corridor, straight or L-shaped, about 2 m wide, with rooms of COLD's categories
on both sides (Ullah et al. 2007, "The COLD Database", sec. 3: corridors, printer areas,
one- and two-person offices, large offices, toilets, kitchens, stairs areas, labs and
conference rooms). The counts (6 to 9 rooms including the corridor) and the room sizes
follow the three COLD labs; every lab holds two two-person offices (``2PO1``, ``2PO2``),
which look alike, as in Freiburg. Everything is drawn from ``numpy.random.default_rng(seed)``,
so one seed always gives one lab.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from streamplace.twin.plans.grid import OUTSIDE, FloorPlan
from streamplace.twin.plans.grown import room_walls

#: (category, width range along the corridor, depth range away from it), metres.
ROOM_SIZES: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "1PO": ((2.6, 3.4), (3.2, 4.4)),
    "2PO": ((3.4, 4.4), (4.0, 5.0)),
    "LO": ((5.0, 6.5), (4.5, 6.0)),
    "PA": ((2.4, 3.2), (2.2, 3.0)),
    "TL": ((2.2, 3.0), (3.0, 4.0)),
    "KT": ((3.0, 4.0), (3.0, 4.0)),
    "ST": ((3.0, 4.0), (4.0, 5.0)),
    "LAB": ((5.0, 6.5), (5.0, 6.0)),
    "CNR": ((4.5, 6.0), (4.5, 5.5)),
}
_Rect = tuple[float, float, float, float]  # x0, y0, x1, y1, metres

#: Rooms every procedural lab has (besides the corridor), then the optional ones.
MANDATORY: tuple[str, ...] = ("2PO", "2PO", "PA", "TL", "ST")
OPTIONAL: tuple[str, ...] = ("1PO", "LO", "KT", "LAB", "CNR")


@dataclass(frozen=True)
class ProceduralConfig:
    """Ranges a procedural lab is drawn from."""

    resolution: float = 0.1  # metres per grid cell
    min_rooms: int = 6  # rooms including the corridor (COLD labs have 5 to 9 labels)
    max_rooms: int = 9  # rooms including the corridor
    corridor_width: tuple[float, float] = (1.8, 2.4)  # metres, COLD corridors are about 2 m
    l_shape_probability: float = 0.5  # chance that the corridor turns a corner
    door_width: float = 1.0  # metres, an office door with its frame
    wall_cells: int = 1  # wall cells on each side of a room boundary
    part: str = "A"  # the part suffix of every label (COLD's "-A"/"-B")


@dataclass(frozen=True)
class _Arm:
    """A straight stretch of corridor: from ``start`` along unit axis ``axis`` ((1,0) or (0,1))."""

    start: tuple[float, float]
    axis: tuple[int, int]
    length: float


def lab_name(seed: int) -> str:
    """The name of the procedural lab of ``seed``, e.g. ``twin7``."""
    return f"twin{seed}"


def procedural_plan(seed: int, config: ProceduralConfig | None = None) -> FloorPlan:
    """The floor plan of procedural lab ``seed``. The corridor (label ``CR-<part>``) starts
    at the map origin and runs along +x; its first room index is 0."""
    cfg = config if config is not None else ProceduralConfig()
    if seed < 0:
        raise ValueError("seed must be non-negative")
    rng = np.random.default_rng([seed, 0x7717])
    drawn = _draw_rooms(rng, cfg)
    layout = _lay_out(drawn, rng, cfg)
    labels = (f"CR-{cfg.part}", *_labels(drawn.categories, cfg.part))
    return _rasterize(lab_name(seed), labels, layout, cfg)


class _Rooms(NamedTuple):
    """What a lab's rooms are, drawn before any is placed."""

    categories: list[str]  #: in the order they are placed along the corridor
    sizes: list[tuple[float, float]]  #: (width along the corridor, depth away from it), m
    corridor_width: float  #: m
    l_shape: bool  #: the corridor turns a corner


class _Layout(NamedTuple):
    """Rectangles (x0, y0, x1, y1) of a lab in map metres."""

    corridor: list[_Rect]  #: one per arm
    rooms: list[_Rect]  #: room index k + 1 is ``rooms[k]``
    doors: list[_Rect]  #: the door of each room, across its wall with the corridor


def _draw_rooms(rng: np.random.Generator, cfg: ProceduralConfig) -> _Rooms:
    """The number of rooms, their categories (the mandatory ones first), their order and
    sizes, the corridor's width and whether it turns."""
    n_rooms = int(rng.integers(cfg.min_rooms, cfg.max_rooms + 1)) - 1
    extra = [str(c) for c in rng.permutation(OPTIONAL)[: max(n_rooms - len(MANDATORY), 0)]]
    cats = list(MANDATORY)[:n_rooms] + extra
    order = [cats[int(k)] for k in rng.permutation(len(cats))]
    sizes = [
        (float(rng.uniform(*ROOM_SIZES[c][0])), float(rng.uniform(*ROOM_SIZES[c][1])))
        for c in order
    ]
    width = float(rng.uniform(*cfg.corridor_width))
    l_shape = bool(rng.random() < cfg.l_shape_probability)
    return _Rooms(order, sizes, width, l_shape)


def _lay_out(drawn: _Rooms, rng: np.random.Generator, cfg: ProceduralConfig) -> _Layout:
    """Rooms alternate sides and fill the arms in order; an L corridor turns left after the
    first arm, whose inner side then ends short of the corner. Each room's door is placed
    at random along its wall with the corridor; the arms are then lengthened to reach past
    their last rooms."""
    sizes, l_shape = drawn.sizes, drawn.l_shape
    half = drawn.corridor_width / 2
    total = sum(w for w, _ in sizes)
    if l_shape:
        len0 = total * 0.3 + 2.0
        arms = [_Arm((0.0, 0.0), (1, 0), len0), _Arm((len0, 0.0), (0, 1), total * 0.3 + 2.0)]
    else:
        arms = [_Arm((0.0, 0.0), (1, 0), total / 2 + 2.0)]
    rects: list[_Rect] = []
    door_rects: list[_Rect] = []
    # Fill positions per (arm, side); side +1 is the arm's left.
    fill: dict[tuple[int, int], float] = {(a, s): 1.0 for a in range(len(arms)) for s in (1, -1)}
    if l_shape:
        fill[(1, -1)] = half + 0.3  # clear of the first arm's corridor
        fill[(1, 1)] = half + 0.3 + max(d for _, d in sizes)  # clear of the first arm's rooms
    slots = [(a, s) for a in range(len(arms)) for s in (1, -1)]
    for category, (w, d) in zip(drawn.categories, sizes, strict=True):
        a, s = _pick_slot(slots, fill, arms, w, l_shape, half, rng)
        arm = arms[a]
        t0 = fill[(a, s)]
        fill[(a, s)] = t0 + w
        rects.append(_rect(arm, t0, t0 + w, s * half, s * (half + d)))
        dw = min(cfg.door_width, w - 0.8) if category != "PA" else w - 0.6
        c = t0 + w / 2 + float(rng.uniform(-1, 1)) * max((w - dw) / 2 - 0.4, 0.0)
        door_rects.append(_rect(arm, c - dw / 2, c + dw / 2, s * (half - 0.3), s * (half + 0.3)))
    lengths = [
        max(arm.length, max(fill[(a, 1)], fill[(a, -1)]) + 1.0) for a, arm in enumerate(arms)
    ]
    arms = [_Arm(arm.start, arm.axis, ln) for arm, ln in zip(arms, lengths, strict=True)]
    corridor = [_rect(arm, -half, arm.length + half, -half, half) for arm in arms]
    return _Layout(corridor, rects, door_rects)


def _rasterize(
    lab: str, labels: tuple[str, ...], layout: _Layout, cfg: ProceduralConfig
) -> FloorPlan:
    """The grid of ``layout`` (a margin of outside cells around it): rooms, the corridor
    where no room is, walls along their boundaries, doors opened in them."""
    res = cfg.resolution
    every = layout.corridor + layout.rooms
    pad = (cfg.wall_cells + 2) * res
    x_lo = math.floor((min(r[0] for r in every) - pad) / res) * res
    y_lo = math.floor((min(r[1] for r in every) - pad) / res) * res
    w_cells = math.ceil((max(r[2] for r in every) + pad - x_lo) / res)
    h_cells = math.ceil((max(r[3] for r in every) + pad - y_lo) / res)
    rooms = np.full((h_cells, w_cells), OUTSIDE, dtype=np.int16)
    xs = x_lo + (np.arange(w_cells, dtype=np.float64) + 0.5) * res
    ys = y_lo + (np.arange(h_cells, dtype=np.float64) + 0.5) * res
    for index, rect in enumerate(layout.rooms, start=1):
        rooms[_mask(xs, ys, rect)] = index
    for rect in layout.corridor:
        rooms[_mask(xs, ys, rect) & (rooms == OUTSIDE)] = 0
    walls = room_walls(rooms, cfg.wall_cells)
    doors = np.zeros_like(walls)
    for rect in layout.doors:
        opening = _mask(xs, ys, rect) & walls
        walls &= ~opening
        doors |= opening
    return FloorPlan(
        lab=lab,
        resolution=res,
        origin_x=x_lo,
        origin_y=y_lo,
        rooms=rooms,
        walls=walls,
        doors=doors,
        labels=labels,
    )


def _pick_slot(
    slots: list[tuple[int, int]],
    fill: dict[tuple[int, int], float],
    arms: list[_Arm],
    width: float,
    l_shape: bool,
    half: float,
    rng: np.random.Generator,
) -> tuple[int, int]:
    """The (arm, side) whose fill is shortest, ties broken at random; in an L lab the first
    arm's left side must end before the corner."""
    candidates = []
    for a, s in slots:
        if l_shape and a == 0 and s == 1 and fill[(a, s)] + width > arms[0].length - half - 0.2:
            continue
        candidates.append((fill[(a, s)] + 0.01 * float(rng.random()), a, s))
    _, a, s = min(candidates)
    return a, s


def _rect(arm: _Arm, t0: float, t1: float, n0: float, n1: float) -> _Rect:
    """Axis-aligned rectangle covering ``t0..t1`` along the arm and ``n0..n1`` to its left."""
    sx, sy = arm.start
    if arm.axis == (1, 0):
        xa, xb, ya, yb = sx + t0, sx + t1, sy + n0, sy + n1
    else:  # along +y, left is -x
        xa, xb, ya, yb = sx - n0, sx - n1, sy + t0, sy + t1
    return (min(xa, xb), min(ya, yb), max(xa, xb), max(ya, yb))


def _mask(
    xs: npt.NDArray[np.float64],
    ys: npt.NDArray[np.float64],
    rect: _Rect,
) -> npt.NDArray[np.bool_]:
    x0, y0, x1, y1 = rect
    inx = (xs >= x0) & (xs < x1)
    iny = (ys >= y0) & (ys < y1)
    return iny[:, None] & inx[None, :]


def _labels(categories: list[str], part: str) -> list[str]:
    """COLD labels: an instance number only where a category occurs more than once."""
    counts = {c: categories.count(c) for c in categories}
    seen: dict[str, int] = {}
    out = []
    for c in categories:
        seen[c] = seen.get(c, 0) + 1
        inst = str(seen[c]) if counts[c] > 1 else ""
        out.append(f"{c}{inst}-{part}")
    return out
