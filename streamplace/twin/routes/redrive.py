"""Another run along a real path: the same route, driven on another day.

COLD records each sequence several times (``cloudy1``, ``cloudy2`` ...): the robot follows
the same route, but never along exactly the same line nor at the same pace (Ullah et al.
2007; thesis section 2.2). Run 1 of a twin of a real label file is the recorded drive
itself; run K >= 2 is derived from it, deterministically from a seed:

- a smooth lateral offset of at most :attr:`DriveConfig.max_offset` (about 0.3 m), a sum of
  a few sinusoids over the distance driven, along the normal of the path's direction;
- a smooth heading change of a few degrees;
- a varied pace: each interval between frames is stretched by a smooth factor, so the
  whole run takes longer or shorter, and it starts later (another day, another hour).

Each frame keeps its label. Where the offset would put a pose outside its labelled room or
off free floor (near doors and walls), the offset shrinks there, smoothly, down to none.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from streamplace.cold import ColdFrame, Pose

F64 = npt.NDArray[np.float64]

#: Runs of one sequence start this far apart (so that several runs pack into one log), ns.
RUN_GAP_NS = 2 * 3_600 * 1_000_000_000

#: Whether a map-frame pose with a label is acceptable (inside that room, on free floor).
PoseCheck = Callable[[Pose, str], bool]


@dataclass(frozen=True)
class DriveConfig:
    """How far another run strays from the recorded one."""

    max_offset: float = 0.3  # metres, largest lateral offset from the recorded path
    offset_waves: tuple[float, float] = (4.0, 15.0)  # wavelengths of the offset, metres
    max_heading_deg: float = 4.0  # largest heading change, degrees
    heading_period_s: tuple[float, float] = (6.0, 20.0)  # periods of the heading change, s
    pace: tuple[float, float] = (0.8, 1.25)  # range of the stretch of each interval
    pace_period_s: tuple[float, float] = (20.0, 60.0)  # periods of the pace change, s
    run_gap_ns: int = RUN_GAP_NS  # run K starts (K - 1) times this later
    tangent_reach: float = 0.5  # metres either side over which the path direction is taken
    shrink_steps: tuple[float, ...] = (1.0, 0.75, 0.5, 0.25, 0.0)  # offset scales tried
    smooth_frames: int = 5  # the scale is the minimum over this many frames either side


@dataclass(frozen=True)
class RedrivenRun:
    """One run along a recorded path: per frame its capture time and map-frame pose."""

    stamps_ns: npt.NDArray[np.int64]
    poses: F64  #: (N, 3) x, y, yaw in the map frame
    offsets: F64  #: (N,) lateral offset actually applied, metres (for checks)


def _waves(rng: np.random.Generator, t: F64, periods: tuple[float, float], n: int = 3) -> F64:
    """A smooth random signal of ``t`` in [-1, 1]: ``n`` sinusoids of periods in ``periods``."""
    out = np.zeros_like(t)
    for _ in range(n):
        period = float(rng.uniform(*periods))
        phase = float(rng.uniform(0.0, 2 * np.pi))
        out += float(rng.uniform(0.5, 1.0)) * np.sin(2 * np.pi * t / period + phase)
    peak = float(np.abs(out).max()) if len(out) else 0.0
    return out / peak if peak > 0 else out


def arc_length(xy: F64) -> F64:
    """Distance driven up to each pose, metres (0 at the first)."""
    step = np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(step)])


def path_normals(xy: F64, s: F64, reach: float, yaw: F64) -> F64:
    """(N, 2) unit normals (to the left) of the path's direction at each pose, the
    direction taken between the poses ``reach`` metres before and after along the path;
    the robot's heading where the path does not move over that stretch."""
    lo = np.searchsorted(s, s - reach, side="left")
    hi = np.clip(np.searchsorted(s, s + reach, side="right") - 1, 0, len(s) - 1)
    d = xy[hi] - xy[lo]
    norm = np.hypot(d[:, 0], d[:, 1])
    still = norm < 1e-6
    d[still] = np.stack([np.cos(yaw[still]), np.sin(yaw[still])], axis=1)
    norm[still] = 1.0
    d /= norm[:, None]
    return np.stack([-d[:, 1], d[:, 0]], axis=1)


def redrive(
    frames: Sequence[ColdFrame],
    run: int,
    seed: Sequence[int],
    fits: PoseCheck,
    config: DriveConfig | None = None,
) -> RedrivenRun:
    """Run ``run`` (>= 2) along the recorded ``frames``; deterministic in ``seed``.

    ``fits(pose, label)`` says whether a pose may carry the frame's label (in that room, on
    free floor); the offset shrinks where it would not."""
    if run < 2:
        raise ValueError("run 1 is the recorded drive itself; redrive makes runs 2, 3 ...")
    cfg = config if config is not None else DriveConfig()
    rng = np.random.default_rng([*seed, run])
    stamps = np.array([f.stamp_ns for f in frames], dtype=np.int64)
    real = np.array([list(f.pose) for f in frames], dtype=np.float64)
    xy = real[:, :2]
    s = arc_length(xy)
    t = (stamps - stamps[0]).astype(np.float64) / 1e9
    offset = cfg.max_offset * _waves(rng, s, cfg.offset_waves)
    heading = np.radians(cfg.max_heading_deg) * _waves(rng, t, cfg.heading_period_s)
    lo, hi = np.log(cfg.pace[0]), np.log(cfg.pace[1])
    overall = float(rng.uniform(lo, hi)) / 2.0  # the whole run a little slower or faster
    local = (hi - lo) / 4.0 * _waves(rng, t, cfg.pace_period_s)
    stretch = np.exp(np.clip(overall + local, lo, hi))
    normal = path_normals(xy, s, cfg.tangent_reach, real[:, 2])

    def pose_at(k: int, scale: float) -> Pose:
        o = scale * offset[k]
        return Pose(
            float(xy[k, 0] + o * normal[k, 0]),
            float(xy[k, 1] + o * normal[k, 1]),
            float(real[k, 2] + heading[k]),
        )

    labels = [f.label.text for f in frames]
    allowed = np.zeros(len(frames))
    for k in range(len(frames)):
        for scale in cfg.shrink_steps:
            if scale == 0.0 or fits(pose_at(k, scale), labels[k]):
                allowed[k] = scale
                break
    # The smallest allowed scale over a few frames either side: the offset eases in and out.
    r = cfg.smooth_frames
    padded = np.pad(allowed, r, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * r + 1)
    scale = windows.min(axis=1)
    poses = np.empty_like(real)
    for k in range(len(frames)):
        p = pose_at(k, float(scale[k]))
        if scale[k] > 0 and not fits(p, labels[k]):
            scale[k] = 0.0
            p = pose_at(k, 0.0)
        poses[k] = p
    poses[:, 2] = np.angle(np.exp(1j * poses[:, 2]))
    # Time: every interval stretched by the pace at its start, whole microseconds, rising.
    dt = np.diff(stamps).astype(np.float64) * stretch[:-1]
    start = int(stamps[0]) + (run - 1) * cfg.run_gap_ns
    new = start + np.concatenate([[0.0], np.cumsum(dt)])
    us = np.round(new / 1_000).astype(np.int64)
    rank = np.arange(len(us))
    us = np.maximum.accumulate(us - rank) + rank  # strictly rising
    return RedrivenRun(us * 1_000, poses, scale * offset)
