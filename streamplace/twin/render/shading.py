"""Shading: light and expose the twin camera's :class:`~streamplace.twin.render.camera.Geometry`.

Each pixel's colour is its texture's albedo times the light reaching its cell (ambient,
window light, ceiling lamps, sun patches: :mod:`streamplace.twin.render.lighting`) times its
orientation shading, with window and lamp panels emitting their own light, a fall-off with
distance and a vignette; then the sensor: white balance, noise, auto-exposure at night
(thesis figure 2.1a: COLD's night frames are darker and noisier) and motion blur while the
robot turns. The condition changes only this stage, never the geometry.
"""

from __future__ import annotations

import struct

import numpy as np
import numpy.typing as npt

from streamplace.cold import Pose
from streamplace.twin.render import lighting as lt
from streamplace.twin.render.camera import Camera
from streamplace.twin.render.geometry import CEILING, EXTERIOR, WINDOW, Geometry, window_open
from streamplace.twin.scene import textures as tx
from streamplace.twin.scene.build import Scene
from streamplace.twin.scene.variation import RunChanges

F32 = npt.NDArray[np.float32]

_TT = tx.TEXTURE_SIZE * tx.TEXTURE_SIZE


def _pose_seed(run_seed: int, pose: Pose) -> int:
    packed = struct.pack("<qddd", run_seed, float(pose.x), float(pose.y), float(pose.yaw))
    return tx.stable_seed(packed.hex())


class Shader:
    """Lights views of ``scene`` seen by ``camera`` under ``light``, for run ``run_seed``."""

    def __init__(
        self,
        scene: Scene,
        camera: Camera,
        changes: RunChanges,
        light: lt.Illumination,
        run_seed: int,
        condition: str,
    ) -> None:
        self.camera = camera
        self.light = light
        self.run_seed = int(run_seed)
        cfg = camera.config
        plan = scene.plan
        h, w = plan.shape
        # Texture atlas: the scene's textures and one black texture for the void.
        atlas = np.concatenate(
            [*(t.reshape(_TT, 3) for t in scene.textures), np.zeros((_TT, 3), np.float32)]
        )
        self.atlas = np.ascontiguousarray(atlas, np.float32)
        # Light per padded cell.
        free = np.zeros((h + 2, w + 2), bool)
        free[1:-1, 1:-1] = plan.free()
        solid = camera.solid.reshape(h + 2, w + 2)
        mat = camera.material.reshape(h + 2, w + 2)
        # Window glass: exterior wall cells where the window pattern is open.
        open_x = window_open(camera.cell_x)[None, :]
        open_y = window_open(camera.cell_y)[:, None]
        glass = (mat == EXTERIOR) & solid & (open_x | open_y)
        lamps = free & camera.lamps  # ceiling lamp panels, inside rooms
        self.base = lt.base_light(free, glass, lamps, plan.resolution, light).ravel()
        if light.sun_gain > 0:
            blockers = solid.copy()
            for box in changes.boxes:
                if box.z0 < 1.0 and box.z1 > 0.3 and box.kind != "lintel":
                    i0, j0 = plan.cell_of(box.x0, box.y0)
                    i1, j1 = plan.cell_of(box.x1, box.y1)
                    blockers[max(i0 + 1, 0) : i1 + 2, max(j0 + 1, 0) : j1 + 2] = True
            sun = lt.sun_patches(free, glass, blockers, plan.resolution, changes.sun_azimuth)
            self.sun = (sun * light.sun_gain).ravel()
        else:
            self.sun = np.zeros((h + 2) * (w + 2), np.float32)
        yy, xx = np.mgrid[0 : cfg.height, 0 : cfg.width].astype(np.float32)
        cx, cy = camera.cx, camera.cy
        r2 = ((xx - cx) / cx) ** 2 + ((yy - cy) / cy) ** 2
        self.vignette = (1.0 - 0.18 * r2).astype(np.float32)
        gain = np.asarray(light.tint, np.float32) * np.float32(255.0 * light.exposure)
        self.gain = gain
        self.atlas *= gain[None, :]  # white balance and exposure folded into the albedo
        self.has_sun = bool(self.sun.any())
        self.noise = lt.noise_pool(
            (cfg.height, cfg.width, 3),
            light.noise_sigma,
            tx.stable_seed(self.run_seed, condition, "noise"),
        )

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
        if light.lamp_emission > 0:
            lamp_px = (geo.surface == CEILING) & (albedo[:, :, 0] > 0.99 * self.gain[0])
            lum = np.where(lamp_px, np.float32(light.lamp_emission), lum)
        if light.window_reflect > 0:  # a dark pane mirrors the lit room back
            lum = np.where(
                geo.surface == WINDOW,
                np.float32(light.window_radiance) + np.float32(light.window_reflect) * lum,
                lum,
            )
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
        return lt.motion_blur(out, yaw_rate, float(self.camera.fx), self.camera.config.exposure_s)

    def _auto_gain(self, raw: F32) -> float:
        """Auto-exposure: the gain that brings the frame's mean (metered on a sparse grid of
        pixels) to the condition's target, within [1 / max_gain, max_gain]. It multiplies the
        sensor noise with the signal, so dark views come out noisier."""
        light = self.light
        metered = float(raw[::8, ::8].mean())
        gain = light.target_mean / max(metered, 1.0)
        return float(np.clip(gain, 1.0 / light.max_gain, light.max_gain))
