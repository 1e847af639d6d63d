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
frames). Memory holds only the frames whose window is open: lag / frame interval of them
(in buffers a few times that size, reused from frame to frame).
Frame indices count from 0 in each sequence (after construction, :meth:`reset` or
:meth:`flush`).

Checks: :meth:`FixedLagSmoother.push` checks every argument (a bad one raises
:class:`~streamplace.errors.UsageError`). :meth:`FixedLagSmoother.push_unchecked` does not
check the likelihood: for a caller that makes it with
:func:`~streamplace.temporal.calibration.likelihood` (the replay), a negative or non-finite
one breaks the belief's guarantee.
"""

from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from streamplace.errors import UsageError
from streamplace.temporal._checks import FloatArray, float_array, nonnegative_number
from streamplace.temporal.bayes import forward_step
from streamplace.temporal.smoothing import smooth_window
from streamplace.temporal.transitions import Transitions

#: Initial room, in frames, of the window buffers (they double when a window needs more).
_CAPACITY = 16


class Smoothed(NamedTuple):
    """One emitted decision: the frame's index in its sequence and its smoothed belief."""

    frame: int
    belief: FloatArray


class FixedLagSmoother:
    """Fixed-lag smoother: decisions ``lag_seconds`` of message time behind the newest frame.

    The open window is kept in buffers reused from frame to frame (the filtered beliefs,
    effective likelihoods and matrix into each frame), which the backward pass reads in
    place: a push copies no window.
    """

    def __init__(self, transitions: Transitions, lag_seconds: float) -> None:
        if not isinstance(transitions, Transitions):
            raise UsageError(
                f"FixedLagSmoother needs a Transitions, got {type(transitions).__name__}."
            )
        self._transitions = transitions
        self._lag = nonnegative_number(lag_seconds, "lag_seconds", allow_inf=True)
        n_rooms = transitions.n_rooms
        self._alphas = np.empty((_CAPACITY, n_rooms), dtype=np.float64)
        self._effective = np.empty((_CAPACITY, n_rooms), dtype=np.float64)
        self._matrices = np.empty((_CAPACITY, n_rooms, n_rooms), dtype=np.float64)
        self._deadlines: deque[float] = deque()  #: ``time + lag`` of each pending frame
        self.reset()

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
        return self._end - self._start

    def reset(self) -> None:
        """Drop pending frames without emitting them; the next push starts a sequence."""
        self._start = self._end = 0
        self._deadlines.clear()
        self._belief = self._transitions.prior.copy()
        self._last_time: float | None = None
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
        now = self._checked_time(time_s)
        lik = None
        if likelihood is not None:
            n_rooms = self._transitions.n_rooms
            lik = float_array(likelihood, "likelihood", 1)
            if lik.shape != (n_rooms,):
                raise UsageError(f"likelihood must have shape ({n_rooms},), got {lik.shape}.")
        return self._advance(now, lik, moved)

    def push_unchecked(
        self, time_s: float, likelihood: FloatArray | None, moved: float | None = None
    ) -> list[Smoothed]:
        """As :meth:`push`, for a caller that vouches for ``likelihood``: an (R,) float64
        array, finite and >= 0 (as :func:`~streamplace.temporal.calibration.likelihood`
        gives), which is then not checked. The time and ``moved`` still are."""
        return self._advance(self._checked_time(time_s), likelihood, moved)

    def flush(self) -> list[Smoothed]:
        """Emit every pending frame, smoothed on the frames seen; then :meth:`reset`."""
        out = self._emit(self.pending)
        self.reset()
        return out

    def _checked_time(self, time_s: float) -> float:
        now = float(time_s)
        if not math.isfinite(now):
            raise UsageError(f"time_s must be finite, got {time_s!r}.")
        if self._last_time is not None and now <= self._last_time:
            raise UsageError(
                f"time_s must increase: {now!r} after {self._last_time!r} (message time)."
            )
        return now

    def _advance(self, now: float, lik: FloatArray | None, moved: float | None) -> list[Smoothed]:
        """The filter step and the emissions of one push, on checked arguments."""
        deadlines = self._deadlines
        # the windows that close before this frame: they end at the previous one
        ready = 0
        for deadline in deadlines:
            if not deadline < now:
                break
            ready += 1
        out = self._emit(ready)
        matrix = None
        if self._last_time is not None:
            matrix = self._transitions.at(now - self._last_time, moved)
        self._belief, effective = forward_step(self._belief, matrix, self._transitions.prior, lik)
        row = self._row()
        self._alphas[row] = self._belief
        self._effective[row] = effective
        if matrix is not None:
            self._matrices[row] = matrix
        deadlines.append(now + self._lag)
        self._last_step = (matrix, effective)
        self._count += 1
        self._last_time = now
        # the windows that end exactly at this frame
        ready = 0
        for deadline in deadlines:
            if not deadline <= now:
                break
            ready += 1
        if ready:
            out.extend(self._emit(ready))
        return out

    def _row(self) -> int:
        """The buffer row for a new frame: the window moved to the front, or the buffers
        doubled, when it has reached their end."""
        if self._end == self._alphas.shape[0]:
            start, end = self._start, self._end
            size = end - start
            if size * 2 > self._alphas.shape[0]:
                self._alphas = _grown(self._alphas, start, end)
                self._effective = _grown(self._effective, start, end)
                self._matrices = _grown(self._matrices, start, end)
            else:
                self._alphas[:size] = self._alphas[start:end]
                self._effective[:size] = self._effective[start:end]
                self._matrices[:size] = self._matrices[start:end]
            self._start, self._end = 0, size
        row = self._end
        self._end += 1
        return row

    def _emit(self, ready: int) -> list[Smoothed]:
        """Emit the ``ready`` oldest pending frames, smoothed on the whole window."""
        if ready == 0:
            return []
        start, end = self._start, self._end
        # the matrices into the window's frames after its first
        beliefs = smooth_window(
            self._alphas[start:end],
            self._effective[start:end],
            self._matrices[start + 1 : end],
            ready,
        )
        first = self._count - (end - start)
        self._start += ready
        for _ in range(ready):
            self._deadlines.popleft()
        return [Smoothed(first + k, beliefs[k]) for k in range(ready)]


def _grown(buffer: FloatArray, start: int, end: int) -> FloatArray:
    """Rows ``start:end`` of ``buffer`` at the front of a new buffer twice its size."""
    out = np.empty((2 * buffer.shape[0], *buffer.shape[1:]), dtype=np.float64)
    out[: end - start] = buffer[start:end]
    return out
