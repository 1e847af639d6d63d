"""How learnable a twin is: 1-nearest-neighbour on normalized tiny images.

The thesis's preprocessing (section 3.3): grey levels Y = 0.299 R + 0.587 G + 0.114 B, a
32x24 tiny image (area averaging), then local normalization (per-image mean and standard
deviation). A 1-NN classifier on those vectors, trained on one drive and tested on another,
is the cheapest check that rooms are recognisable across drives and light, yet not
trivially so (COLD's per-frame rates are 70-90%, thesis table 5.2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.twin.job import RenderJob
from streamplace.twin.plans.building import turn
from streamplace.twin.render.renderer import Renderer
from streamplace.twin.scene.build import build_scene

F32 = npt.NDArray[np.float32]


def normalized_tiny_vector(rgb: npt.NDArray[np.uint8]) -> F32:
    """The locally normalized 32x24 grey tiny image of an RGB frame, as a 768-vector.

    Not the classifier's :func:`~streamplace.classifier.features.tiny_image`, which decodes
    a JPEG into an un-normalized (24, 32) float image: this one takes a rendered RGB array,
    rounds its grey levels to bytes (OpenCV's conversion and area averaging) and normalizes
    in float32."""
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    t = cv2.resize(grey, (32, 24), interpolation=cv2.INTER_AREA).astype(np.float32).ravel()
    out: F32 = (t - t.mean()) / (t.std() + 1e-6)
    return out


def tiny_images(job: RenderJob, condition: str, every: int) -> tuple[F32, list[str]]:
    """Tiny images and labels of every ``every``-th frame of ``job`` rendered under
    ``condition`` (the job's plan, path and run changes)."""
    renderer = Renderer(build_scene(job.plan, keep_free=job.keep_free), condition, job.run_seed)
    frames = job.frames[::every]
    x = np.stack(
        [
            normalized_tiny_vector(renderer.render(turn(f.pose, -job.rotation), f.yaw_rate))
            for f in frames
        ]
    )
    return x, [f.label for f in frames]


@dataclass(frozen=True)
class Score:
    """A 1-NN result on the test frames whose room the training frames also show."""

    accuracy: float
    majority: float  #: the rate of always answering the commonest test room
    frames: int


def nearest_neighbour(train: tuple[F32, Sequence[str]], test: tuple[F32, Sequence[str]]) -> Score:
    """1-NN (Euclidean) from ``train`` to ``test``, on the rooms both hold."""
    xa, ya = train[0], np.array(train[1])
    xb, yb = test[0], np.array(test[1])
    common = np.isin(yb, np.unique(ya))
    xb, yb = xb[common], yb[common]
    if len(yb) == 0:
        raise ValueError("the test frames share no room with the training frames")
    d = (xb**2).sum(1)[:, None] - 2 * xb @ xa.T + (xa**2).sum(1)[None, :]
    predicted = ya[np.argmin(d, axis=1)]
    _, counts = np.unique(yb, return_counts=True)
    return Score(
        accuracy=float((predicted == yb).mean()),
        majority=float(counts.max() / len(yb)),
        frames=len(yb),
    )
