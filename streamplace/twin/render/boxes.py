"""Furniture boxes in the twin camera's view, painted over its walls, floor and ceiling.

Each image column's ray is slab-tested against the run's boxes (Kay and Kajiya 1986, "Ray
tracing complex scenes"); of the boxes it enters before its wall, the nearest
``CameraConfig.layers`` are kept and painted far to near as row spans, so that a nearer
box covers a farther one. The steps, in order: :meth:`BoxPainter.in_view` (a cheap cull of
the boxes around the view cone), :meth:`BoxPainter.slab_test`, :meth:`BoxPainter.nearest`
(the layers per column), :meth:`BoxPainter.layer_map` (which layer each pixel shows) and
the painting of those pixels into the :class:`~.geometry.Geometry` the camera filled.
Cells are those of the *padded* grid (:mod:`.camera`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from streamplace.cold import Pose
from streamplace.twin.plans.grid import OUTSIDE
from streamplace.twin.render.geometry import DOOR, FURNITURE, BoxArrays, CameraConfig, Geometry
from streamplace.twin.scene import textures as tx

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
I32 = npt.NDArray[np.int32]
I64 = npt.NDArray[np.int64]
Bools = npt.NDArray[np.bool_]

_T = tx.TEXTURE_SIZE
_MASK = _T - 1


class Rays(NamedTuple):
    """The map-frame direction of each image column's ray (forward + slope * right)."""

    x: F64  #: (W,)
    y: F64  #: (W,)


@dataclass(frozen=True)
class PaddedGrid:
    """Where the padded grid lies: plan cell (i, j) is padded cell (i + 1, j + 1)."""

    origin_x: float  #: map x of the corner of plan cell (0, 0)
    origin_y: float  #: map y of the corner of plan cell (0, 0)
    resolution: float  #: metres per cell
    height: int  #: padded rows (the plan's plus two)
    width: int  #: padded columns (the plan's plus two)


class Slab(NamedTuple):
    """The slab test of every column's ray (W rows) against the boxes in view (n columns)."""

    t_in: F64  #: (W, n) depth (metres forward) at which the ray enters the box's footprint
    t_out: F64  #: (W, n) at which it leaves it
    ok: Bools  #: (W, n) the ray enters the box in front of the camera and of the wall
    x_face: Bools  #: (W, n) it enters through a face of constant x


class Layers(NamedTuple):
    """The nearest ``k`` boxes hit per column, far to near."""

    box: I64  #: (W, k) box index
    t_in: F64  #: (W, k) entry, at least the near plane
    t_out: F64  #: (W, k)
    ok: Bools  #: (W, k) a real hit (False: a filler entry)
    x_face: Bools  #: (W, k)
    k: int


class Hits(NamedTuple):
    """The box surface each painted pixel shows (one entry per pixel)."""

    box: I64  #: box index
    depth: F64  #: perpendicular depth of the entry point, m
    height: F64  #: height of the pixel's ray at the entry, m
    front: Bools  #: the ray enters through a side face (else through the top or bottom)
    x_face: Bools  #: that face is one of constant x
    x: F64  #: map x of the entry point
    y: F64  #: map y of the entry point


