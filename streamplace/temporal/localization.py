"""Which room, from where the robot is: Monte Carlo localization on the training drive's map.

A COLD test drive re-drives the paths of the training drive, and the classifier's errors
recur at the same places: a filter over rooms alone cannot tell a run of wrong frames from a
room change. Where the training logs hold map poses (``/robot/pose``, COLD's localization)
and the test log wheel odometry (``/robot/odom``), the robot's *position* can be tracked
instead, and the room read off the map: appearance-based Monte Carlo localization (review,
Shkurti 2013 sec. 2; Dellaert, Fox, Burgard & Thrun 1999, "Monte Carlo localization for
mobile robots", ICRA; Thrun, Burgard & Fox 2005, "Probabilistic Robotics", ch. 8), with the
classifier as its measurement model and the training drive's labelled poses as its map. No
map pose of the test drive is read.

Contract.

- **Map** (:class:`PlaceMap`): per lab, the training frames' map poses (M, 3): x, y in
  metres, heading in radians; and their rooms (M,), indices into the model's label set. A
  position's room is the room of its nearest map pose.
- **State**: K particles, poses ``(x, y, yaw)`` in the map frame, with weights. The first
  frame of a drive draws them around map poses (``start_spread``; half along the map
  pose's heading, half at any heading): the start is unknown.
- **Motion** (between frames): the odometry increment in the robot's frame of the previous
  frame, applied to each particle with noise (Thrun et al. 2005 sec. 5.4, the odometry
  motion model): heading by the turn plus ``turn_noise`` (rad) and ``turn_noise_share`` of
  the turn; position by the increment scaled by ``1 + N(0, scale_noise)`` plus
  ``position_noise`` (m) and ``position_noise_share`` of the distance. A frame without an
  odometry increment moves nothing.
- **Measurement**: weight ``w_i *= m_i (a_i L(r_i) / c + 1 - a_i)``, ``r_i`` the room of the
  particle's nearest map pose at distance ``d_i``, ``L`` the frame's likelihood (the replay's,
  tempered; None: no evidence), ``c = pi . L`` (scale-free: a frame that says nothing
  leaves the weights), ``a_i = evidence_weight exp(-d_i^2 / 2 evidence_radius^2)``: a particle
  off the map hears less of the classifier, and even on it the classifier is trusted at
  ``evidence_weight`` only, so a run of confident wrong frames moves the particles less
  than the odometry holds them (the robust mixture of Thrun et al. 2005 sec. 6.3).
  ``m_i = exp(-f d_i^2 / 2 map_sigma^2)`` keeps the particles near the paths driven, ``f``
  the share of ``full_step`` metres driven since the previous frame (1 on a drive's first
  frame): a robot standing still is not pulled again.
- **Recovery**: each frame, ``inject`` of the particles are drawn again as at the start
  (random particles, Thrun et al. 2005 sec. 8.3.5), so a lost track is found again. They
  are proposals: the motion model puts the robot anywhere on the map with probability
  ``relocation`` a frame, so a drawn particle is weighed by ``relocation / inject`` and a
  moved one by ``(1 - relocation) / (1 - inject)`` (importance weights, Doucet & Johansen
  2009 sec. 3): the particles drawn where a run of confident wrong frames points weigh
  what a relocation is worth, not what a tracked particle does. Both rates are fixed
  (augmented MCL's adaptive rate lost gain; docs/measurements.md, "Islands", "Relocation").
- **Resampling**: systematic, when the effective sample size falls below half.
- **Answer**: the room belief is the weight of the particles per room (filtered:
  ``p(r_t | y_0..y_t, u_1..u_t)``). The lagged belief is a path-space estimate
  (Kitagawa 1996; Doucet & Johansen 2009, "A tutorial on particle filtering and
  smoothing", sec. 5): the rooms the present particles' ancestors had at the earlier
  frame, weighed by the present weights (an injected particle keeps the history of the
  slot it replaced). The smoothed beliefs are those of ``backward_paths`` trajectories
  drawn backward through the kept particles (backward simulation, Godsill, Doucet & West
  2004): over a whole drive the ancestry collapses to a few paths, the backward draws do
  not. The room path is the drawn trajectory most typical of those marginals: a joint
  path, not the most probable one (a particle Viterbi would cost K^2 a frame).
- **Islands** (:class:`~streamplace.temporal.islands.Islands`): ``islands`` such filters
  run side by side on the same frames, independently, and every answer above is their
  mean (the smoother's trajectories are drawn from all of them). One filter resamples its
  way into one explanation of a run of wrong frames; independent ones hedge, where a
  single filter of as many particles does not (docs/measurements.md, "Islands").

Randomness: one ``numpy.random.Generator`` per island of a drive, seeded by ``seed``, the
drive's name and the island (:func:`~streamplace.temporal.islands.drive_seed`), so a drive
gives the same answer alone, among others and on a worker of a parallel replay. numpy's
float functions (exp, sin, cos) may round differently on CPUs with other vector units, and
a resampling step may then pick another particle: the answers are reproducible on one
machine, not byte for byte across machines.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from streamplace.errors import ConfigError, UsageError
from streamplace.temporal._checks import FloatArray
from streamplace.temporal.novelty import wrap_angle


@dataclass(frozen=True)
class LocalizationConfig:
    """The particle filter's settings (module docstring). Set by hand on one drive (twin23
    night2); the classifier's share and the heading noise chosen on 13 drives, the islands
    and the relocation on all 54, where all are measured: no drive is held out of the
    choice (docs/measurements.md, "Localization on the training map")."""

    particles: int = 3000  #: K, per island
    seed: int = 0  #: with the drive's name and the island, seeds each island's generator
    start_spread: float = 0.5  #: m, the start's spread around a map pose
    start_heading_spread: float = 0.3  #: rad, around the map pose's heading
    map_sigma: float = 0.5  #: m, how far from the paths driven a robot is likely to be
    full_step: float = 0.1  #: m driven for the map's full pull (less: a share of it)
    evidence_radius: float = 0.7  #: m, the distance from the map over which evidence fades
    evidence_weight: float = 0.3  #: the classifier's share in a particle's weight
    turn_noise: float = 0.02  #: rad a frame, heading noise of the motion (real odometry drifts)
    turn_noise_share: float = 0.1  #: of the turn, heading noise of the motion
    scale_noise: float = 0.02  #: relative, the odometry's scale error per frame
    position_noise: float = 0.02  #: m a frame, position noise of the motion
    position_noise_share: float = 0.05  #: of the distance driven, position noise
    inject: float = 0.002  #: share of the particles drawn again each frame (proposals)
    relocation: float = 0.0005  #: a frame's chance the robot is anywhere on the map (motion)
    backward_paths: int = 100  #: trajectories the smoother draws backward, in all (``smooth``)
    islands: int = 3  #: independent particle filters averaged (:class:`Islands`)

    def __post_init__(self) -> None:
        if isinstance(self.particles, bool) or not isinstance(self.particles, int):
            raise ConfigError("localization: {particles} must be an integer", "particles")
        if self.particles < 2:
            raise ConfigError("localization: {particles} must be at least 2", "particles")
        for name in ("backward_paths", "islands"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(
                    f"localization: {{{name}}} must be an integer of at least 1", name
                )
        for name in (
            "start_spread",
            "start_heading_spread",
            "map_sigma",
            "full_step",
            "evidence_radius",
            "turn_noise",
            "turn_noise_share",
            "scale_noise",
            "position_noise",
            "position_noise_share",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ConfigError(f"localization: {{{name}}} must be a finite number >= 0", name)
        for name in ("map_sigma", "full_step", "evidence_radius"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"localization: {{{name}}} must be above 0", name)
        for name in ("evidence_weight", "inject", "relocation"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 <= value <= 1):
                raise ConfigError(f"localization: {{{name}}} must be in [0, 1]", name)
        if (self.relocation == 0) != (self.inject == 0):  # drawn for nothing, or never drawn
            raise ConfigError(
                "localization: {relocation} is 0 if and only if inject is", "relocation"
            )

    def as_dict(self) -> dict[str, float | int]:
        """JSON values: what ``replay --json`` and the results metadata state."""
        return {f: getattr(self, f) for f in self.__dataclass_fields__}


@dataclass(frozen=True, eq=False)
class PlaceMap:
    """One lab's map: the training frames' map poses and their rooms."""

    lab: str  #: the lab, as a log's sequence names it ("<lab>/<sequence>")
    poses: FloatArray  #: (M, 3): x, y (metres), yaw (radians), map frame
    rooms: NDArray[np.int64]  #: (M,) indices into the model's label set
    _tree: object = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        poses = np.asarray(self.poses, dtype=np.float64)
        rooms = np.asarray(self.rooms)
        if not self.lab:
            raise UsageError("place map: its lab has no name")
        if poses.ndim != 2 or poses.shape[1] != 3 or poses.shape[0] == 0:
            raise UsageError(
                f"place map of {self.lab}: poses must be (M, 3) with M > 0, not {list(poses.shape)}"
            )
        if not np.isfinite(poses).all():
            raise UsageError(f"place map of {self.lab}: a pose is NaN or infinite")
        if rooms.shape != (poses.shape[0],):
            raise UsageError(
                f"place map of {self.lab}: {rooms.shape[0] if rooms.ndim else 0} rooms for "
                f"{poses.shape[0]} poses"
            )
        if not np.array_equal(rooms, np.round(rooms)) or (rooms < 0).any():
            raise UsageError(f"place map of {self.lab}: a room is not an index")
        from scipy.spatial import cKDTree  # here: a replay without a map needs no scipy

        object.__setattr__(self, "poses", poses)
        object.__setattr__(self, "rooms", rooms.astype(np.int64))
        object.__setattr__(self, "_tree", cKDTree(poses[:, :2]))

    def nearest(self, points: FloatArray) -> tuple[FloatArray, NDArray[np.int64]]:
        """(distance to, room of) each point's nearest map pose."""
        distance, index = self._tree.query(points)  # type: ignore[attr-defined]
        return np.asarray(distance, dtype=np.float64), self.rooms[np.asarray(index)]


