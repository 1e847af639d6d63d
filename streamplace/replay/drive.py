"""The filter state of one drive, and the pacing of a replay at recorded speed.

:class:`Drive` filters over rooms; :class:`PlaceDrive` localizes on the model's map of the
drive's lab (:mod:`streamplace.temporal.localization`), with the same answers; both keep
their key, kept frames, clock and the previous frame's time and odometry in
:class:`DriveFrames`.

A drive is one sequence of one log: the belief resets at its start (thesis eq. 2.7 starts
from the room prior). Its forward pass is the fixed-lag smoother's; with offline smoothing
the drive keeps its steps for the backward pass and Viterbi at its end.

With an observation model other than the HMM (:mod:`streamplace.temporal.observation`), the
filter, lag smoother, backward pass and Viterbi all run on the model's expanded state
(room, k), and every answer is the room marginal (Viterbi: the rooms of the expanded path).
Its per-frame novelty features come from what the replay already has: the frame's tiny image
(the classifier's input) against the drive's previous one, and the odometry distance and
heading change since the previous frame.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from streamplace.logs import LogFrame
from streamplace.replay.frames import LaggedResult, SmoothedResult
from streamplace.temporal import FixedLagSmoother, Smoothed, Transitions
from streamplace.temporal.islands import Islands
from streamplace.temporal.localization import (
    LocalizationConfig,
    OdometryPose,
    PlaceMap,
)
from streamplace.temporal.novelty import heading_change, novelty_features
from streamplace.temporal.observation import HMM, ObservationModel, room_marginal, room_path
from streamplace.temporal.smoothing import smooth_window, viterbi_path


class DriveFrames:
    """What both drives keep of the frames they have seen: the drive's key, the (replay
    index, log time) of every frame kept to smooth (:meth:`smoothed_result`), the previous
    frame's time and odometry (:meth:`gap`, :meth:`moved`), and the smoother's clock
    (:meth:`tick`): message time from the
    drive's first frame, made strictly increasing (COLD does not promise unique times: a
    repeated one moves on by 1 ns; seconds from the first frame keep that nanosecond, as
    seconds since 1970 as floats do not)."""

    def __init__(self, key: tuple[int, str]) -> None:
        self.key = key
        self.frames: list[tuple[int, int]] = []  #: (replay index, log time), kept to smooth
        self.last_ns: int | None = None
        self.first_ns: int | None = None
        self.clock_ns = 0
        self.last_odom: tuple[float, float] | None = None

    def gap(self, frame: LogFrame) -> float:
        """Seconds since the drive's previous frame (0 for its first)."""
        return 0.0 if self.last_ns is None else (frame.log_time_ns - self.last_ns) / 1e9

    def moved(self, frame: LogFrame) -> float | None:
        """Odometry distance since the drive's previous frame (None without odometry)."""
        if frame.odom is None or self.last_odom is None:
            return None
        return math.hypot(frame.odom.x - self.last_odom[0], frame.odom.y - self.last_odom[1])

    def tick(self, frame: LogFrame) -> float:
        """The smoother's clock at ``frame``: seconds from the drive's first frame."""
        if self.first_ns is None:
            self.first_ns = self.clock_ns = frame.log_time_ns
        else:
            self.clock_ns = max(frame.log_time_ns, self.clock_ns + 1)
        return (self.clock_ns - self.first_ns) / 1e9

    def smoothed_result(
        self, marginals: NDArray[np.float64], path: NDArray[np.int64]
    ) -> SmoothedResult:
        """The drive's smoothed answers: its kept frames' (``frames``) marginals and room
        path."""
        return SmoothedResult(
            sequence=self.key[1],
            indices=np.array([i for i, _ in self.frames], dtype=np.int64),
            log_times_ns=np.array([t for _, t in self.frames], dtype=np.int64),
            beliefs=marginals,
            decisions=marginals.argmax(axis=1).astype(np.int64),
            viterbi=path,
        )

    def seen(self, frame: LogFrame) -> None:
        """``frame`` is the drive's previous one now."""
        self.last_ns = frame.log_time_ns
        if frame.odom is not None:
            self.last_odom = (frame.odom.x, frame.odom.y)