@dataclass(frozen=True, eq=False)
class BoxPainter:
    """Paints a run's furniture boxes into the views of one camera."""

    boxes: BoxArrays
    config: CameraConfig
    grid: PaddedGrid
    col_slope: F64  #: (W,) each column's ray: forward + slope * right
    row_slope: F64  #: (H,) each row's ray: down by slope per metre forward
    cy: float  #: principal point row
    fy: float  #: focal length in pixel rows

    def paint(self, pose: Pose, rays: Rays, wall_depth: F64, out: Geometry) -> None:
        """Draw the boxes seen from ``pose`` in front of the walls at ``wall_depth`` (per
        column) into the buffers of ``out``, in place."""
        if not self.boxes.size:
            return
        ids = self.in_view(pose, wall_depth)
        if ids.size == 0:
            return
        layers = self.nearest(self.slab_test(pose, rays, ids, wall_depth), ids)
        layer = self.layer_map(layers)
        pix = np.flatnonzero(layer.ravel() >= 0)
        if pix.size == 0:
            return
        hits = self.hits(pose, rays, layers, layer, pix)
        _paint(out, pix, self._texels(hits), self._cells(hits), hits, self.boxes)

    def in_view(self, pose: Pose, wall_depth: F64) -> I64:
        """Indices of the boxes that may show: around the view cone, before the walls."""
        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        boxes = self.boxes
        rel_x, rel_y = boxes.cx - pose.x, boxes.cy - pose.y
        fwd = rel_x * c + rel_y * s
        side = rel_x * s - rel_y * c
        reach = float(wall_depth.max()) + 1.0
        slope = float(self.col_slope[-1])
        keep = (
            (fwd > -boxes.radius)
            & (fwd < reach + boxes.radius)
            & (np.abs(side) < slope * np.maximum(fwd, 0) + boxes.radius * 1.5)
        )
        return np.flatnonzero(keep)

    def slab_test(self, pose: Pose, rays: Rays, ids: I64, wall_depth: F64) -> Slab:
        """Entry and exit of every column's ray through the footprints of boxes ``ids``."""
        boxes = self.boxes
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_x = 1.0 / np.where(rays.x == 0, 1e-12, rays.x)
            inv_y = 1.0 / np.where(rays.y == 0, 1e-12, rays.y)
            t0x = (boxes.x0[ids][None, :] - pose.x) * inv_x[:, None]
            t1x = (boxes.x1[ids][None, :] - pose.x) * inv_x[:, None]
            t0y = (boxes.y0[ids][None, :] - pose.y) * inv_y[:, None]
            t1y = (boxes.y1[ids][None, :] - pose.y) * inv_y[:, None]
        tminx, tmaxx = np.minimum(t0x, t1x), np.maximum(t0x, t1x)
        tminy, tmaxy = np.minimum(t0y, t1y), np.maximum(t0y, t1y)
        t_in = np.maximum(tminx, tminy)
        t_out = np.minimum(tmaxx, tmaxy)
        near = self.config.near
        ok = (t_in < t_out) & (t_out > near) & (t_in < wall_depth[:, None] - 1e-3)
        return Slab(t_in, t_out, ok, tminx >= tminy)

    def nearest(self, slab: Slab, ids: I64) -> Layers:
        """The ``layers`` nearest hits per column, ordered far to near."""
        cfg = self.config
        t_key = np.where(slab.ok, slab.t_in, np.inf)
        k = min(cfg.layers, ids.size)
        if ids.size > k:
            near = np.argpartition(t_key, k - 1, axis=1)[:, :k]
        else:
            near = np.broadcast_to(np.arange(ids.size), (t_key.shape[0], ids.size))
        cols = np.arange(t_key.shape[0])[:, None]
        order = np.argsort(-t_key[cols, near], axis=1)  # far to near
        near = near[cols, order]
        return Layers(
            box=ids[near],
            t_in=np.maximum(slab.t_in[cols, near], cfg.near),
            t_out=slab.t_out[cols, near],
            ok=slab.ok[cols, near],
            x_face=slab.x_face[cols, near],
            k=k,
        )

    def row_spans(self, layers: Layers) -> tuple[I32, I32]:
        """First and last image row of each layer's box per column (clipped to -1..H; a
        filler entry starts below the image and ends above it)."""
        cfg = self.config
        hc = cfg.camera_height
        z0, z1 = self.boxes.z0[layers.box], self.boxes.z1[layers.box]
        lt_in, lt_out = layers.t_in, layers.t_out
        with np.errstate(divide="ignore", invalid="ignore"):
            rr_top = np.where(z1 < hc, (hc - z1) / lt_out, (hc - z1) / lt_in)
            rr_bot = np.where(z0 < hc, (hc - z0) / lt_in, (hc - z0) / lt_out)
        r_top = np.ceil(self.cy + self.fy * rr_top)
        r_bot = np.floor(self.cy + self.fy * rr_bot)
        # a filler entry (not ok) spans no row: it starts below the image and ends above it
        # (its rows may be NaN: a ray that misses the box has no entry or exit)
        r_top = np.where(layers.ok, r_top, cfg.height).clip(-1, cfg.height).astype(np.int32)
        r_bot = np.where(layers.ok, r_bot, -1).clip(-1, cfg.height).astype(np.int32)
        return r_top, r_bot

    def layer_map(self, layers: Layers) -> npt.NDArray[np.int8]:
        """(H, W) the layer each pixel shows, -1 where no box; nearer layers paint last."""
        cfg = self.config
        r_top, r_bot = self.row_spans(layers)
        layer = np.full((cfg.height, cfg.width), -1, np.int8)
        rows = np.arange(cfg.height, dtype=np.int32)[:, None]
        for j in range(layers.k):
            valid = layers.ok[:, j]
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
        return layer

    def hits(
        self, pose: Pose, rays: Rays, layers: Layers, layer: npt.NDArray[np.int8], pix: I64
    ) -> Hits:
        """Where on its box each pixel ``pix`` (flat indices with a layer) lands."""
        width, k = self.config.width, layers.k
        prow = pix // width
        pcol = pix % width
        q = pcol * k + layer.ravel()[pix].astype(np.int64)
        box = np.take(layers.box, q)
        zin = np.take(layers.t_in, q)
        hf = self.config.camera_height - np.take(self.row_slope, prow) * zin
        front = (hf >= np.take(self.boxes.z0, box)) & (hf <= np.take(self.boxes.z1, box))
        hx = pose.x + zin * np.take(rays.x, pcol)
        hy = pose.y + zin * np.take(rays.y, pcol)
        return Hits(box, zin, hf, front, np.take(layers.x_face, q), hx, hy)

    def _texels(self, hits: Hits) -> I32:
        """Atlas texels: the box's texture stretched over the face hit (u across, v down;
        the middle row on a top or bottom face)."""
        boxes, b = self.boxes, hits.box
        bz0, bz1 = np.take(boxes.z0, b), np.take(boxes.z1, b)
        by0, bx0 = np.take(boxes.y0, b), np.take(boxes.x0, b)
        u = np.where(
            hits.x_face,
            (hits.y - by0) / (np.take(boxes.y1, b) - by0),
            (hits.x - bx0) / (np.take(boxes.x1, b) - bx0),
        )
        v = np.where(hits.front, (bz1 - hits.height) / (bz1 - bz0), 0.5)
        ui = np.clip((u * _T).astype(np.int32), 0, _MASK)
        vi = np.clip((v * _T).astype(np.int32), 0, _MASK)
        texel: I32 = np.take(boxes.texel, b) + vi * _T + ui
        return texel

    def _cells(self, hits: Hits) -> I32:
        """Padded cells of the entry points."""
        grid = self.grid
        ci = np.clip(
            np.floor((hits.y - grid.origin_y) / grid.resolution).astype(np.int32) + 1,
            0,
            grid.height - 1,
        )
        cj = np.clip(
            np.floor((hits.x - grid.origin_x) / grid.resolution).astype(np.int32) + 1,
            0,
            grid.width - 1,
        )
        cell: I32 = ci * grid.width + cj
        return cell


def _paint(out: Geometry, pix: I64, texel: I32, cell: I32, hits: Hits, boxes: BoxArrays) -> None:
    """Write the box surfaces ``hits`` into the flat pixels ``pix`` of ``out``; a door
    lintel counts as a door, a box outside every room keeps the room seen before."""
    b = hits.box
    out.texel.ravel()[pix] = texel
    out.cell.ravel()[pix] = cell
    broom = np.take(boxes.room, b)
    out.room.ravel()[pix] = np.where(broom == OUTSIDE, out.room.ravel()[pix], broom)
    out.depth.ravel()[pix] = hits.depth
    out.surface.ravel()[pix] = np.where(np.take(boxes.lintel, b), DOOR, FURNITURE)
    out.shade.ravel()[pix] = np.where(hits.front, np.where(hits.x_face, 0.95, 0.82), 1.08)
