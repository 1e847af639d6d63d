"""The novelty of a frame, and the likelihood exponent it gives.

How new a frame is, beside its predecessor in the drive, is what the ``discounted``
observation model (:mod:`streamplace.temporal.observation`) weighs its evidence by: a
tempered ("power") likelihood, the standard way to discount dependent evidence.

- :data:`NOVELTY_FEATURES`: the three features, in column order;
- :func:`novelty_features`: one frame's, as a replay meets it; :func:`novelty_of_rows`: N
  consecutive frames' at once (a training set); :func:`heading_change`;
- :class:`Novelty`: the exponent ``w = floor + (1 - floor)(1 - exp(-z))`` of a frame's
  features, ``z = c / image_scale + m / metres_scale + a / radians_scale`` with ``c`` the
  mean absolute change of its tiny image from the previous frame's (0..255 divided by 255),
  ``m`` the odometry distance and ``a`` the absolute heading change since the previous frame
  (a term dropped when its feature is unknown, NaN, or its scale None).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from streamplace.temporal._checks import FloatArray, optional_scale, unit_probability

#: The per-frame novelty features, in column order: tiny-image change (mean |difference|
#: from the previous frame's tiny image, divided by 255), odometry metres and radians since
#: the previous frame. NaN: unknown (a drive's first frame is all ``inf``: wholly new).
NOVELTY_FEATURES = ("image_change", "metres", "radians")


@dataclass(frozen=True)
class Novelty:
    """The likelihood exponent ``w = floor + (1 - floor)(1 - exp(-z))`` of a frame, with
    ``z = image_change / image_scale + metres / metres_scale + radians / radians_scale``
    (a term dropped when its feature is NaN or its scale None)."""

    image_scale: float | None = 0.05
    metres_scale: float | None = None
    radians_scale: float | None = None
    floor: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "image_scale", optional_scale(self.image_scale, "image_scale"))
        object.__setattr__(self, "metres_scale", optional_scale(self.metres_scale, "metres_scale"))
        object.__setattr__(
            self, "radians_scale", optional_scale(self.radians_scale, "radians_scale")
        )
        object.__setattr__(self, "floor", unit_probability(self.floor, "floor"))

    def weight(self, novelty: FloatArray | None) -> float:
        """The exponent for one frame's features (1 when they are None: nothing known)."""
        if novelty is None:
            return 1.0
        z = 0.0
        known = False
        for value, scale in zip(
            novelty, (self.image_scale, self.metres_scale, self.radians_scale), strict=True
        ):
            if scale is not None and not math.isnan(float(value)):
                z += float(value) / scale
                known = True
        if not known:
            return 1.0
        return self.floor + (1.0 - self.floor) * -math.expm1(-z)

    def weights(self, novelty: ArrayLike) -> FloatArray:
        """The exponents of (N, 3) features."""
        rows = np.asarray(novelty, dtype=np.float64)
        return np.array([self.weight(row) for row in rows], dtype=np.float64)


def novelty_features(
    tiny: FloatArray | NDArray[np.float32] | None,
    previous_tiny: FloatArray | NDArray[np.float32] | None,
    metres: float | None,
    radians: float | None,
) -> FloatArray:
    """One frame's (3,) novelty features (:data:`NOVELTY_FEATURES`); ``inf`` for the image
    change when there is no previous tiny image (a drive's first frame), NaN where unknown."""
    if tiny is None:
        change = math.nan
    elif previous_tiny is None:
        change = math.inf
    else:
        diff = np.abs(np.asarray(tiny, dtype=np.float64) - np.asarray(previous_tiny, np.float64))
        change = float(diff.mean()) / 255.0
    return np.array(
        [
            change,
            math.nan if metres is None else float(metres),
            math.nan if radians is None else float(radians),
        ],
        dtype=np.float64,
    )


def novelty_of_rows(
    tiny_rows: ArrayLike,
    odometry_xy: ArrayLike | None,
    sequence_starts: ArrayLike,
    yaw: ArrayLike | None = None,
) -> FloatArray:
    """(N, 3) novelty features of N consecutive frames in batch (e.g. a training set):
    ``tiny_rows`` (N, ...) tiny images, 0..255; ``odometry_xy`` (N, 2) positions (NaN or
    None: unknown); ``yaw`` (N,) headings (None: unknown); ``sequence_starts`` the rows
    where a drive starts (row 0 always does), whose image change is ``inf`` and odometry
    unknown, as :func:`novelty_features` gives a drive's first frame."""
    rows = np.asarray(tiny_rows, dtype=np.float64)
    n = rows.shape[0]
    flat = rows.reshape(n, -1)
    out = np.full((n, 3), np.nan, dtype=np.float64)
    if n == 0:
        return out
    out[0, 0] = math.inf
    out[1:, 0] = np.abs(np.diff(flat, axis=0)).mean(axis=1) / 255.0
    if odometry_xy is not None:
        xy = np.asarray(odometry_xy, dtype=np.float64).reshape(n, 2)
        out[1:, 1] = np.hypot(*np.diff(xy, axis=0).T)
    if yaw is not None:
        h = np.asarray(yaw, dtype=np.float64).reshape(n)
        out[1:, 2] = np.abs((np.diff(h) + math.pi) % (2.0 * math.pi) - math.pi)
    starts = np.asarray(sequence_starts, dtype=np.int64).reshape(-1)
    starts = starts[(starts >= 0) & (starts < n)]
    out[starts, 0] = math.inf
    out[starts, 1:] = np.nan
    return out


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def heading_change(yaw: float, previous_yaw: float) -> float:
    """``|yaw - previous_yaw|`` wrapped to [0, pi]."""
    return abs(wrap_angle(yaw - previous_yaw))
