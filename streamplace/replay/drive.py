"""The filter state of one drive, and the pacing of a replay at recorded speed.

A drive is one sequence of one log: the belief resets at its start (thesis eq. 2.7 starts
from the room prior). Its forward pass is the fixed-lag smoother's; with offline smoothing
the drive keeps its steps for the backward pass and Viterbi at its end.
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
from streamplace.temporal.smoothing import smooth_window, viterbi_path


class Drive:
    """The filter state of one drive (one sequence of one log): the lag smoother, whose
    forward pass is the Bayes filter, and, for offline smoothing, the drive's steps."""

    def __init__(self, key: tuple[int, str], trans: Transitions, lag: float, keep: bool) -> None:
        self.key = key
        self.trans = trans
        self.lagger = FixedLagSmoother(trans, lag)
        self.keep = keep
        #: (replay index, log time) of the frames whose lagged answer is still to come
        self.waiting: deque[tuple[int, int]] = deque()
        self.frames: list[tuple[int, int]] = []  #: the same of every frame, kept to smooth
        self.likelihoods: list[NDArray[np.float64]] = []  #: effective, as the filter applied
        self.alphas: list[NDArray[np.float64]] = []  #: the filtered beliefs
        self.matrices: list[NDArray[np.float64]] = []
        self.last_ns: int | None = None
        self.first_ns: int | None = None
        self.clock_ns = 0  #: the smoother's clock: message time, made strictly increasing
        self.last_odom: tuple[float, float] | None = None

    def gap(self, frame: LogFrame) -> float:
        """Seconds since the drive's previous frame (0 for its first)."""
        return 0.0 if self.last_ns is None else (frame.log_time_ns - self.last_ns) / 1e9

    def moved(self, frame: LogFrame) -> float | None:
        """Odometry distance since the drive's previous frame (None without odometry)."""
        if frame.odom is None or self.last_odom is None:
            return None
        return math.hypot(frame.odom.x - self.last_odom[0], frame.odom.y - self.last_odom[1])

    def step(
        self,
        index: int,
        frame: LogFrame,
        likelihood: NDArray[np.float64] | None,
        moved: float | None,
    ) -> tuple[NDArray[np.float64], list[LaggedResult]]:
        """Filter one frame: its belief, and the lagged answers that became due.

        ``likelihood`` is a row of :func:`~streamplace.temporal.likelihood` (or None for a
        rejected frame): valid by construction, so the smoother does not check it again.
        """
        self.waiting.append((index, frame.log_time_ns))
        if self.keep:
            self.frames.append((index, frame.log_time_ns))
        # the smoother's times must increase strictly, and COLD does not promise unique
        # ones: a repeated time moves on by 1 ns. Seconds from the drive's first frame keep
        # that nanosecond (seconds since 1970 as floats do not).
        if self.first_ns is None:
            self.first_ns = self.clock_ns = frame.log_time_ns
        else:
            self.clock_ns = max(frame.log_time_ns, self.clock_ns + 1)
        done = self.lagger.push_unchecked((self.clock_ns - self.first_ns) / 1e9, likelihood, moved)
        belief = self.lagger.filtered  # the lag smoother's forward pass: eq. 2.7
        if self.keep:
            matrix, effective = self.lagger.last_step
            self.likelihoods.append(effective)
            self.alphas.append(belief)
            if matrix is not None:
                self.matrices.append(matrix)
        self.last_ns = frame.log_time_ns
        if frame.odom is not None:
            self.last_odom = (frame.odom.x, frame.odom.y)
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
        smoothed = SmoothedResult(
            sequence=self.key[1],
            indices=np.array([i for i, _ in self.frames], dtype=np.int64),
            log_times_ns=np.array([t for _, t in self.frames], dtype=np.int64),
            beliefs=marginals,
            decisions=marginals.argmax(axis=1).astype(np.int64),
            viterbi=viterbi_path(lik, mats, self.trans.prior),
        )
        return lagged, smoothed

    def _lagged(self, done: Smoothed) -> LaggedResult:
        # the smoother answers every frame once, oldest first
        index, time_ns = self.waiting.popleft()
        return LaggedResult(index, time_ns, done.belief, int(done.belief.argmax()))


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