class Drive(DriveFrames):
    """The filter state of one drive (one sequence of one log): the lag smoother, whose
    forward pass is the Bayes filter, and, for offline smoothing, the drive's steps."""

    def __init__(
        self,
        key: tuple[int, str],
        trans: Transitions,
        lag: float,
        keep: bool,
        model: ObservationModel | None = None,
        expanded: Transitions | None = None,
    ) -> None:
        """``model`` (None: the HMM) and ``expanded``, its ``model.expand(trans)`` (made
        once per replay by the caller; made here when None)."""
        super().__init__(key)
        self.model = None if model is None or isinstance(model, HMM) else model
        if self.model is not None and expanded is None:
            expanded = self.model.expand(trans)
        self.states = 1 if self.model is None else self.model.states_per_room()
        self.room_prior = trans.prior
        self.trans = trans if self.model is None or expanded is None else expanded
        self.lagger = FixedLagSmoother(self.trans, lag)
        self.keep = keep
        #: (replay index, log time) of the frames whose lagged answer is still to come
        self.waiting: deque[tuple[int, int]] = deque()
        self.likelihoods: list[NDArray[np.float64]] = []  #: effective, as the filter applied
        self.alphas: list[NDArray[np.float64]] = []  #: the filtered beliefs
        self.matrices: list[NDArray[np.float64]] = []
        self.last_yaw: float | None = None
        self.last_tiny: NDArray[np.float32] | None = None

    def step(
        self,
        index: int,
        frame: LogFrame,
        likelihood: NDArray[np.float64] | None,
        moved: float | None,
        tiny: NDArray[np.float32] | None = None,
    ) -> tuple[NDArray[np.float64], list[LaggedResult]]:
        """Filter one frame: its belief, and the lagged answers that became due.

        ``likelihood`` is a row of :func:`~streamplace.temporal.likelihood` (or None for a
        rejected frame): valid by construction, so the smoother does not check it again.
        ``tiny`` is the frame's tiny image (None: not decodable), for the novelty features
        of an observation model that uses them.
        """
        if self.model is not None:
            turned = None
            if frame.odom is not None and self.last_yaw is not None:
                turned = heading_change(frame.odom.yaw, self.last_yaw)
            features = novelty_features(tiny, self.last_tiny, moved, turned)
            likelihood = self.model.expand_likelihood(likelihood, features, self.room_prior)
            if tiny is not None:
                self.last_tiny = tiny
            if frame.odom is not None:
                self.last_yaw = frame.odom.yaw
        self.waiting.append((index, frame.log_time_ns))
        if self.keep:
            self.frames.append((index, frame.log_time_ns))
        done = self.lagger.push_unchecked(self.tick(frame), likelihood, moved)
        state = self.lagger.filtered  # the lag smoother's forward pass: eq. 2.7
        belief = state if self.model is None else room_marginal(state, self.states)
        if self.keep:
            matrix, effective = self.lagger.last_step
            self.likelihoods.append(effective)
            self.alphas.append(state)
            if matrix is not None:
                self.matrices.append(matrix)
        self.seen(frame)
        return belief, [self._lagged(d) for d in done]

    def finish(self) -> tuple[list[LaggedResult], SmoothedResult | None]:
        """The drive's last lagged answers and, if kept, its offline smoothing."""
        lagged = [self._lagged(d) for d in self.lagger.flush()]
        if not self.keep or not self.frames:
            return lagged, None
        # the filter's own effective likelihoods and matrices: the smoother then agrees
        # with the filter exactly (its last row is the filtered belief)
        n = self.trans.n_rooms
        lik = np.array(self.likelihoods)
        mats = np.array(self.matrices).reshape(-1, n, n)
        marginals = smooth_window(np.array(self.alphas), lik, mats)  # the backward pass
        path = viterbi_path(lik, mats, self.trans.prior)
        if self.model is not None:
            marginals = room_marginal(marginals, self.states)
            path = room_path(path, self.states)
        return lagged, self.smoothed_result(marginals, path)

    def _lagged(self, done: Smoothed) -> LaggedResult:
        # the smoother answers every frame once, oldest first
        index, time_ns = self.waiting.popleft()
        belief = done.belief if self.model is None else room_marginal(done.belief, self.states)
        return LaggedResult(index, time_ns, belief, int(belief.argmax()))