def place_maps(
    labs: Sequence[str], poses: FloatArray, rooms: NDArray[np.int64]
) -> tuple[PlaceMap, ...]:
    """One :class:`PlaceMap` per lab from per-frame labs, poses (N, 3) and rooms (labs
    sorted, each lab's poses in the given order)."""
    labs_array = np.asarray(labs)
    out = []
    for lab in sorted(set(labs)):
        mask = labs_array == lab
        out.append(PlaceMap(lab, np.asarray(poses)[mask], np.asarray(rooms)[mask]))
    return tuple(out)


class OdometryPose(NamedTuple):
    """A wheel-odometry pose (odom frame)."""

    x: float
    y: float
    yaw: float


class Localizer:
    """The particle filter of one drive (module docstring): :meth:`step` per frame; the
    lagged beliefs by :meth:`trace` (the particles' ancestry) and the smoothed ones by
    :meth:`backward` (backward simulation)."""

    def __init__(
        self,
        place_map: PlaceMap,
        n_rooms: int,
        prior: FloatArray,
        config: LocalizationConfig,
        rng: np.random.Generator,
        keep: bool,
    ) -> None:
        """``keep``: keep every frame's particles, for :meth:`backward` (else only the
        ancestry :meth:`trace` is still to be asked for, :meth:`forget`)."""
        if int(place_map.rooms.max()) >= n_rooms:
            raise UsageError(
                f"place map of {place_map.lab}: a room index beyond the model's {n_rooms} rooms"
            )
        self.map = place_map
        self.n_rooms = n_rooms
        self.prior = np.asarray(prior, dtype=np.float64)
        self.config = config
        self.rng = rng
        self.keep = keep
        k = config.particles
        self.xy, self.yaw = self._draw(k)
        self.weights = np.full(k, 1.0 / k)
        self.last_weights = self.weights
        self.last: OdometryPose | None = None
        self.steps = 0  #: frames seen
        self.first = 0  #: the step of ``rooms[0]`` (older ones forgotten)
        self.rooms: list[NDArray[np.int16]] = []  #: per step, each particle's room
        #: per step, when keeping: the particles (xy, yaw) and weights before resampling, and
        #: the odometry increment into the step (None: none)
        self.states: list[
            tuple[
                NDArray[np.float32],
                NDArray[np.float32],
                FloatArray,
                tuple[float, float, float] | None,
            ]
        ] = []
        self.parents: list[NDArray[np.int32]] = []  #: per step, the resampling's ancestors
        #: the density of a relocated robot (:meth:`_motion_density`): uniform over the
        #: map's bounding box, 1 m around it, and over heading, times ``relocation``
        corner = place_map.poses[:, :2]
        area = float(np.prod(corner.max(axis=0) - corner.min(axis=0) + 2.0))
        self._drawn_density = config.relocation / (area * 2.0 * math.pi)
        #: the importance weights of a drawn and a moved particle (module docstring)
        self._drawn_factor = config.relocation / config.inject if config.inject > 0 else 1.0
        self._moved_factor = (
            (1.0 - config.relocation) / (1.0 - config.inject) if config.inject < 1 else 1.0
        )

    def _draw(self, k: int) -> tuple[FloatArray, FloatArray]:
        c = self.config
        poses = self.map.poses
        i = self.rng.integers(0, poses.shape[0], k)
        xy = poses[i, :2] + self.rng.normal(0.0, c.start_spread, (k, 2))
        along = self.rng.random(k) < 0.5
        headings = poses[i, 2] + self.rng.normal(0.0, c.start_heading_spread, k)
        yaw = np.where(along, headings, self.rng.uniform(-math.pi, math.pi, k))
        return xy, yaw

    def step(self, odom: OdometryPose | None, likelihood: FloatArray | None) -> FloatArray:
        """One frame (its odometry pose, its likelihood; None: unknown): the room belief."""
        c = self.config
        k = c.particles
        pull = 1.0
        motion: tuple[float, float, float] | None = None  # forward, left, turn
        if self.steps > 0:
            pull = 0.0
            if odom is not None and self.last is not None:
                motion = self._increment(odom)
                pull = self._move(*motion)
        if odom is not None:
            self.last = odom
        fresh = self.rng.random(k) < c.inject
        weights = self.weights
        if fresh.any():
            self.xy[fresh], self.yaw[fresh] = self._draw(int(fresh.sum()))
            if self.steps > 0 and c.relocation != c.inject:  # proposals (equal: factors 1)
                weights = weights * np.where(fresh, self._drawn_factor, self._moved_factor)
        distance, rooms = self.map.nearest(self.xy)
        weights = weights * np.exp(-0.5 * pull * (distance / c.map_sigma) ** 2)
        weights = _normalized(weights)
        if likelihood is not None:
            ratio = np.asarray(likelihood, dtype=np.float64)
            ratio = ratio / float(self.prior @ ratio)
            share = c.evidence_weight * np.exp(-0.5 * (distance / c.evidence_radius) ** 2)
            weights = _normalized(weights * (share * ratio[rooms] + 1.0 - share))
        self.weights = weights
        self.last_weights = weights  #: this step's, before resampling (the lag's and smoother's)
        self.rooms.append(rooms.astype(np.int16))
        if self.keep:  # what backward simulation reads (:meth:`backward`)
            self.states.append(
                (self.xy.astype(np.float32), self.yaw.astype(np.float32), weights, motion)
            )
        belief = np.bincount(rooms, weights=weights, minlength=self.n_rooms)
        self.steps += 1
        self._resample()
        normalized: FloatArray = belief / belief.sum()
        return normalized

    def _increment(self, odom: OdometryPose) -> tuple[float, float, float]:
        """The odometry's increment since the last pose, in the robot's frame there:
        forward, left (m) and turn (rad)."""
        last = self.last
        assert last is not None
        dx, dy = odom.x - last.x, odom.y - last.y
        cos, sin = math.cos(last.yaw), math.sin(last.yaw)
        return cos * dx + sin * dy, -sin * dx + cos * dy, wrap_angle(odom.yaw - last.yaw)

    def _move(self, forward: float, left: float, turn: float) -> float:
        c = self.config
        k = c.particles
        distance = math.hypot(forward, left)
        noise = c.turn_noise + c.turn_noise_share * abs(turn)
        self.yaw = self.yaw + turn + self.rng.normal(0.0, noise, k)
        scale = 1.0 + self.rng.normal(0.0, c.scale_noise, k)
        pc, ps = np.cos(self.yaw), np.sin(self.yaw)
        step = np.stack([pc * forward - ps * left, ps * forward + pc * left], axis=1)
        spread = c.position_noise + c.position_noise_share * distance
        self.xy = self.xy + step * scale[:, None] + self.rng.normal(0.0, spread, (k, 2))
        return min(1.0, distance / c.full_step)

    def _resample(self) -> None:
        k = self.config.particles
        if 1.0 / float(self.weights @ self.weights) >= k / 2:
            self.parents.append(np.arange(k, dtype=np.int32))
            return
        positions = (self.rng.random() + np.arange(k)) / k
        index = np.minimum(np.searchsorted(np.cumsum(self.weights), positions), k - 1)
        self.parents.append(index.astype(np.int32))
        self.xy, self.yaw = self.xy[index], self.yaw[index]
        self.weights = np.full(k, 1.0 / k)

    def trace(self, last: int, weights: FloatArray, down_to: int | None = None) -> FloatArray:
        """(last - down_to + 1, R) beliefs of the steps ``down_to`` (default: the oldest
        kept) to ``last`` from the ancestry of ``last``'s particles, weighed by ``weights``
        (its weights before resampling)."""
        first = self.first if down_to is None else max(down_to, self.first)
        k = self.config.particles
        index: NDArray[np.intp] = np.arange(k)
        out = np.empty((last - first + 1, self.n_rooms))
        for s in range(last, first - 1, -1):
            if s < last:
                index = self.parents[s - self.first][index].astype(np.intp)
            rooms = self.rooms[s - self.first][index]
            out[s - first] = np.bincount(rooms, weights=weights, minlength=self.n_rooms)
        normalized: FloatArray = out / out.sum(axis=1, keepdims=True)
        return normalized

    def forget(self, before: int) -> None:
        """Drop the ancestry of the steps before ``before`` (not when keeping every step)."""
        if self.keep or before <= self.first:
            return
        drop = min(before, self.steps) - self.first
        del self.rooms[:drop]
        del self.parents[:drop]
        self.first += drop

    def backward(self, weights: FloatArray, paths: int) -> NDArray[np.int64]:
        """(N, paths) rooms of ``paths`` trajectories drawn backward through the kept
        particles (backward simulation, Godsill, Doucet & West 2004, "Monte Carlo smoothing
        for nonlinear time series", JASA 99: each step's particle drawn with probability
        proportional to its filtered weight times the motion model's density of the
        particle drawn after it). Needs ``keep``; ``weights``: the last step's before
        resampling."""
        if not self.keep:
            raise UsageError("localization: smoothing needs every step kept")
        c = self.config
        n = self.steps
        rooms = np.zeros((n, paths), dtype=np.int64)  # each trajectory's room per step
        xy, yaw, _, _ = self.states[-1]
        chosen = self.rng.choice(c.particles, size=paths, p=weights)
        rooms[n - 1] = self.rooms[n - 1][chosen]
        for t in range(n - 2, -1, -1):
            after_xy, after_yaw = xy[chosen].astype(np.float64), yaw[chosen].astype(np.float64)
            motion = self.states[t + 1][3]
            xy, yaw, w, _ = self.states[t]
            density = self._motion_density(
                xy.astype(np.float64), yaw.astype(np.float64), after_xy, after_yaw, motion
            )  # (paths, K)
            cumulative = np.cumsum(density * w[None, :], axis=1)
            u = self.rng.random(paths) * cumulative[:, -1]
            chosen = np.minimum((cumulative < u[:, None]).sum(axis=1), c.particles - 1)
            rooms[t] = self.rooms[t][chosen]
        return rooms

    def _motion_density(
        self,
        xy: FloatArray,
        yaw: FloatArray,
        after_xy: FloatArray,
        after_yaw: FloatArray,
        motion: tuple[float, float, float] | None,
    ) -> FloatArray:
        """(P, K) density of each of P later particles given each of K earlier ones
        under :meth:`_move` (its scale noise taken as isotropic), mixed with the density of
        a relocated robot (:attr:`LocalizationConfig.relocation`, uniform over the map's
        bounding box, 1 m around it, and over heading): a particle the motion cannot reach
        takes the earlier ones by weight alone."""
        c = self.config
        forward, left, turn = motion if motion is not None else (0.0, 0.0, 0.0)
        distance = math.hypot(forward, left)
        if motion is None:  # nothing moved the particles
            turn_sd, spread = 1e-3, 1e-3
        else:
            turn_sd = c.turn_noise + c.turn_noise_share * abs(turn)
            spread = math.hypot(
                c.position_noise + c.position_noise_share * distance, c.scale_noise * distance
            )
        turn_sd, spread = max(turn_sd, 1e-6), max(spread, 1e-6)
        dyaw = np.remainder(after_yaw[:, None] - yaw[None, :] - turn + math.pi, 2.0 * math.pi)
        dyaw -= math.pi
        pc, ps = np.cos(after_yaw), np.sin(after_yaw)
        # the earlier position each later particle implies, against each earlier particle's
        x0 = after_xy[:, 0] - (pc * forward - ps * left)
        y0 = after_xy[:, 1] - (ps * forward + pc * left)
        squared = (x0[:, None] - xy[None, :, 0]) ** 2 + (y0[:, None] - xy[None, :, 1]) ** 2
        log_motion = (
            -0.5 * (dyaw / turn_sd) ** 2
            - 0.5 * squared / spread**2
            - math.log(2.0 * math.pi * spread**2)
            - math.log(math.sqrt(2.0 * math.pi) * turn_sd)
        )
        mixed: FloatArray = (1.0 - c.relocation) * np.exp(log_motion) + self._drawn_density
        return mixed


def _normalized(weights: FloatArray) -> FloatArray:
    total = float(weights.sum())
    if not total > 0 or not math.isfinite(total):  # every particle impossible: start over flat
        return np.full(weights.shape[0], 1.0 / weights.shape[0])
    return weights / total
