"""The twin's camera: a pinhole camera at robot height, ray cast through a :class:`Scene`.

Per image column an exact grid traversal finds the first wall (Amanatides and Woo 1987, "A
fast voxel traversal algorithm"), vectorized over the columns; floor and ceiling come from
inverse projection of each row onto their planes; furniture boxes are slab-tested per
column (Kay and Kajiya 1986) and the nearest few are drawn far to near as row spans
(:mod:`.boxes`). Every pixel ends as a texel of one atlas and a cell of the *padded* grid
(the plan's grid with a solid border of one cell, so that every ray stops: padded cell (i,
j) is plan cell (i - 1, j - 1), and positions on it are in cells, metres / resolution plus
one), in a :class:`~.geometry.Geometry` that :mod:`.shading` lights. The camera's settings (COLD's
640x480 camera, 68.9 x 54.4 degrees, at about 1 m: Ullah et al. 2007) and the surface
classes are in :mod:`.geometry`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.cold import Pose
from streamplace.twin.plans.grid import OUTSIDE, FloorPlan
from streamplace.twin.render.boxes import BoxPainter, PaddedGrid, Rays
from streamplace.twin.render.geometry import (
    CEILING,
    DOOR,
    EXTERIOR,
    FLOOR,
    FRAME,
    LEAF,
    PLAIN,
    WALL,
    WINDOW,
    BoxArrays,
    CameraConfig,
    Geometry,
    lamp_cells,
    padded_centres,
    window_open,
)
from streamplace.twin.scene import textures as tx
from streamplace.twin.scene.build import Scene
from streamplace.twin.scene.variation import RunChanges

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

_T = tx.TEXTURE_SIZE
_TT = _T * _T
_MASK = _T - 1


class _WallColumns(NamedTuple):
    """What the wall caster found in each image column."""

    z: F32  #: perpendicular depth of the wall, m
    offset: npt.NDArray[np.int32]  #: atlas offset of the wall texture plus the texel column
    window_offset: npt.NDArray[np.int32]  #: the same for window glass
    window: npt.NDArray[np.bool_]  #: the column sees a window pane (exterior wall)
    surface: npt.NDArray[np.uint8]  #: WALL or DOOR
    cell: npt.NDArray[np.int32]  #: padded cell in front of the wall (its room's side)
    room: npt.NDArray[np.int16]  #: room index of that cell
    shade: F32  #: orientation shading


class _WallCells(NamedTuple):
    """The padded grid's cells as the wall caster reads them, flattened."""

    solid: npt.NDArray[np.bool_]  #: the cell stops a ray
    material: npt.NDArray[np.int8]  #: PLAIN, EXTERIOR, FRAME or LEAF
    room: npt.NDArray[np.int16]  #: room per cell, n_rooms outside every room
    room_id: npt.NDArray[np.int16]  #: the same, OUTSIDE outside every room


class _Texels(NamedTuple):
    """Atlas offsets of the surfaces: per room (the last entry: the void), per padded cell
    (floor and ceiling), and the scene-wide ones."""

    wall: npt.NDArray[np.int32]  #: per room
    poster: npt.NDArray[np.int32]  #: per room
    floor: npt.NDArray[np.int32]  #: per padded cell
    ceiling: npt.NDArray[np.int32]  #: per padded cell, lamp panels where there are lamps
    frame: int
    leaf: int
    window: int


class _Rows(NamedTuple):
    """What each image row sees of the floor or ceiling plane (ceiling above the horizon)."""

    first_floor: int  #: the first row below the horizon
    depth: F32  #: (H,) depth of the plane at the row
    surface: npt.NDArray[np.uint8]  #: (H, 1) CEILING or FLOOR
    shade: F32  #: (H, 1) orientation shading of the plane


def _padded(
    inner: npt.NDArray[np.generic], border: int, dtype: type[np.generic]
) -> npt.NDArray[Any]:
    """``inner`` (H, W) inside a border of one cell of value ``border``."""
    out = np.full((inner.shape[0] + 2, inner.shape[1] + 2), border, dtype)
    out[1:-1, 1:-1] = inner
    return out


