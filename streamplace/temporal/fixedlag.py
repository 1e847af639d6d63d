"""Streaming fixed-lag smoothing over rooms, with the lag in seconds of message time.

Contract. The decision for frame t (message time ``s_t``, strictly increasing) is the
smoothed marginal ``p(x_t | y_0..y_m)`` where m is the last frame with ``s_m <= s_t + lag``:
exactly row t of ``forward_backward`` run on frames 0..m (Shkurti 2013 sec. 2.2, restricted
to a window). :meth:`FixedLagSmoother.push` returns ``(frame, belief)`` for every frame whose
window has just become complete, i.e. once a frame later than ``s_t + lag`` arrives (or the
frame itself, when ``s_t + lag`` equals the newest time). :meth:`FixedLagSmoother.flush`
ends the sequence: the frames still pending are emitted, smoothed on what has been seen.

Consequences: ``lag = 0`` gives the forward filter (each frame is emitted on its own push);
``lag = inf`` emits nothing before :meth:`flush`, which then equals ``forward_backward``
over the whole sequence. A gap longer than the lag closes the windows of all earlier
frames without using the frame after the gap.

The forward pass is the one of :class:`BayesFilter` (the first frame is predicted from the
prior; ``dt`` is the difference of message times; ``transitions.at(dt, moved)`` between
frames). Memory holds only the frames whose window is open: lag / frame interval of them.
Frame indices count from 0 in each sequence (after construction, :meth:`reset` or
:meth:`flush`).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from streamplace.errors import UsageError
from streamplace.temporal._checks import FloatArray, float_array, nonnegative_number
from streamplace.temporal.bayes import forward_step
from streamplace.temporal.smoothing import smooth_window
from streamplace.temporal.transitions import Transitions

_Due = Callable[[float], bool]


class Smoothed(NamedTuple):
    """One emitted decision: the frame's index in its sequence and its smoothed belief."""

    frame: int
    belief: FloatArray


class _Pending(NamedTuple):
    frame: int
    time_s: float
    alpha: FloatArray
    effective: FloatArray
    matrix_in: FloatArray | None


class FixedLagSmoother:
    """Fixed-lag smoother: decisions ``lag_seconds`` of message time behind the newest frame."""

    def __init__(self, transitions: Transitions, lag_seconds: float) -> None:
        if not isinstance(transitions, Transitions):
            raise UsageError(
                f"FixedLagSmoother needs a Transitions, got {type(transitions).__name__}."
            )
        self._transitions = transitions
        self._lag = nonnegative_number(lag_seconds, "lag_seconds", allow_inf=True)
        self._pending: deque[_Pending] = deque()
        self._belief = transitions.prior.copy()
        self._last_time: float | None = None
        self._count = 0

    @property
    def lag_seconds(self) -> float:
        """The lag in seconds of message time (may be ``inf``)."""
        return self._lag

    @property
    def filtered(self) -> FloatArray:
        """A copy of the forward (filtered) belief at the newest frame (prior if none)."""
        return self._belief.copy()

    @property
    def last_step(self) -> tuple[FloatArray | None, FloatArray]:
        """The newest frame's transition matrix (None for a sequence's first frame) and
        effective likelihood (see :func:`~streamplace.temporal.bayes.forward_step`): what
        an offline smoother needs to reproduce this filter exactly. Not copies."""
        if self._last_step is None:
            raise UsageError("no frame pushed since the last flush or reset.")
        return self._last_step

    @property
    def pending(self) -> int:
        """Number of frames pushed whose decision has not been emitted yet."""
        return len(self._pending)

    def reset(self) -> None:
        """Drop pending frames without emitting them; the next push starts a sequence."""
        self._pending.clear()
        self._belief = self._transitions.prior.copy()
        self._last_time = None
        self._count = 0
        self._last_step: tuple[FloatArray | None, FloatArray] | None = None

    def push(
        self, time_s: float, likelihood: ArrayLike | None, moved: float | None = None
    ) -> list[Smoothed]:
        """Add a frame at message time ``time_s`` (seconds, strictly increasing).

        ``likelihood``: (R,) finite >= 0, or ``None`` for a rejected frame; ``moved``: metres
        travelled since the previous frame, ``None`` if unknown. Returns the decisions whose
        lag window is now complete, oldest first (possibly none).
        """
        now = float(time_s)
        if not math.isfinite(now):
            raise UsageError(f"time_s must be finite, got {time_s!r}.")
        if self._last_time is not None and now <= self._last_time:
            raise UsageError(
                f"time_s must increase: {now!r} after {self._last_time!r} (message time)."
            )
        n_rooms = self._transitions.n_rooms
        lik = None
        if likelihood is not None:
            lik = float_array(likelihood, "likelihood", 1)
            if lik.shape != (n_rooms,):
                raise UsageError(f"likelihood must have shape ({n_rooms},), got {lik.shape}.")
        out = self._emit(lambda t: t + self._lag < now)
        matrix = None
        if self._last_time is not None:
            matrix = self._transitions.at(now - self._last_time, moved)
        self._belief, effective = forward_step(self._belief, matrix, self._transitions.prior, lik)
        self._pending.append(_Pending(self._count, now, self._belief, effective, matrix))
        self._last_step = (matrix, effective)
        self._count += 1
        self._last_time = now
        out.extend(self._emit(lambda t: t + self._lag <= now))
        return out

    def flush(self) -> list[Smoothed]:
        """Emit every pending frame, smoothed on the frames seen; then :meth:`reset`."""
        out = self._emit(lambda _t: True)
        self.reset()
        return out

    def _emit(self, due: _Due) -> list[Smoothed]:
        ready = 0
        for frame in self._pending:
            if not due(frame.time_s):
                break
            ready += 1
        if ready == 0:
            return []
        frames = list(self._pending)
        alphas = np.array([f.alpha for f in frames])
        effective = np.array([f.effective for f in frames])
        n_rooms = self._transitions.n_rooms
        stack = np.empty((len(frames) - 1, n_rooms, n_rooms), dtype=np.float64)
        for k, f in enumerate(frames[1:]):
            assert f.matrix_in is not None  # only a sequence's first frame has none
            stack[k] = f.matrix_in
        beliefs = smooth_window(alphas, effective, stack, ready)
        out = []
        for k in range(ready):
            frame = self._pending.popleft()
            out.append(Smoothed(frame.frame, beliefs[k]))
        return out
