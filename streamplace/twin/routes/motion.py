"""Motion timing: a planned path driven like COLD's robots and sampled like their camera.

Each leg of a path is driven with a trapezoidal speed profile at 0.3-0.5 m/s; the robot
stops and turns in place at corners sharper than :attr:`MotionConfig.sharp_corner` (the
door approach points and the corners smoothing could not cut) and elsewhere its yaw blends
from one straight piece into the next. Frames come every 0.204 s with a little jitter, as
in COLD (Ullah et al. 2007: the median interval of the real label files).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from streamplace.twin.plans.grid import FloorPlan

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


@dataclass(frozen=True)
class MotionConfig:
    """Speeds, turns and frame timing of a tour."""

    sharp_corner: float = 0.5  # rad; the robot stops and turns in place at sharper corners
    yaw_blend: float = 0.2  # m either side of a vertex over which the yaw turns smoothly
    speed: tuple[float, float] = (0.3, 0.5)  # cruising speed per stretch, m/s
    accel: float = 0.4  # linear acceleration, m/s^2
    turn_rate: tuple[float, float] = (0.35, 0.6)  # turning-in-place rate per turn, rad/s
    turn_accel: float = 1.2  # angular acceleration, rad/s^2
    frame_period: float = 0.204  # mean time between frames, s (COLD's median)
    frame_jitter: float = 0.003  # standard deviation of the frame period, s
    start_ns: int = 1_150_000_000_000_000_000  # first frame time, ns (June 2006, as COLD)


@dataclass(frozen=True, eq=False)
class Tour:
    """A sampled drive through a plan: one entry per camera frame."""

    stamps_ns: npt.NDArray[np.int64]  #: (N,) capture times, whole microseconds
    poses: F64  #: (N, 3) true x, y (m) and yaw (rad, in (-pi, pi]), map frame
    yaw_rates: F64  #: (N,) rad/s, for motion blur
    labels: tuple[str, ...]  #: (N,) room label at each pose
    path: F64  #: (M, 2) the planned, smoothed path (all stretches joined)
    visits: tuple[str, ...]  #: rooms in the order visited


class Leg(NamedTuple):
    """One stretch of a tour: a polyline driven at one cruising speed."""

    points: F64  #: (K, 2) polyline, m
    speed: float  #: cruising speed, m/s


def _trapezoid(distance: float, vmax: float, accel: float) -> tuple[float, float, float]:
    """(ramp time, peak speed, total time) of a rest-to-rest trapezoidal profile."""
    if distance <= 0:
        return 0.0, 0.0, 0.0
    if distance >= vmax * vmax / accel:
        ramp = vmax / accel
        return ramp, vmax, 2 * ramp + (distance - vmax * ramp) / vmax
    peak = math.sqrt(distance * accel)
    ramp = peak / accel
    return ramp, peak, 2 * ramp


def _progress(t: F64, ramp: float, peak: float, total: float, accel: float) -> F64:
    """Distance covered at times ``t`` (0 <= t <= total) of a trapezoidal profile."""
    a = 0.5 * accel * np.minimum(t, ramp) ** 2
    cruise = peak * np.clip(t - ramp, 0.0, max(total - 2 * ramp, 0.0))
    td = np.clip(t - (total - ramp), 0.0, ramp)
    dec = peak * td - 0.5 * accel * td**2
    return np.asarray(a + cruise + dec, dtype=np.float64)


class _Turn(NamedTuple):
    """A turn in place from ``yaw0`` by ``turn`` (rad), on a trapezoidal rate profile."""

    duration: float  #: s
    yaw0: float
    turn: float
    ramp: float  #: s
    peak: float  #: rad/s


class _Drive(NamedTuple):
    """A straight-line drive on a trapezoidal speed profile along ``table``."""

    duration: float  #: s
    ramp: float  #: s
    peak: float  #: m/s
    table: F64  #: rows (arc length, x, y, yaw), exact at every breakpoint of both


def _straight_runs(points: F64, sharp_corner: float) -> list[F64]:
    """The polyline ``points`` without zero-length segments, split at corners sharper than
    ``sharp_corner`` (where smoothing could not cut them); none if it has no length."""
    seg = np.diff(points, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    keep = seg_len > 1e-9
    pts = np.concatenate([points[:1], points[1:][keep]])
    if len(pts) < 2:
        return []
    heads = np.unwrap(np.arctan2(*np.diff(pts, axis=0).T[::-1]))
    cut = np.flatnonzero(np.abs(np.diff(heads)) > sharp_corner) + 1  # vertex indices
    bounds = [0, *cut.tolist(), len(pts) - 1]
    return [pts[b0 : b1 + 1] for b0, b1 in itertools.pairwise(bounds)]


def _turn(yaw: float, turn: float, rng: np.random.Generator, cfg: MotionConfig) -> _Turn:
    """A turn in place at a rate drawn from ``turn_rate``."""
    rate = float(rng.uniform(*cfg.turn_rate))
    ramp, peak, total = _trapezoid(abs(turn), rate, cfg.turn_accel)
    return _Turn(total, yaw, turn, ramp, peak)


def _drive(run: F64, seg_len: F64, head: F64, speed: float, cfg: MotionConfig) -> _Drive:
    """The drive along ``run`` at cruising ``speed``: the yaw follows the heading ``head``
    of each straight piece and blends into the next one over ``yaw_blend`` either side of a
    vertex."""
    arc = np.concatenate([[0.0], np.cumsum(seg_len)])
    blend = np.minimum(cfg.yaw_blend, 0.45 * seg_len)
    y_arc = np.stack([arc[:-1] + blend, arc[1:] - blend], axis=1).ravel()
    y_arc = np.concatenate([[0.0], y_arc, [arc[-1]]])
    y_val = np.concatenate([head[:1], np.repeat(head, 2), head[-1:]])
    ramp, peak, total = _trapezoid(float(arc[-1]), speed, cfg.accel)
    u = np.union1d(arc, y_arc)  # both tables are exact on the union of breakpoints
    table = np.column_stack(
        [
            u,
            np.interp(u, arc, run[:, 0]),
            np.interp(u, arc, run[:, 1]),
            np.interp(u, y_arc, y_val),
        ]
    )
    return _Drive(total, ramp, peak, table)


def _primitives(
    legs: list[Leg], rng: np.random.Generator, cfg: MotionConfig
) -> list[_Turn | _Drive]:
    """The legs as drives along their straight runs, with a turn in place before each run
    that does not start in the heading the robot has."""
    prims: list[_Turn | _Drive] = []
    yaw: float | None = None
    for leg in legs:
        for run in _straight_runs(leg.points, cfg.sharp_corner):
            seg = np.diff(run, axis=0)
            seg_len = np.hypot(seg[:, 0], seg[:, 1])
            head = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
            if yaw is not None:
                turn = math.remainder(float(head[0]) - yaw, math.tau)
                if abs(turn) > 1e-3:
                    prims.append(_turn(yaw, turn, rng, cfg))
                head = head - head[0] + yaw + turn
            prims.append(_drive(run, seg_len, head, leg.speed, cfg))
            yaw = float(head[-1])
    return prims


def _frame_micros(horizon: float, rng: np.random.Generator, cfg: MotionConfig) -> I64:
    """Frame times in whole microseconds from 0 to ``horizon`` seconds: periods of
    ``frame_period`` with ``frame_jitter``, kept within 15% of the period."""
    n_est = int(horizon / cfg.frame_period * 1.2) + 16
    periods = np.clip(
        rng.normal(cfg.frame_period, cfg.frame_jitter, n_est),
        cfg.frame_period * 0.85,
        cfg.frame_period * 1.15,
    )
    micros = np.round(np.concatenate([[0.0], np.cumsum(periods)]) * 1e6).astype(np.int64)
    kept: I64 = micros[micros <= int(horizon * 1e6)]
    return kept


def _sample_poses(prims: list[_Turn | _Drive], begins: F64, times: F64, cfg: MotionConfig) -> F64:
    """(N, 3) x, y, yaw at ``times`` (s) of the primitives starting at ``begins``; a turn
    stands where the drive before it ended."""
    which = np.clip(np.searchsorted(begins, times, side="right") - 1, 0, len(prims) - 1)
    poses = np.zeros((len(times), 3))
    last_xy = np.zeros(2)
    for k, prim in enumerate(prims):
        sel = which == k
        local = np.clip(times[sel] - begins[k], 0.0, prim.duration)
        if isinstance(prim, _Drive):
            table = prim.table
            s = _progress(local, prim.ramp, prim.peak, prim.duration, cfg.accel)
            poses[sel, 0] = np.interp(s, table[:, 0], table[:, 1])
            poses[sel, 1] = np.interp(s, table[:, 0], table[:, 2])
            poses[sel, 2] = np.interp(s, table[:, 0], table[:, 3])
            last_xy = table[-1, 1:3]
        else:
            done = _progress(local, prim.ramp, prim.peak, prim.duration, cfg.turn_accel)
            poses[sel, 0:2] = last_xy
            poses[sel, 2] = prim.yaw0 + math.copysign(1.0, prim.turn) * done
    return poses


def drive_legs(
    plan: FloorPlan,
    legs: list[Leg],
    visits: tuple[str, ...],
    rng: np.random.Generator,
    cfg: MotionConfig,
) -> Tour:
    """Turn legs into timed motion (turn in place, then drive) and sample it as frames.

    A leg is split at corners sharper than ``sharp_corner`` (where smoothing could not cut
    them): the robot stops there and turns in place. Elsewhere its yaw follows the heading
    of each straight piece and blends into the next one over ``yaw_blend`` either side of
    a vertex."""
    prims = _primitives(legs, rng, cfg)
    if not prims:
        raise ValueError(f"the tour of {plan.lab} is empty")
    begins = np.concatenate([[0.0], np.cumsum(np.array([p.duration for p in prims]))])
    micros = _frame_micros(float(begins[-1]), rng, cfg)
    times = micros / 1e6
    poses = _sample_poses(prims, begins, times, cfg)
    yaw_unwrapped = np.unwrap(poses[:, 2])
    rates = np.gradient(yaw_unwrapped, times) if len(times) > 1 else np.zeros(len(times))
    poses[:, 2] = np.angle(np.exp(1j * poses[:, 2]))
    labels = tuple(plan.labels[max(plan.room_at(x, y), 0)] for x, y, _ in poses)
    path = np.concatenate([leg.points for leg in legs])
    return Tour(
        stamps_ns=cfg.start_ns + micros * 1000,
        poses=poses,
        yaw_rates=np.asarray(rates, dtype=np.float64),
        labels=labels,
        path=path,
        visits=visits,
    )
