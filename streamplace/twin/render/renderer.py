"""The twin's renderer: RGB camera frames of a :class:`~streamplace.twin.scene.build.Scene`.

Three stages, one module each: the run-to-run changes of the scene
(:mod:`streamplace.twin.scene.variation`: moved chairs, closed doors, people; thesis figure
2.1b), the camera's per-pixel geometry (:mod:`streamplace.twin.render.camera`: COLD's 640x480
pinhole camera at robot height, ray cast through the floor plan) and the shading
(:mod:`streamplace.twin.render.shading`: the light of the condition, the sensor). The condition
changes only the shading; the run seed the changes; the geometry follows from both the
scene and the changes.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.cold import Pose
from streamplace.twin.render import lighting as lt
from streamplace.twin.render.camera import Camera
from streamplace.twin.render.geometry import (
    CEILING,
    DOOR,
    FLOOR,
    FURNITURE,
    WALL,
    WINDOW,
    CameraConfig,
    Geometry,
)
from streamplace.twin.render.shading import Shader
from streamplace.twin.scene.build import Scene
from streamplace.twin.scene.variation import RunChanges, RunConfig, vary_run

__all__ = [
    "CEILING",
    "DOOR",
    "FLOOR",
    "FURNITURE",
    "WALL",
    "WINDOW",
    "CameraConfig",
    "Geometry",
    "Renderer",
    "RunConfig",
    "encode_jpeg",
]


class Renderer:
    """Renders RGB views of ``scene`` under ``condition`` for the run ``run_seed``.

    ``light`` replaces the condition's :class:`~streamplace.twin.render.lighting.Illumination`
    (for experiments); ``run`` sets how much runs differ."""

    def __init__(
        self,
        scene: Scene,
        condition: str,
        run_seed: int,
        config: CameraConfig | None = None,
        *,
        run: RunConfig | None = None,
        light: lt.Illumination | None = None,
    ) -> None:
        self.scene = scene
        self.condition = condition
        self.run_seed = int(run_seed)
        illumination = light if light is not None else lt.illumination(condition)
        self.changes: RunChanges = vary_run(scene, self.run_seed, run)
        self.camera = Camera(scene, self.changes, config)
        self.shader = Shader(
            scene, self.camera, self.changes, illumination, self.run_seed, condition
        )

    @property
    def light(self) -> lt.Illumination:
        return self.shader.light

    def render(self, pose: Pose, yaw_rate: float = 0.0) -> npt.NDArray[np.uint8]:
        """The (480, 640, 3) RGB image a camera at ``pose`` sees; ``yaw_rate`` (rad/s) blurs.

        Deterministic in (scene, condition, run seed, pose, yaw_rate)."""
        return self.shader.shade(self.camera.geometry(pose), pose, yaw_rate)

    def geometry(self, pose: Pose) -> Geometry:
        """Per-pixel depth, room, surface class, texel and cell of the view from ``pose``."""
        return self.camera.geometry(pose)

    def shade(self, geo: Geometry, pose: Pose, yaw_rate: float = 0.0) -> npt.NDArray[np.uint8]:
        """Light and expose a :class:`Geometry` seen from ``pose``."""
        return self.shader.shade(geo, pose, yaw_rate)


def encode_jpeg(rgb: npt.NDArray[np.uint8], quality: int = 85) -> bytes:
    """JPEG bytes of an RGB image (baseline JPEG with OpenCV's default 4:2:0 chroma
    subsampling; quality 85 gives 30-45 kB at 640x480 on the twin's images)."""
    ok, buf = cv2.imencode(
        ".jpeg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
    )
    if not ok:
        raise ValueError("OpenCV could not encode the image as JPEG")
    return bytes(buf.tobytes())
