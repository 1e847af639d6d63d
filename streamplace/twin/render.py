"""The twin's camera: a pinhole camera at robot height rendering a :class:`Scene`.

The camera of COLD's robots is 640x480 with a 68.9 x 54.4 degree field of view (Ullah et
al. 2007) and sits at about 1 m. Rendering is 2.5-D ray casting in numpy, as in grid ray
casters (Amanatides and Woo 1987, "A fast voxel traversal algorithm"): per image column an
exact grid traversal finds the first wall, vectorized over the 640 columns; floor and ceiling
come from inverse projection of each row onto their planes; furniture boxes are slab-tested
per column (Kay and Kajiya 1986) and the nearest few are drawn far to near as row spans.
Every pixel ends as an index into one texture atlas and a cell of the plan grid, from which
the lighting (:mod:`streamplace.twin.lighting`) is looked up.

Run-to-run changes (issue 3, item 5; thesis figure 2.1b): a run seed moves chairs and small
objects, closes some doors the robot does not pass, drops a few objects and puts people in
some rooms. The condition changes only the light, never the geometry.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any, NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.cold import Pose
from streamplace.twin import lighting as lt
from streamplace.twin import textures as tx
from streamplace.twin.plan import OUTSIDE
from streamplace.twin.scene import Box, Scene

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

#: Surface classes of :attr:`Geometry.surface`.
FLOOR, CEILING, WALL, WINDOW, DOOR, FURNITURE = 0, 1, 2, 3, 4, 5

_T = tx.TEXTURE_SIZE
_TT = _T * _T
_MASK = _T - 1
# Wall-cell materials.
_PLAIN, _EXTERIOR, _FRAME, _LEAF = 0, 1, 2, 3


@dataclass(frozen=True)
class CameraConfig:
    """The camera and the run-to-run changes; defaults follow COLD."""

    width: int = 640  # pixels, COLD std_cam
    height: int = 480  # pixels, COLD std_cam
    hfov_deg: float = 68.9  # horizontal field of view, COLD std_cam
    vfov_deg: float = 54.4  # vertical field of view, COLD std_cam
    camera_height: float = 1.0  # metres above the floor, about that of COLD's robots
    near: float = 0.05  # metres; nearer surfaces are clipped
    layers: int = 4  # furniture boxes drawn per column (nearest first)
    chunk: int = 48  # grid cells traversed per vectorized step of the wall caster
    move_sigma: float = 0.15  # metres, std of a movable object's shift between runs
    door_close_p: float = 0.3  # chance a door off the robot's path is closed in a run
    drop_p: float = 0.1  # chance a small movable object is missing in a run
    people: tuple[int, int] = (1, 3)  # people standing in the lab per run (min, max)
    exposure_s: float = 0.04  # shutter time for motion blur, seconds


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


class Geometry(NamedTuple):
    """Per-pixel geometry of one view; the same for every condition of one run."""

    depth: F32  #: (H, W) perpendicular depth in metres
    room: npt.NDArray[np.int16]  #: (H, W) room index of the surface seen (OUTSIDE: none)
    surface: npt.NDArray[np.uint8]  #: (H, W) FLOOR, CEILING, WALL, WINDOW, DOOR, FURNITURE
    texel: npt.NDArray[np.int32]  #: (H, W) index into the atlas
    cell: npt.NDArray[np.int32]  #: (H, W) padded plan cell the surface lies in
    shade: F32  #: (H, W) orientation shading of the surface


def _pose_seed(run_seed: int, pose: Pose) -> int:
    packed = struct.pack("<qddd", run_seed, float(pose.x), float(pose.y), float(pose.yaw))
    return tx.stable_seed(packed.hex())


class Renderer:
    """Renders RGB views of ``scene`` under ``condition`` for the run ``run_seed``."""

    def __init__(self, scene: Scene, condition: str, run_seed: int,
                 config: CameraConfig | None = None) -> None:
        self.config = cfg = config or CameraConfig()
        self.scene = scene
        self.condition = condition
        self.light = lt.illumination(condition)
        self.run_seed = int(run_seed)
        plan = scene.plan
        self.res = plan.resolution
        self.wall_height = scene.config.wall_height
        rng = np.random.default_rng([self.run_seed & (2**63 - 1), tx.stable_seed(plan.lab, "run")])
        h, w = plan.shape
        self.wp = w + 2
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
            mat[solid & near_out & near_room] = _EXTERIOR
        else:  # the plan says which walls are facades
            facade = np.zeros((h + 2, w + 2), bool)
            facade[1:-1, 1:-1] = plan.windows
            mat[solid & facade] = _EXTERIOR
        doors = np.zeros((h + 2, w + 2), bool)
        doors[1:-1, 1:-1] = plan.doors
        near_door = cv2.dilate(doors.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        mat[solid & near_door] = _FRAME
        for door in scene.doorways:
            if door.closable and rng.random() < cfg.door_close_p:
                r, c = door.cells // w + 1, door.cells % w + 1
                solid[r, c] = True
                mat[r, c] = _LEAF
        self.solid = solid.ravel()
        self.mat = mat.ravel()
        n_rooms = len(plan.labels)
        rooms = np.full((h + 2, w + 2), n_rooms, np.int16)
        rooms[1:-1, 1:-1] = np.where(plan.rooms == OUTSIDE, n_rooms, plan.rooms)
        self.rooms = rooms.ravel()
        self.room_ids = np.where(self.rooms == n_rooms, OUTSIDE, self.rooms).astype(np.int16)
        self.n_rooms = n_rooms
        # Texture atlas: scene textures and one black texture for the void.
        atlas = np.concatenate([*(t.reshape(_TT, 3) for t in scene.textures),
                                np.zeros((_TT, 3), np.float32)])
        self.atlas = np.ascontiguousarray(atlas, np.float32)
        void = len(scene.textures) * _TT
        looks = scene.looks
        self.wall_off = np.array([lk.wall * _TT for lk in looks] + [void], np.int32)
        self.poster_off = np.array([lk.wall_poster * _TT for lk in looks] + [void], np.int32)
        self.floor_off = np.array([lk.floor * _TT for lk in looks] + [void], np.int32)
        self.ceil_off = np.array([lk.ceiling * _TT for lk in looks] + [void], np.int32)
        self.lamp_off = np.array([lk.ceiling_lamp * _TT for lk in looks] + [void], np.int32)
        self.boxes = self._vary_boxes(rng)
        self._box_arrays()
        # Camera.
        self.fx = (cfg.width / 2) / np.tan(np.radians(cfg.hfov_deg) / 2)
        self.fy = (cfg.height / 2) / np.tan(np.radians(cfg.vfov_deg) / 2)
        self.cx, self.cy = (cfg.width - 1) / 2, (cfg.height - 1) / 2
        self.cols = ((np.arange(cfg.width) - self.cx) / self.fx).astype(np.float64)
        rr = ((np.arange(cfg.height) - self.cy) / self.fy).astype(np.float64)
        self.rr = rr
        hc = cfg.camera_height
        self.half = int(np.ceil(self.cy))  # first floor row
        with np.errstate(divide="ignore"):
            zplane = np.where(rr > 0, hc / rr, (self.wall_height - hc) / -rr)
        self.zplane = zplane.astype(np.float32)
        self.row_index = np.arange(cfg.height, dtype=np.int32)[:, None]
        self.rr32 = rr.astype(np.float32)
        self.hp = h + 2
        self.fc_surface = np.where(np.arange(cfg.height) < self.half, CEILING,
                                   FLOOR).astype(np.uint8)[:, None]
        self.row_shade = np.where(np.arange(cfg.height) < self.half, 0.8,
                                  0.92).astype(np.float32)[:, None]
        # Floor and ceiling texture offset per padded cell (lamp panels in the pattern).
        # centres of the padded grid's cells (padded cell k is plan cell k - 1)
        xc, _ = plan.points_of(0, np.arange(w + 2) - 1)
        _, yc = plan.points_of(np.arange(h + 2) - 1, 0)
        lamp_cell = self._lamp_cells(xc, yc).ravel()
        self.floor_cell_off = np.take(self.floor_off, self.rooms)
        self.ceil_cell_off = np.where(lamp_cell, np.take(self.lamp_off, self.rooms),
                                      np.take(self.ceil_off, self.rooms)).astype(np.int32)
        self.col_index = np.arange(cfg.width, dtype=np.int32)
        self._lights(rng, h, w)
        yy, xx = np.mgrid[0 : cfg.height, 0 : cfg.width].astype(np.float32)
        r2 = ((xx - self.cx) / self.cx) ** 2 + ((yy - self.cy) / self.cy) ** 2
        self.vignette = (1.0 - 0.18 * r2).astype(np.float32)
        gain = np.asarray(self.light.tint, np.float32) * np.float32(255.0 * self.light.exposure)
        self.gain = gain
        self.atlas *= gain[None, :]  # white balance and exposure folded into the albedo
        self.has_sun = bool(self.sun.any())
        self.lamp_emit = True
        self.noise = lt.noise_pool((cfg.height, cfg.width, 3), self.light.noise_sigma,
                                   tx.stable_seed(self.run_seed, condition, "noise"))

    # --- per-run variation -----------------------------------------------------------------

    def _vary_boxes(self, rng: np.random.Generator) -> list[Box]:
        cfg, plan = self.config, self.scene.plan
        keep = self.scene.keep_free
        free = plan.free() & ~keep
        out: list[Box] = []
        for box in self.scene.boxes:
            if box.movable:
                if box.z1 < 0.6 and rng.random() < cfg.drop_p:
                    continue
                dx, dy = np.clip(rng.normal(0.0, cfg.move_sigma, 2), -0.4, 0.4)
                moved = box._replace(x0=box.x0 + dx, x1=box.x1 + dx, y0=box.y0 + dy,
                                     y1=box.y1 + dy)
                if self._fits(moved, free, box.room):
                    box = moved
            out.append(box)
        lo, hi = cfg.people
        n_people = int(rng.integers(lo, hi + 1))
        ii, jj = np.nonzero(free & ~cv2.dilate(keep.astype(np.uint8),
                                               np.ones((7, 7), np.uint8)).astype(bool))
        for k in range(n_people if len(ii) else 0):
            pick = int(rng.integers(len(ii)))
            x, y = plan.centre_of(int(ii[pick]), int(jj[pick]))
            person = Box(x - 0.22, y - 0.15, x + 0.22, y + 0.15, 0.0, 1.6 + 0.2 * rng.random(),
                         self.scene.person[k % len(self.scene.person)],
                         int(plan.rooms[ii[pick], jj[pick]]), "person", True)
            if self._fits(person, free, person.room):
                out.append(person)
        return out

    def _fits(self, box: Box, free: npt.NDArray[np.bool_], room: int) -> bool:
        plan = self.scene.plan
        i0, j0 = plan.cell_of(box.x0, box.y0)
        i1, j1 = plan.cell_of(box.x1, box.y1)
        h, w = plan.shape
        if i0 < 0 or j0 < 0 or i1 >= h or j1 >= w:
            return False
        region = (slice(i0, i1 + 1), slice(j0, j1 + 1))
        return bool(free[region].all() and (plan.rooms[region] == room).all())

    def _box_arrays(self) -> None:
        b = self.boxes
        self.bx0 = np.array([x.x0 for x in b], np.float64)
        self.by0 = np.array([x.y0 for x in b], np.float64)
        self.bx1 = np.array([x.x1 for x in b], np.float64)
        self.by1 = np.array([x.y1 for x in b], np.float64)
        self.bz0 = np.array([x.z0 for x in b], np.float64)
        self.bz1 = np.array([x.z1 for x in b], np.float64)
        self.btex = np.array([x.texture * _TT for x in b], np.int32)
        self.broom = np.array([x.room for x in b], np.int16)
        self.blintel = np.array([x.kind == "lintel" for x in b], bool)
        self.bcx = (self.bx0 + self.bx1) / 2
        self.bcy = (self.by0 + self.by1) / 2
        self.brad = np.hypot(self.bx1 - self.bx0, self.by1 - self.by0) / 2

    def _lights(self, rng: np.random.Generator, h: int, w: int) -> None:
        plan, light = self.scene.plan, self.light
        free = np.zeros((h + 2, w + 2), bool)
        free[1:-1, 1:-1] = plan.free()
        solid = self.solid.reshape(h + 2, w + 2)
        mat = self.mat.reshape(h + 2, w + 2)
        # Window glass: exterior wall cells where the window pattern is open.
        xw, _ = plan.points_of(0, np.arange(w + 2) - 1)
        _, yw = plan.points_of(np.arange(h + 2) - 1, 0)
        open_x = _window_open(xw)[None, :]
        open_y = _window_open(yw)[:, None]
        glass = (mat == _EXTERIOR) & solid & (open_x | open_y)
        # Lamps: ceiling panels in the lamp pattern, inside rooms.
        lamps = free & self._lamp_cells(xw, yw)
        self.base = lt.base_light(free, glass, lamps, plan.resolution, light).ravel()
        if light.sun_gain > 0:
            blockers = solid.copy()
            for box in self.boxes:
                if box.z0 < 1.0 and box.z1 > 0.3 and box.kind != "lintel":
                    i0, j0 = plan.cell_of(box.x0, box.y0)
                    i1, j1 = plan.cell_of(box.x1, box.y1)
                    blockers[max(i0 + 1, 0) : i1 + 2, max(j0 + 1, 0) : j1 + 2] = True
            azimuth = float(rng.uniform(0, 2 * np.pi))
            sun = lt.sun_patches(free, glass, blockers, plan.resolution, azimuth)
            self.sun = (sun * light.sun_gain).ravel()
        else:
            rng.uniform(0, 2 * np.pi)  # keep the run's random stream condition-independent
            self.sun = np.zeros((h + 2) * (w + 2), np.float32)

    def _lamp_cells(self, xc: F64, yc: F64) -> npt.NDArray[np.bool_]:
        """(H + 2, W + 2) lamp panels on the padded grid whose cell centres are ``xc``
        (columns) and ``yc`` (rows): the plan's own lamps, or else the regular pattern."""
        plan = self.scene.plan
        if plan.lamps is None:
            return _lamp_pattern(xc[None, :], yc[:, None])
        out = np.zeros((len(yc), len(xc)), np.bool_)
        out[1:-1, 1:-1] = plan.lamps
        return out

    # --- geometry --------------------------------------------------------------------------

    def _cast_axis(self, pa: float, pb: float, da: F64, db: F64,
                   x_axis: bool) -> tuple[F64, I64, I64, F64]:
        """First solid cell crossing the grid lines of one axis (exact traversal).

        ``pa``/``da``: position/direction along the axis whose lines are crossed, in padded
        grid units; returns ray parameter t, hit cell, previous cell and the coordinate along
        the face (grid units) per column; t is inf where the lines are never crossed."""
        n = da.shape[0]
        t_hit = np.full(n, np.inf)
        hit_cell = np.zeros(n, np.int64)
        prev_cell = np.zeros(n, np.int64)
        along = np.zeros(n)
        wp = self.wp
        hp = self.solid.shape[0] // wp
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
                pcell = bi[rows, first] * wp + prv[rows, first] if x_axis else \
                    prv[rows, first] * wp + bi[rows, first]
                prev_cell[idx] = pcell
                along[idx] = b[rows, first]
            active = active[~found]
            k0 += chunk
        return t_hit, hit_cell, prev_cell, along

    def geometry(self, pose: Pose) -> Geometry:
        """Per-pixel depth, room, surface class, texel and cell of the view from ``pose``."""
        cfg, plan, res = self.config, self.scene.plan, self.res
        hgt, wid = cfg.height, cfg.width
        hc = cfg.camera_height
        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        dirx = c + self.cols * s  # forward + a * right, right = (sin, -cos)
        diry = s - self.cols * c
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
        face_room = np.take(self.rooms, prev)
        mat = np.take(self.mat, hit)
        seg = np.floor(u_w).astype(np.int64)
        poster = ((seg * 2654435761 + face_room.astype(np.int64) * 40503) % 1000) < int(
            1000 * self.scene.config.poster_rate)
        wall_off = np.take(self.wall_off, face_room)
        poster_off = np.take(self.poster_off, face_room)
        poster &= mat == _PLAIN
        wall_off = np.where(mat == _FRAME, self.scene.frame * _TT, wall_off)
        wall_off = np.where(mat == _LEAF, self.scene.door_leaf * _TT, wall_off)
        poster_off = np.where(mat == _PLAIN, poster_off, wall_off)
        u_i = (np.floor(u_w * _T).astype(np.int64) & _MASK).astype(np.int32)
        window_col = (mat == _EXTERIOR) & _window_open(u_w)
        wall_shade = np.where(xface, np.float32(1.0), np.float32(0.86))

        # Rows [a0, a1) show a wall in every column; only the rows above and below need the
        # floor and ceiling as well.
        zw32 = z_w.astype(np.float32)
        top = self.cy - self.fy * (self.wall_height - hc) / z_w
        bot = self.cy + self.fy * hc / z_w
        a0 = int(np.clip(np.ceil(top.max()), 0, self.half))
        a1 = int(np.clip(np.floor(bot.min()) + 1, self.half, hgt))
        walls = _WallColumns(
            z=zw32,
            offset=(np.where(poster, poster_off, wall_off) + u_i).astype(np.int32),
            window_offset=(self.scene.window * _TT + u_i).astype(np.int32),
            window=window_col,
            surface=np.where((mat == _FRAME) | (mat == _LEAF), DOOR, WALL).astype(np.uint8),
            cell=prev.astype(np.int32),
            room=np.take(self.room_ids, prev),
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
            room[rows] = np.where(on_wall, walls.room, np.take(self.room_ids, f_cell))
            depth[rows] = np.where(on_wall, walls.z, self.zplane[rows, None])
            surface[rows] = np.where(on_wall, w_surface, self.fc_surface[rows])
            shade[rows] = np.where(on_wall, walls.shade, self.row_shade[rows])

        self._draw_boxes(pose, dirx, diry, z_w, texel, cell, room, depth, surface, shade)
        return Geometry(depth, room, surface, texel, cell, shade)

    def _wall_rows(self, rows: slice, walls: _WallColumns) -> tuple[
            npt.NDArray[np.int32], npt.NDArray[np.uint8], F32]:
        """Texels and surface classes of the walls in ``rows``, and each pixel's height on
        the wall plane of its column."""
        hc = np.float32(self.config.camera_height)
        hw = hc - self.rr32[rows, None] * walls.z[None, :]
        v_i = np.clip((self.wall_height - hw) * np.float32(_T / self.wall_height), 0,
                      _MASK).astype(np.int32)
        v_i *= _T
        texel = v_i + walls.offset[None, :]
        surface = np.broadcast_to(walls.surface[None, :], hw.shape)
        if walls.window.any():
            win = walls.window[None, :] & (hw >= 0.85) & (hw <= 2.2)
            texel = np.where(win, v_i + walls.window_offset[None, :], texel)
            surface = np.where(win, np.uint8(WINDOW), surface)
        return texel, surface, hw

    def _floor_ceiling(self, rows: slice, pose: Pose, dirx: F64,
                       diry: F64) -> tuple[npt.NDArray[np.int32], npt.NDArray[np.int32]]:
        """Texels and padded cells of the floor (below the horizon) or the ceiling (above)
        seen in ``rows``, by inverse projection of each pixel onto its plane."""
        plan, res = self.scene.plan, self.res
        zp = self.zplane[rows, None]
        xs = np.float32(pose.x) + zp * dirx.astype(np.float32)[None, :]
        ys = np.float32(pose.y) + zp * diry.astype(np.float32)[None, :]
        inv = np.float32(1.0 / res)
        ci = np.clip(ys * inv + np.float32(1.0 - plan.origin_y / res), 0, self.hp - 1)
        cj = np.clip(xs * inv + np.float32(1.0 - plan.origin_x / res), 0, self.wp - 1)
        cell = ci.astype(np.int32) * self.wp + cj.astype(np.int32)
        table = self.ceil_cell_off if rows.start < self.half else self.floor_cell_off
        texel = np.take(table, cell)
        texel += ((ys * _T).astype(np.int32) & _MASK) * _T
        texel += (xs * _T).astype(np.int32) & _MASK
        return texel, cell

    def _draw_boxes(self, pose: Pose, dirx: npt.NDArray[np.float64],
                    diry: npt.NDArray[np.float64], z_w: npt.NDArray[np.float64],
                    texel: npt.NDArray[np.int32], cell: npt.NDArray[np.int32],
                    room: npt.NDArray[np.int16], depth: F32, surface: npt.NDArray[np.uint8],
                    shade: F32) -> None:
        """Slab-test the boxes in view per column and paint the nearest ``layers`` of them,
        far to near, as row spans; writes into the buffers in place."""
        cfg, plan = self.config, self.scene.plan
        if not self.boxes:
            return
        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        rel_x, rel_y = self.bcx - pose.x, self.bcy - pose.y
        fwd = rel_x * c + rel_y * s
        side = rel_x * s - rel_y * c
        reach = float(z_w.max()) + 1.0
        slope = float(self.cols[-1])
        keep = (fwd > -self.brad) & (fwd < reach + self.brad) & (
            np.abs(side) < slope * np.maximum(fwd, 0) + self.brad * 1.5)
        ids = np.flatnonzero(keep)
        if ids.size == 0:
            return
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_x = 1.0 / np.where(dirx == 0, 1e-12, dirx)
            inv_y = 1.0 / np.where(diry == 0, 1e-12, diry)
            t0x = (self.bx0[ids][None, :] - pose.x) * inv_x[:, None]
            t1x = (self.bx1[ids][None, :] - pose.x) * inv_x[:, None]
            t0y = (self.by0[ids][None, :] - pose.y) * inv_y[:, None]
            t1y = (self.by1[ids][None, :] - pose.y) * inv_y[:, None]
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
        z0, z1 = self.bz0[box], self.bz1[box]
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
        hf = hc - np.take(self.rr, prow) * zin
        bz0, bz1 = np.take(self.bz0, b), np.take(self.bz1, b)
        front = (hf >= bz0) & (hf <= bz1)
        xf = np.take(lxf, q)
        hx = pose.x + zin * np.take(dirx, pcol)
        hy = pose.y + zin * np.take(diry, pcol)
        by0, bx0 = np.take(self.by0, b), np.take(self.bx0, b)
        u = np.where(xf, (hy - by0) / (np.take(self.by1, b) - by0),
                     (hx - bx0) / (np.take(self.bx1, b) - bx0))
        v = np.where(front, (bz1 - hf) / (bz1 - bz0), 0.5)
        ui = np.clip((u * _T).astype(np.int32), 0, _MASK)
        vi = np.clip((v * _T).astype(np.int32), 0, _MASK)
        texel.ravel()[pix] = np.take(self.btex, b) + vi * _T + ui
        ci = np.clip(np.floor((hy - plan.origin_y) / self.res).astype(np.int32) + 1, 0,
                     self.solid.shape[0] // self.wp - 1)
        cj = np.clip(np.floor((hx - plan.origin_x) / self.res).astype(np.int32) + 1, 0,
                     self.wp - 1)
        cell.ravel()[pix] = ci * self.wp + cj
        broom = np.take(self.broom, b)
        room.ravel()[pix] = np.where(broom == OUTSIDE, room.ravel()[pix], broom)
        depth.ravel()[pix] = zin
        surface.ravel()[pix] = np.where(np.take(self.blintel, b), DOOR, FURNITURE)
        shade.ravel()[pix] = np.where(front, np.where(xf, 0.95, 0.82), 1.08)

    # --- shading ---------------------------------------------------------------------------

    def render(self, pose: Pose, yaw_rate: float = 0.0) -> npt.NDArray[np.uint8]:
        """The (480, 640, 3) RGB image a camera at ``pose`` sees; ``yaw_rate`` (rad/s) blurs.

        Deterministic in (scene, condition, run seed, pose, yaw_rate)."""
        return self.shade(self.geometry(pose), pose, yaw_rate)

    def shade(self, geo: Geometry, pose: Pose, yaw_rate: float = 0.0) -> npt.NDArray[np.uint8]:
        """Light and expose a :class:`Geometry`: albedo x light x orientation, window and lamp
        emission (night windows: dark sky plus the mirrored room), distance fall-off and
        vignetting, white balance, sensor noise, auto-exposure gain (night), blur."""
        light = self.light
        albedo = np.take(self.atlas, geo.texel, axis=0)
        lum = np.take(self.base, geo.cell)
        if self.has_sun:
            lum = np.where(geo.surface == CEILING, lum, lum + np.take(self.sun, geo.cell))
        lum *= geo.shade
        if light.lamp_emission > 0 and self.lamp_emit:
            lamp_px = (geo.surface == CEILING) & (albedo[:, :, 0] > 0.99 * self.gain[0])
            lum = np.where(lamp_px, np.float32(light.lamp_emission), lum)
        if light.window_reflect > 0:  # a dark pane mirrors the lit room back
            lum = np.where(geo.surface == WINDOW, np.float32(light.window_radiance)
                           + np.float32(light.window_reflect) * lum, lum)
        else:
            lum = np.where(geo.surface == WINDOW, np.float32(light.window_radiance), lum)
        lum *= self.vignette
        lum /= np.float32(1.0) + np.float32(light.falloff) * geo.depth
        rnd = np.random.default_rng(_pose_seed(self.run_seed, pose))
        frame = self.noise[int(rnd.integers(len(self.noise)))]
        if rnd.random() < 0.5:
            frame = frame[::-1]
        lum *= np.float32(1.0 + 0.03 * rnd.standard_normal())
        albedo *= lum[:, :, None]
        albedo += frame
        if light.target_mean > 0:
            albedo *= np.float32(self._auto_gain(albedo))
        np.clip(albedo, 0, 255, out=albedo)
        out = albedo.astype(np.uint8)
        return lt.motion_blur(out, yaw_rate, float(self.fx), self.config.exposure_s)

    def _auto_gain(self, raw: F32) -> float:
        """Auto-exposure: the gain that brings the frame's mean (metered on a sparse grid of
        pixels) to the condition's target, within [1 / max_gain, max_gain]. It multiplies the
        sensor noise with the signal, so dark views come out noisier."""
        light = self.light
        metered = float(raw[::8, ::8].mean())
        gain = light.target_mean / max(metered, 1.0)
        return float(np.clip(gain, 1.0 / light.max_gain, light.max_gain))


def _window_open(u: npt.NDArray[np.floating[Any]]) -> npt.NDArray[np.bool_]:
    """Window panes along an exterior wall: 1.0 m of glass in every 2.5 m."""
    m = np.mod(u, 2.5)
    out: npt.NDArray[np.bool_] = (m > 0.75) & (m < 1.75)
    return out


def _lamp_pattern(x: npt.NDArray[np.floating[Any]],
                  y: npt.NDArray[np.floating[Any]]) -> npt.NDArray[np.bool_]:
    """Ceiling lamp panels: one square metre in every 3 m (x) by 2 m (y)."""
    out: npt.NDArray[np.bool_] = (np.floor(x).astype(np.int64) % 3 == 1) & (
        np.floor(y).astype(np.int64) % 2 == 0)
    return out


def encode_jpeg(rgb: npt.NDArray[np.uint8], quality: int = 85) -> bytes:
    """JPEG bytes of an RGB image (baseline JPEG with OpenCV's default 4:2:0 chroma
    subsampling; quality 85 gives 30-45 kB at 640x480 on the twin's images)."""
    ok, buf = cv2.imencode(".jpeg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("OpenCV could not encode the image as JPEG")
    return bytes(buf.tobytes())
