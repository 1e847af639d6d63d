"""Illumination of the twin: COLD's three conditions, sensor noise and motion blur.

COLD records every path under cloudy, sunny and night conditions (Ullah et al. 2007; thesis
figure 2.1a shows how much the same room changes): cloudy light is diffuse and even; sunny
light comes through the windows as bright patches with hard shadows and clips the sensor;
at night the rooms are lit by the ceiling lamps only, dimmer than daylight but evenly enough
that walls, furniture and doors stay clearly visible; the windows are dark but mirror the lit
room; the camera's auto-exposure moves its gain (within a limit) toward a target brightness
below the day's, and the gain shows as strong noise. The camera also blurs horizontally
while the robot turns in place.

All maps are on the floor plan's grid and computed once per renderer; per frame the
renderer looks them up by the cell each pixel sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.errors import UsageError

FloatGrid = npt.NDArray[np.float32]


@dataclass(frozen=True)
class Illumination:
    """Parameters of one lighting condition."""

    ambient: float  # diffuse light everywhere (fraction of full exposure)
    window_gain: float  # extra light near windows, decaying over window_reach metres
    window_reach: float  # metres over which window light fades into a room
    window_radiance: float  # brightness of a window pane seen directly (>1 clips)
    lamp_gain: float  # light from ceiling lamps (night)
    lamp_emission: float  # brightness of a lamp panel seen directly
    sun_gain: float  # extra light in sun patches on the floor (sunny)
    tint: tuple[float, float, float]  # white balance of the light, RGB
    exposure: float  # camera gain applied before clipping
    noise_sigma: float  # sensor noise std in 8-bit units
    falloff: float  # 1 / (1 + falloff * depth) darkening with distance
    window_reflect: float = 0.0  # fraction of the room's light a dark pane mirrors back
    target_mean: float = 0.0  # auto-exposure: 8-bit mean the gain aims for (0: fixed gain)
    max_gain: float = 1.0  # auto-exposure: largest gain the camera may apply


ILLUMINATIONS: dict[str, Illumination] = {
    # Overcast: even light, windows bright but not blinding, little noise.
    "cloudy": Illumination(0.78, 0.30, 2.5, 1.1, 0.0, 0.9, 0.0, (0.96, 1.0, 1.05), 1.0, 2.0, 0.025),
    # Sun: brighter overall, windows and sun patches clip, warm light, hard-edged patches.
    "sunny": Illumination(0.85, 0.55, 3.0, 2.6, 0.0, 0.9, 1.6, (1.06, 1.0, 0.90), 1.2, 2.0, 0.02),
    # Night: the building's lamps on, fairly even light in rooms and corridors; windows show
    # a dark sky with the lit room mirrored in the glass; warm light; the camera's
    # auto-exposure raises the gain toward a (lower than daylight) target, amplifying noise.
    "night": Illumination(
        0.40,
        0.0,
        1.0,
        0.06,
        0.35,
        1.1,
        0.0,
        (1.10, 0.97, 0.78),
        0.6,
        4.5,
        0.04,
        window_reflect=0.40,
        target_mean=52.0,
        max_gain=2.0,
    ),
}


def illumination(condition: str) -> Illumination:
    """The parameters of ``condition``; raise :class:`UsageError` for an unknown one."""
    try:
        return ILLUMINATIONS[condition]
    except KeyError:
        names = ", ".join(sorted(ILLUMINATIONS))
        raise UsageError(f"lighting condition {condition!r} is not one of {names}") from None


def base_light(
    free: npt.NDArray[np.bool_],
    windows: npt.NDArray[np.bool_],
    lamps: npt.NDArray[np.bool_],
    resolution: float,
    light: Illumination,
) -> FloatGrid:
    """Light reaching each cell: ambient, plus window light fading with the distance to the
    nearest window cell, plus ceiling lamps blurred over about 1.5 m (all on the plan grid)."""
    out = np.full(free.shape, light.ambient, np.float32)
    if light.window_gain > 0 and windows.any():
        dist = cv2.distanceTransform((~windows).astype(np.uint8), cv2.DIST_L2, 5) * resolution
        out += light.window_gain * np.exp(-dist / light.window_reach).astype(np.float32)
    if light.lamp_gain > 0 and lamps.any():
        sigma = 1.5 / resolution
        spread = cv2.GaussianBlur(lamps.astype(np.float32), (0, 0), sigma)
        peak = float(spread.max()) or 1.0
        out += light.lamp_gain * np.minimum(spread / (0.6 * peak), 1.3).astype(np.float32)
    return out


def sun_patches(
    free: npt.NDArray[np.bool_],
    glass: npt.NDArray[np.bool_],
    blockers: npt.NDArray[np.bool_],
    resolution: float,
    azimuth: float,
    elevation: float = 0.6,
    sill: float = 0.85,
    top: float = 2.2,
) -> FloatGrid:
    """Cells lit by direct sun: those whose line toward the sun leaves the room through a
    glass cell, between the heights of the window's sill and top; ``blockers`` (walls and
    furniture) cast hard shadows. A planar version of shadow rays (Whitted 1980)."""
    h, w = free.shape
    ii, jj = np.nonzero(free)
    lit = np.zeros(ii.shape, bool)
    alive = np.ones(ii.shape, bool)
    ux, uy = np.cos(azimuth), np.sin(azimuth)
    d_near, d_far = sill / np.tan(elevation), top / np.tan(elevation)
    step = 0.5 * resolution
    for d in np.arange(step, d_far + step, step):
        r = np.floor(ii + 0.5 + uy * d / resolution).astype(np.int64)
        c = np.floor(jj + 0.5 + ux * d / resolution).astype(np.int64)
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        r, c = np.clip(r, 0, h - 1), np.clip(c, 0, w - 1)
        through = alive & inside & glass[r, c]
        if d >= d_near:
            lit |= through
        alive &= inside & ~blockers[r, c] & ~glass[r, c]
    out = np.zeros((h, w), np.float32)
    out[ii[lit], jj[lit]] = 1.0
    return out


def noise_pool(
    shape: tuple[int, int, int], sigma: float, seed: int, size: int = 3
) -> npt.NDArray[np.float32]:
    """Frames of Gaussian sensor noise (8-bit units), drawn once; a frame picks one and may
    flip it, which keeps per-frame noise cheap and still deterministic."""
    rng = np.random.default_rng(seed)
    pool = rng.standard_normal((size, *shape), dtype=np.float32)
    pool *= np.float32(sigma)
    return pool


def motion_blur(
    rgb: npt.NDArray[np.uint8], yaw_rate: float, focal: float, exposure_s: float = 0.04
) -> npt.NDArray[np.uint8]:
    """Horizontal box blur over the pixels the image sweeps during the exposure while
    turning at ``yaw_rate`` rad/s: length ``|yaw_rate| * exposure * focal`` pixels."""
    length = round(abs(yaw_rate) * exposure_s * focal)
    if length < 2:
        return rgb
    return np.asarray(cv2.blur(rgb, (length, 1)), np.uint8)