class PlaceDrive(DriveFrames):
    """The filter state of one drive localized on its lab's map
    (:mod:`streamplace.temporal.localization`): the answers of :class:`Drive`, from the
    particles. The lag follows :class:`~streamplace.temporal.FixedLagSmoother`'s contract
    in message time: a frame is answered from the particles of the last frame at most
    ``lag`` seconds after it."""

    def __init__(
        self,
        key: tuple[int, str],
        place_map: PlaceMap,
        prior: NDArray[np.float64],
        lag: float,
        keep: bool,
        config: LocalizationConfig,
    ) -> None:
        super().__init__(key)
        self.lag = lag
        self.keep = keep
        self.localizer = Islands(place_map, prior.shape[0], prior, config, f"{key[1]}", keep)
        #: (replay index, log time, step, clock seconds) of the frames still to be answered
        self.waiting: deque[tuple[int, int, int, float]] = deque()

    def step(
        self,
        index: int,
        frame: LogFrame,
        likelihood: NDArray[np.float64] | None,
        moved: float | None,
        tiny: NDArray[np.float32] | None = None,
    ) -> tuple[NDArray[np.float64], list[LaggedResult]]:
        """Localize on one frame: its room belief, and the lagged answers that became due."""
        del moved, tiny  # the particles move by the odometry pose itself
        now = self.tick(frame)
        loc = self.localizer
        due = self._due(lambda t: t + self.lag < now, loc.steps - 1)  # closed before it
        odom = None if frame.odom is None else OdometryPose(*frame.odom)
        belief = loc.step(odom, likelihood)
        self.waiting.append((index, frame.log_time_ns, loc.steps - 1, now))
        if self.keep:
            self.frames.append((index, frame.log_time_ns))
        due += self._due(lambda t: t + self.lag <= now, loc.steps - 1)
        loc.forget(self.waiting[0][2] if self.waiting else loc.steps)
        self.seen(frame)
        return belief, due

    def _due(self, closed: Callable[[float], bool], last: int) -> list[LaggedResult]:
        out: list[LaggedResult] = []
        if last < 0 or not self.waiting or not closed(self.waiting[0][3]):
            return out
        oldest = self.waiting[0][2]
        beliefs = self.localizer.trace(last, oldest)
        while self.waiting and closed(self.waiting[0][3]):
            index, time_ns, step, _ = self.waiting.popleft()
            belief = beliefs[step - oldest]
            out.append(LaggedResult(index, time_ns, belief, int(belief.argmax())))
        return out

    def finish(self) -> tuple[list[LaggedResult], SmoothedResult | None]:
        """The drive's last lagged answers and, if kept, its backward-simulated smoothing."""
        loc = self.localizer
        lagged = self._due(lambda t: True, loc.steps - 1)
        if not self.keep or not self.frames:
            return lagged, None
        marginals, path = loc.smoothed()
        return lagged, self.smoothed_result(marginals, path)


class Pacer:
    """Holds frames back to ``rate`` times recorded speed: the wall clock paces the
    output only; no result depends on it."""

    def __init__(
        self, rate: float | None, sleep: Callable[[float], None], clock: Callable[[], float]
    ) -> None:
        self.rate = rate
        self.sleep = sleep
        self.clock = clock
        self.origin: tuple[int, float] | None = None

    def wait(self, log_time_ns: int) -> None:
        if self.rate is None:
            return
        now = self.clock()
        if self.origin is None or log_time_ns < self.origin[0]:
            self.origin = (log_time_ns, now)
            return
        due = self.origin[1] + (log_time_ns - self.origin[0]) / 1e9 / self.rate
        if due > now:
            self.sleep(due - now)
