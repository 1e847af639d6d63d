"""The twin's camera: a pinhole camera at robot height, ray cast through a :class:`Scene`.

Per image column an exact grid traversal finds the first wall (Amanatides and Woo 1987, "A
fast voxel traversal algorithm"), vectorized over the columns; floor and ceiling come from
inverse projection of each row onto their planes; furniture boxes are slab-tested per
column (Kay and Kajiya 1986) and the nearest few are drawn far to near as row spans. Every
pixel ends as a texel of one atlas and a cell of the *padded* grid (the plan's grid with a
solid border of one cell, so that every ray stops: padded cell (i, j) is plan cell (i - 1,
j - 1), and positions on it are in cells, metres / resolution plus one), in a
:class:`~.geometry.Geometry` that :mod:`.shading` lights. The camera's settings (COLD's
640x480 camera, 68.9 x 54.4 degrees, at about 1 m: Ullah et al. 2007) and the surface
classes are in :mod:`.geometry`.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.cold import Pose
from streamplace.twin.plans.grid import OUTSIDE
from streamplace.twin.render.geometry import (
    CEILING,
    DOOR,
    EXTERIOR,
    FLOOR,
    FRAME,
    FURNITURE,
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
        # Padded grids: a solid border of one cell stops every ray.
        solid = np.ones((h + 2, w + 2), bool)
        solid[1:-1, 1:-1] = plan.walls | (plan.rooms == OUTSIDE)
        mat = np.zeros((h + 2, w + 2), np.int8)
        outside = np.ones((h + 2, w + 2), bool)
        outside[1:-1, 1:-1] = plan.rooms == OUTSIDE
        near_out = cv2.dilate(outside.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        # Windows only in rooms, not corridors (COLD's corridors are mostly windowless).
        lit_rooms = [k for k, lb in enumerate(plan.labels) if not lb.startswith("CR")]
        roomy = np.zeros((h + 2, w + 2), np.uint8)
        roomy[1:-1, 1:-1] = np.isin(plan.rooms, lit_rooms) & ~plan.walls
        near_room = cv2.dilate(roomy, np.ones((3, 3), np.uint8)).astype(bool)
        if plan.windows is None:
            mat[solid & near_out & near_room] = EXTERIOR
        else:  # the plan says which walls are facades
            facade = np.zeros((h + 2, w + 2), bool)
            facade[1:-1, 1:-1] = plan.windows
            mat[solid & facade] = EXTERIOR
        doors = np.zeros((h + 2, w + 2), bool)
        doors[1:-1, 1:-1] = plan.doors
        near_door = cv2.dilate(doors.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        mat[solid & near_door] = FRAME
        for door in changes.closed:
            r, c = door.cells // w + 1, door.cells % w + 1
            solid[r, c] = True
            mat[r, c] = LEAF
        self.solid = solid.ravel()  #: padded cells that stop a ray
        self.material = mat.ravel()  #: PLAIN, EXTERIOR, FRAME or LEAF per padded cell
        n_rooms = len(plan.labels)
        rooms = np.full((h + 2, w + 2), n_rooms, np.int16)
        rooms[1:-1, 1:-1] = np.where(plan.rooms == OUTSIDE, n_rooms, plan.rooms)
        self.cell_room = rooms.ravel()  #: room per padded cell, n_rooms outside every room
        self.cell_room_id = np.where(self.cell_room == n_rooms, OUTSIDE, self.cell_room).astype(
            np.int16
        )
        # Texture atlas offsets: the scene's textures, then one black texture for the void.
        void = len(scene.textures) * _TT
        looks = scene.looks
        self.wall_texel = np.array([lk.wall * _TT for lk in looks] + [void], np.int32)
        self.poster_texel = np.array([lk.wall_poster * _TT for lk in looks] + [void], np.int32)
        floor_off = np.array([lk.floor * _TT for lk in looks] + [void], np.int32)
        ceil_off = np.array([lk.ceiling * _TT for lk in looks] + [void], np.int32)
        lamp_off = np.array([lk.ceiling_lamp * _TT for lk in looks] + [void], np.int32)
        self.frame_texel = scene.frame * _TT
        self.leaf_texel = scene.door_leaf * _TT
        self.window_texel = scene.window * _TT
        self.boxes = BoxArrays.of(changes.boxes)
        # Intrinsics: pixel rows and columns as slopes of their rays.
        self.fx = (cfg.width / 2) / np.tan(np.radians(cfg.hfov_deg) / 2)
        self.fy = (cfg.height / 2) / np.tan(np.radians(cfg.vfov_deg) / 2)
        self.cx, self.cy = (cfg.width - 1) / 2, (cfg.height - 1) / 2
        self.col_slope = ((np.arange(cfg.width) - self.cx) / self.fx).astype(np.float64)
        row_slope = ((np.arange(cfg.height) - self.cy) / self.fy).astype(np.float64)
        self.row_slope = row_slope
        hc = cfg.camera_height
        self.first_floor_row = int(np.ceil(self.cy))
        with np.errstate(divide="ignore"):
            depth = np.where(row_slope > 0, hc / row_slope, (self.wall_height - hc) / -row_slope)
        self.plane_depth = depth.astype(np.float32)  #: depth of the floor or ceiling per row
        self.row_index = np.arange(cfg.height, dtype=np.int32)[:, None]
        self.row_slope32 = row_slope.astype(np.float32)
        self.plane_surface = np.where(
            np.arange(cfg.height) < self.first_floor_row, CEILING, FLOOR
        ).astype(np.uint8)[:, None]
        self.plane_shade = np.where(np.arange(cfg.height) < self.first_floor_row, 0.8, 0.92).astype(
            np.float32
        )[:, None]
        # Floor and ceiling texture offset per padded cell (lamp panels on the ceiling).
        self.cell_x, self.cell_y = padded_centres(scene)
        self.lamps = lamp_cells(scene, self.cell_x, self.cell_y)  #: (H + 2, W + 2)
        lamp_cell = self.lamps.ravel()
        self.floor_texel = np.take(floor_off, self.cell_room)
        self.ceiling_texel = np.where(
            lamp_cell, np.take(lamp_off, self.cell_room), np.take(ceil_off, self.cell_room)
        ).astype(np.int32)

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
        cfg, plan, res = self.config, self.scene.plan, self.resolution
        hgt, wid = cfg.height, cfg.width
        hc = cfg.camera_height
        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        dirx = c + self.col_slope * s  # forward + a * right, right = (sin, -cos)
        diry = s - self.col_slope * c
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
        wall_off = np.take(self.wall_texel, face_room)
        poster_off = np.take(self.poster_texel, face_room)
        poster &= mat == PLAIN
        wall_off = np.where(mat == FRAME, self.frame_texel, wall_off)
        wall_off = np.where(mat == LEAF, self.leaf_texel, wall_off)
        poster_off = np.where(mat == PLAIN, poster_off, wall_off)
        u_i = (np.floor(u_w * _T).astype(np.int64) & _MASK).astype(np.int32)
        window_col = (mat == EXTERIOR) & window_open(u_w)
        wall_shade = np.where(xface, np.float32(1.0), np.float32(0.86))

        # Rows [a0, a1) show a wall in every column; only the rows above and below need the
        # floor and ceiling as well.
        zw32 = z_w.astype(np.float32)
        top = self.cy - self.fy * (self.wall_height - hc) / z_w
        bot = self.cy + self.fy * hc / z_w
        a0 = int(np.clip(np.ceil(top.max()), 0, self.first_floor_row))
        a1 = int(np.clip(np.floor(bot.min()) + 1, self.first_floor_row, hgt))
        walls = _WallColumns(
            z=zw32,
            offset=(np.where(poster, poster_off, wall_off) + u_i).astype(np.int32),
            window_offset=(self.window_texel + u_i).astype(np.int32),
            window=window_col,
            surface=np.where((mat == FRAME) | (mat == LEAF), DOOR, WALL).astype(np.uint8),
            cell=prev.astype(np.int32),
            room=np.take(self.cell_room_id, prev),
            shade=wall_shade.astype(np.float32),
        )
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
            f_texel, f_cell = self._floor_ceiling(rows, pose, dirx, diry)
            texel[rows] = np.where(on_wall, w_texel, f_texel)
            cell[rows] = np.where(on_wall, walls.cell, f_cell)
            room[rows] = np.where(on_wall, walls.room, np.take(self.cell_room_id, f_cell))
            depth[rows] = np.where(on_wall, walls.z, self.plane_depth[rows, None])
            surface[rows] = np.where(on_wall, w_surface, self.plane_surface[rows])
            shade[rows] = np.where(on_wall, walls.shade, self.plane_shade[rows])

        self._draw_boxes(pose, dirx, diry, z_w, texel, cell, room, depth, surface, shade)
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
        table = self.ceiling_texel if rows.start < self.first_floor_row else self.floor_texel
        texel = np.take(table, cell)
        texel += ((ys * _T).astype(np.int32) & _MASK) * _T
        texel += (xs * _T).astype(np.int32) & _MASK
        return texel, cell

    def _draw_boxes(
        self,
        pose: Pose,
        dirx: npt.NDArray[np.float64],
        diry: npt.NDArray[np.float64],
        z_w: npt.NDArray[np.float64],
        texel: npt.NDArray[np.int32],
        cell: npt.NDArray[np.int32],
        room: npt.NDArray[np.int16],
        depth: F32,
        surface: npt.NDArray[np.uint8],
        shade: F32,
    ) -> None:
        """Slab-test the boxes in view per column and paint the nearest ``layers`` of them,
        far to near, as row spans; writes into the buffers in place."""
        cfg, plan = self.config, self.scene.plan
        if not self.boxes.size:
            return
        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        rel_x, rel_y = self.boxes.cx - pose.x, self.boxes.cy - pose.y
        fwd = rel_x * c + rel_y * s
        side = rel_x * s - rel_y * c
        reach = float(z_w.max()) + 1.0
        slope = float(self.col_slope[-1])
        keep = (
            (fwd > -self.boxes.radius)
            & (fwd < reach + self.boxes.radius)
            & (np.abs(side) < slope * np.maximum(fwd, 0) + self.boxes.radius * 1.5)
        )
        ids = np.flatnonzero(keep)
        if ids.size == 0:
            return
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_x = 1.0 / np.where(dirx == 0, 1e-12, dirx)
            inv_y = 1.0 / np.where(diry == 0, 1e-12, diry)
            t0x = (self.boxes.x0[ids][None, :] - pose.x) * inv_x[:, None]
            t1x = (self.boxes.x1[ids][None, :] - pose.x) * inv_x[:, None]
            t0y = (self.boxes.y0[ids][None, :] - pose.y) * inv_y[:, None]
            t1y = (self.boxes.y1[ids][None, :] - pose.y) * inv_y[:, None]
        tminx, tmaxx = np.minimum(t0x, t1x), np.maximum(t0x, t1x)
        tminy, tmaxy = np.minimum(t0y, t1y), np.maximum(t0y, t1y)
        t_in = np.maximum(tminx, tminy)
        t_out = np.minimum(tmaxx, tmaxy)
        ok = (t_in < t_out) & (t_out > cfg.near) & (t_in < z_w[:, None] - 1e-3)
        t_key = np.where(ok, t_in, np.inf)
        k = min(cfg.layers, ids.size)
        if ids.size > k:
            near = np.argpartition(t_key, k - 1, axis=1)[:, :k]
        else:
            near = np.broadcast_to(np.arange(ids.size), (t_key.shape[0], ids.size))
        cols = np.arange(t_key.shape[0])[:, None]
        order = np.argsort(-t_key[cols, near], axis=1)  # far to near
        near = near[cols, order]
        lt_in = np.maximum(t_in[cols, near], cfg.near)  # (W, k)
        lt_out = t_out[cols, near]
        lok = ok[cols, near]
        lxf = (tminx >= tminy)[cols, near]
        box = ids[near]
        hc = cfg.camera_height
        z0, z1 = self.boxes.z0[box], self.boxes.z1[box]
        with np.errstate(divide="ignore", invalid="ignore"):
            rr_top = np.where(z1 < hc, (hc - z1) / lt_out, (hc - z1) / lt_in)
            rr_bot = np.where(z0 < hc, (hc - z0) / lt_in, (hc - z0) / lt_out)
        r_top = np.ceil(self.cy + self.fy * rr_top)
        r_bot = np.floor(self.cy + self.fy * rr_bot)
        r_top = np.where(lok, r_top, cfg.height).clip(-1, cfg.height).astype(np.int32)
        r_bot = r_bot.clip(-1, cfg.height).astype(np.int32)
        layer = np.full((cfg.height, cfg.width), -1, np.int8)
        rows = self.row_index
        for j in range(k):
            valid = lok[:, j]
            if not valid.any():
                continue
            lo = int(r_top[valid, j].min())
            hi = int(r_bot[valid, j].max()) + 1
            lo, hi = max(lo, 0), min(hi, cfg.height)
            if lo >= hi:
                continue
            sub = rows[lo:hi]
            m = (sub >= r_top[None, :, j]) & (sub <= r_bot[None, :, j])
            layer[lo:hi][m] = j
        pix = np.flatnonzero(layer.ravel() >= 0)
        if pix.size == 0:
            return
        prow = pix // cfg.width
        pcol = pix % cfg.width
        pl = layer.ravel()[pix].astype(np.int64)
        q = pcol * k + pl
        b = np.take(box, q)
        zin = np.take(lt_in, q)
        hf = hc - np.take(self.row_slope, prow) * zin
        bz0, bz1 = np.take(self.boxes.z0, b), np.take(self.boxes.z1, b)
        front = (hf >= bz0) & (hf <= bz1)
        xf = np.take(lxf, q)
        hx = pose.x + zin * np.take(dirx, pcol)
        hy = pose.y + zin * np.take(diry, pcol)
        by0, bx0 = np.take(self.boxes.y0, b), np.take(self.boxes.x0, b)
        u = np.where(
            xf,
            (hy - by0) / (np.take(self.boxes.y1, b) - by0),
            (hx - bx0) / (np.take(self.boxes.x1, b) - bx0),
        )
        v = np.where(front, (bz1 - hf) / (bz1 - bz0), 0.5)
        ui = np.clip((u * _T).astype(np.int32), 0, _MASK)
        vi = np.clip((v * _T).astype(np.int32), 0, _MASK)
        texel.ravel()[pix] = np.take(self.boxes.texel, b) + vi * _T + ui
        ci = np.clip(
            np.floor((hy - plan.origin_y) / self.resolution).astype(np.int32) + 1,
            0,
            self.padded_height - 1,
        )
        cj = np.clip(
            np.floor((hx - plan.origin_x) / self.resolution).astype(np.int32) + 1,
            0,
            self.padded_width - 1,
        )
        cell.ravel()[pix] = ci * self.padded_width + cj
        broom = np.take(self.boxes.room, b)
        room.ravel()[pix] = np.where(broom == OUTSIDE, room.ravel()[pix], broom)
        depth.ravel()[pix] = zin
        surface.ravel()[pix] = np.where(np.take(self.boxes.lintel, b), DOOR, FURNITURE)
        shade.ravel()[pix] = np.where(front, np.where(xf, 0.95, 0.82), 1.08)