def _exterior(plan: FloorPlan, solid: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """Padded cells of the facades: the plan's window walls, or else the solid cells near
    both the outside and a room that is not a corridor (COLD's corridors are mostly
    windowless)."""
    if plan.windows is not None:
        facade: npt.NDArray[np.bool_] = solid & _padded(plan.windows, 0, np.bool_)
        return facade
    outside = _padded(plan.rooms == OUTSIDE, 1, np.bool_)
    near_out = cv2.dilate(outside.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    lit_rooms = [k for k, lb in enumerate(plan.labels) if not lb.startswith("CR")]
    roomy = _padded(np.isin(plan.rooms, lit_rooms) & ~plan.walls, 0, np.uint8)
    near_room = cv2.dilate(roomy, np.ones((3, 3), np.uint8)).astype(bool)
    near: npt.NDArray[np.bool_] = solid & near_out & near_room
    return near


def _wall_cells(plan: FloorPlan, changes: RunChanges) -> _WallCells:
    """Solid cells (a solid border of one cell stops every ray), their materials (door
    frames around doorways, leaves in the doors ``changes`` closes) and rooms."""
    w = plan.shape[1]
    solid = _padded(plan.walls | (plan.rooms == OUTSIDE), 1, np.bool_)
    mat = np.zeros(solid.shape, np.int8)
    mat[_exterior(plan, solid)] = EXTERIOR
    doors = _padded(plan.doors, 0, np.bool_)
    near_door = cv2.dilate(doors.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    mat[solid & near_door] = FRAME
    for door in changes.closed:
        r, c = door.cells // w + 1, door.cells % w + 1
        solid[r, c] = True
        mat[r, c] = LEAF
    n_rooms = len(plan.labels)
    rooms = _padded(np.where(plan.rooms == OUTSIDE, n_rooms, plan.rooms), n_rooms, np.int16)
    room = rooms.ravel()
    room_id = np.where(room == n_rooms, OUTSIDE, room).astype(np.int16)
    return _WallCells(solid.ravel(), mat.ravel(), room, room_id)


def _texels(
    scene: Scene, cell_room: npt.NDArray[np.int16], lamps: npt.NDArray[np.bool_]
) -> _Texels:
    """The scene's atlas offsets; one black texture after the scene's stands for the void
    (the rooms' entry n_rooms)."""
    void = len(scene.textures) * _TT
    looks = scene.looks
    floor_off = np.array([lk.floor * _TT for lk in looks] + [void], np.int32)
    ceil_off = np.array([lk.ceiling * _TT for lk in looks] + [void], np.int32)
    lamp_off = np.array([lk.ceiling_lamp * _TT for lk in looks] + [void], np.int32)
    return _Texels(
        wall=np.array([lk.wall * _TT for lk in looks] + [void], np.int32),
        poster=np.array([lk.wall_poster * _TT for lk in looks] + [void], np.int32),
        floor=np.take(floor_off, cell_room),
        ceiling=np.where(
            lamps.ravel(), np.take(lamp_off, cell_room), np.take(ceil_off, cell_room)
        ).astype(np.int32),
        frame=scene.frame * _TT,
        leaf=scene.door_leaf * _TT,
        window=scene.window * _TT,
    )


def _plane_rows(cfg: CameraConfig, cy: float, row_slope: F64, wall_height: float) -> _Rows:
    """Depth, surface class and shading of the floor (below the horizon) and the ceiling
    (above) per image row."""
    hc = cfg.camera_height
    first = int(np.ceil(cy))
    with np.errstate(divide="ignore"):
        depth = np.where(row_slope > 0, hc / row_slope, (wall_height - hc) / -row_slope)
    above = np.arange(cfg.height) < first
    return _Rows(
        first_floor=first,
        depth=depth.astype(np.float32),
        surface=np.where(above, CEILING, FLOOR).astype(np.uint8)[:, None],
        shade=np.where(above, 0.8, 0.92).astype(np.float32)[:, None],
    )


class Camera:
    """Per-pixel geometry of the views of ``scene`` on the run ``changes``."""

    def __init__(
        self, scene: Scene, changes: RunChanges, config: CameraConfig | None = None
    ) -> None:
        self.config = cfg = config or CameraConfig()
        self.scene = scene
        plan = scene.plan
        self.resolution = plan.resolution
        self.wall_height = scene.config.wall_height
        self.poster_rate = scene.config.poster_rate
        h, w = plan.shape
        self.padded_height, self.padded_width = h + 2, w + 2
        cells = _wall_cells(plan, changes)
        self.solid = cells.solid  #: padded cells that stop a ray
        self.material = cells.material  #: PLAIN, EXTERIOR, FRAME or LEAF per padded cell
        self.cell_room = cells.room  #: room per padded cell, n_rooms outside every room
        self.cell_room_id = cells.room_id  #: room per padded cell, OUTSIDE outside every room
        # Intrinsics: pixel rows and columns as slopes of their rays.
        self.fx = (cfg.width / 2) / np.tan(np.radians(cfg.hfov_deg) / 2)
        self.fy = (cfg.height / 2) / np.tan(np.radians(cfg.vfov_deg) / 2)
        self.cx, self.cy = (cfg.width - 1) / 2, (cfg.height - 1) / 2
        self.col_slope = ((np.arange(cfg.width) - self.cx) / self.fx).astype(np.float64)
        self.row_slope = ((np.arange(cfg.height) - self.cy) / self.fy).astype(np.float64)
        self.row_slope32 = self.row_slope.astype(np.float32)
        rows = _plane_rows(cfg, self.cy, self.row_slope, self.wall_height)
        self.first_floor_row = rows.first_floor
        self.plane_depth = rows.depth  #: depth of the floor or ceiling per row
        self.plane_surface, self.plane_shade = rows.surface, rows.shade
        # Floor and ceiling texture offset per padded cell (lamp panels on the ceiling).
        self.cell_x, self.cell_y = padded_centres(scene)
        self.lamps = lamp_cells(scene, self.cell_x, self.cell_y)  #: (H + 2, W + 2)
        self.texels = _texels(scene, self.cell_room, self.lamps)
        grid = PaddedGrid(plan.origin_x, plan.origin_y, plan.resolution, h + 2, w + 2)
        self.box_painter = BoxPainter(
            BoxArrays.of(changes.boxes), cfg, grid, self.col_slope, self.row_slope, self.cy, self.fy
        )

    # --- geometry ---------------------------------------------------------------------------

    def _cast_axis(
        self, pa: float, pb: float, da: F64, db: F64, x_axis: bool
    ) -> tuple[F64, I64, I64, F64]:
        """First solid cell crossing the grid lines of one axis (exact traversal).

        ``pa``/``da``: position/direction along the axis whose lines are crossed, in padded
        grid units; returns ray parameter t, hit cell, previous cell and the coordinate along
        the face (grid units) per column; t is inf where the lines are never crossed."""
        n = da.shape[0]
        t_hit = np.full(n, np.inf)
        hit_cell = np.zeros(n, np.int64)
        prev_cell = np.zeros(n, np.int64)
        along = np.zeros(n)
        wp, hp = self.padded_width, self.padded_height
        lim_a, lim_b = (wp - 1, hp - 1) if x_axis else (hp - 1, wp - 1)
        step = np.sign(da)
        start = np.floor(pa) + (step > 0)
        active = np.flatnonzero(step != 0)
        chunk = self.config.chunk
        k0 = 0
        while active.size:
            ks = np.arange(k0, k0 + chunk, dtype=np.float64)
            s = step[active, None]
            lines = start[active, None] + s * ks
            t = (lines - pa) / da[active, None]
            b = pb + t * db[active, None]
            bi = np.clip(np.floor(b), 0, lim_b).astype(np.int64)
            ent = np.clip(lines - (s < 0), 0, lim_a).astype(np.int64)
            prv = np.clip(ent - s.astype(np.int64), 0, lim_a)
            cell = bi * wp + ent if x_axis else ent * wp + bi
            hits = np.take(self.solid, cell)
            found = hits.any(axis=1)
            if found.any():
                rows = np.flatnonzero(found)
                first = hits[rows].argmax(axis=1)
                idx = active[rows]
                t_hit[idx] = t[rows, first]
                hit_cell[idx] = cell[rows, first]
                pcell = (
                    bi[rows, first] * wp + prv[rows, first]
                    if x_axis
                    else prv[rows, first] * wp + bi[rows, first]
                )
                prev_cell[idx] = pcell
                along[idx] = b[rows, first]
            active = active[~found]
            k0 += chunk
        return t_hit, hit_cell, prev_cell, along

    def geometry(self, pose: Pose) -> Geometry:
        """Per-pixel depth, room, surface class, texel and cell of the view from ``pose``."""
        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        # forward + a * right, right = (sin, -cos)
        rays = Rays(c + self.col_slope * s, s - self.col_slope * c)
        walls, z_w = self._walls(pose, rays)
        out = self._walls_floor_ceiling(pose, rays, walls, z_w)
        self.box_painter.paint(pose, rays, z_w, out)
        return out

    def _walls(self, pose: Pose, rays: Rays) -> tuple[_WallColumns, F64]:
        """The wall each column's ray meets (and its depth in float64), with its texture:
        posters on plain walls, frames and leaves at doors, window panes on facades."""
        cfg, plan, res = self.config, self.scene.plan, self.resolution
        dirx, diry = rays
        gx = (pose.x - plan.origin_x) / res + 1.0
        gy = (pose.y - plan.origin_y) / res + 1.0
        tx_, cx_, px_, ax_ = self._cast_axis(gx, gy, dirx, diry, True)
        ty_, cy_, py_, ay_ = self._cast_axis(gy, gx, diry, dirx, False)
        xface = tx_ <= ty_
        t_w = np.where(xface, tx_, ty_)
        z_w = np.maximum(t_w * res, cfg.near)
        hit = np.where(xface, cx_, cy_)
        prev = np.where(xface, px_, py_)
        along = np.where(xface, ax_, ay_)
        u_w = (along - 1.0) * res + np.where(xface, plan.origin_y, plan.origin_x)
        face_room = np.take(self.cell_room, prev)
        mat = np.take(self.material, hit)
        seg = np.floor(u_w).astype(np.int64)
        poster = ((seg * 2654435761 + face_room.astype(np.int64) * 40503) % 1000) < int(
            1000 * self.poster_rate
        )
        wall_off = np.take(self.texels.wall, face_room)
        poster_off = np.take(self.texels.poster, face_room)
        poster &= mat == PLAIN
        wall_off = np.where(mat == FRAME, self.texels.frame, wall_off)
        wall_off = np.where(mat == LEAF, self.texels.leaf, wall_off)
        poster_off = np.where(mat == PLAIN, poster_off, wall_off)
        u_i = (np.floor(u_w * _T).astype(np.int64) & _MASK).astype(np.int32)
        window_col = (mat == EXTERIOR) & window_open(u_w)
        wall_shade = np.where(xface, np.float32(1.0), np.float32(0.86))
        walls = _WallColumns(
            z=z_w.astype(np.float32),
            offset=(np.where(poster, poster_off, wall_off) + u_i).astype(np.int32),
            window_offset=(self.texels.window + u_i).astype(np.int32),
            window=window_col,
            surface=np.where((mat == FRAME) | (mat == LEAF), DOOR, WALL).astype(np.uint8),
            cell=prev.astype(np.int32),
            room=np.take(self.cell_room_id, prev),
            shade=wall_shade.astype(np.float32),
        )
        return walls, z_w

    def _walls_floor_ceiling(
        self, pose: Pose, rays: Rays, walls: _WallColumns, z_w: F64
    ) -> Geometry:
        """The view of ``walls`` (at depth ``z_w`` per column) and of the floor and ceiling
        around them, before any furniture."""
        cfg, hc = self.config, self.config.camera_height
        hgt, wid = cfg.height, cfg.width
        # Rows [a0, a1) show a wall in every column; only the rows above and below need the
        # floor and ceiling as well.
        top = self.cy - self.fy * (self.wall_height - hc) / z_w
        bot = self.cy + self.fy * hc / z_w
        a0 = int(np.clip(np.ceil(top.max()), 0, self.first_floor_row))
        a1 = int(np.clip(np.floor(bot.min()) + 1, self.first_floor_row, hgt))
        texel = np.empty((hgt, wid), np.int32)
        cell = np.empty((hgt, wid), np.int32)
        room = np.empty((hgt, wid), np.int16)
        depth = np.empty((hgt, wid), np.float32)
        surface = np.empty((hgt, wid), np.uint8)
        shade = np.empty((hgt, wid), np.float32)
        band = slice(a0, a1)
        if a1 > a0:
            texel[band], surface[band], _ = self._wall_rows(band, walls)
            cell[band] = walls.cell
            room[band] = walls.room
            depth[band] = walls.z
            shade[band] = walls.shade
        for rows in (slice(0, a0), slice(a1, hgt)):
            if rows.stop <= rows.start:
                continue
            w_texel, w_surface, hw = self._wall_rows(rows, walls)
            on_wall = (hw >= 0) & (hw <= self.wall_height)
            f_texel, f_cell = self._floor_ceiling(rows, pose, rays.x, rays.y)
            texel[rows] = np.where(on_wall, w_texel, f_texel)
            cell[rows] = np.where(on_wall, walls.cell, f_cell)
            room[rows] = np.where(on_wall, walls.room, np.take(self.cell_room_id, f_cell))
            depth[rows] = np.where(on_wall, walls.z, self.plane_depth[rows, None])
            surface[rows] = np.where(on_wall, w_surface, self.plane_surface[rows])
            shade[rows] = np.where(on_wall, walls.shade, self.plane_shade[rows])
        return Geometry(depth, room, surface, texel, cell, shade)

    def _wall_rows(
        self, rows: slice, walls: _WallColumns
    ) -> tuple[npt.NDArray[np.int32], npt.NDArray[np.uint8], F32]:
        """Texels and surface classes of the walls in ``rows``, and each pixel's height on
        the wall plane of its column."""
        hc = np.float32(self.config.camera_height)
        hw = hc - self.row_slope32[rows, None] * walls.z[None, :]
        v_i = np.clip((self.wall_height - hw) * np.float32(_T / self.wall_height), 0, _MASK).astype(
            np.int32
        )
        v_i *= _T
        texel = v_i + walls.offset[None, :]
        surface = np.broadcast_to(walls.surface[None, :], hw.shape)
        if walls.window.any():
            win = walls.window[None, :] & (hw >= 0.85) & (hw <= 2.2)
            texel = np.where(win, v_i + walls.window_offset[None, :], texel)
            surface = np.where(win, np.uint8(WINDOW), surface)
        return texel, surface, hw

    def _floor_ceiling(
        self, rows: slice, pose: Pose, dirx: F64, diry: F64
    ) -> tuple[npt.NDArray[np.int32], npt.NDArray[np.int32]]:
        """Texels and padded cells of the floor (below the horizon) or the ceiling (above)
        seen in ``rows``, by inverse projection of each pixel onto its plane."""
        plan, res = self.scene.plan, self.resolution
        zp = self.plane_depth[rows, None]
        xs = np.float32(pose.x) + zp * dirx.astype(np.float32)[None, :]
        ys = np.float32(pose.y) + zp * diry.astype(np.float32)[None, :]
        inv = np.float32(1.0 / res)
        ci = np.clip(ys * inv + np.float32(1.0 - plan.origin_y / res), 0, self.padded_height - 1)
        cj = np.clip(xs * inv + np.float32(1.0 - plan.origin_x / res), 0, self.padded_width - 1)
        cell = ci.astype(np.int32) * self.padded_width + cj.astype(np.int32)
        texels = self.texels
        table = texels.ceiling if rows.start < self.first_floor_row else texels.floor
        texel = np.take(table, cell)
        texel += ((ys * _T).astype(np.int32) & _MASK) * _T
        texel += (xs * _T).astype(np.int32) & _MASK
        return texel, cell
