"""Room transition models for the Bayes filter over rooms: P(room_t | room_{t-1}, dt, moved).

Contract. A :class:`Transitions` holds a row-stochastic per-step matrix ``T`` with
``T[i, j] = P(room_t = j | room_{t-1} = i)`` for one nominal frame step (``step_seconds``,
about 0.204 s on COLD), the room prior ``pi`` and two interval parameters.
:meth:`Transitions.at` turns it into the matrix for one actual interval between two frames:

* motion-aware (when the robot's travelled distance ``moved`` is known and ``step_metres``,
  the nominal distance per step, is set): ``T_m = I + a (T - I)`` with
  ``a = min(1, moved / step_metres)``. A robot that has not moved does not change room
  (``moved = 0`` gives the identity); a full step or more gives ``T``.
* time-aware: ``T_dt = w T_m + (1 - w) 1 pi^T`` with
  ``w = exp(-max(0, dt - step_seconds) / relax_seconds)``. Over a gap the prediction
  ``T_dt^T b = w T_m^T b + (1 - w) pi`` relaxes to the room prior with time constant
  ``relax_seconds`` (tau): after a gap of minutes the robot may be anywhere.

Both maps keep rows stochastic, so ``T_dt`` is always a valid transition matrix. The per-step
``T`` is either the Wu et al. (2009) model of Hasasneh (2012) sec. 2.3 (``stay`` on the
diagonal, the rest shared uniformly; :func:`uniform_stay`) or counted from training label
sequences (:func:`learned_transitions`). All functions are pure and deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from streamplace.errors import UsageError
from streamplace.temporal._checks import (
    FloatArray,
    distribution,
    frozen,
    nonnegative_number,
    positive_number,
    stochastic_matrix,
)

#: Nominal COLD frame interval in seconds (message-time spacing of std_cam images).
COLD_STEP_SECONDS = 0.204
#: Default relaxation time constant tau of the time-aware model, in seconds.
DEFAULT_RELAX_SECONDS = 30.0
#: The label used for "room unknown" in label sequences.
UNKNOWN_LABEL = -1


@dataclass(frozen=True, eq=False)
class Transitions:
    """A per-step room transition matrix, the room prior, and the interval model.

    Attributes:
        matrix: (R, R) row-stochastic, ``matrix[i, j] = P(room_t = j | room_{t-1} = i)`` for
            one nominal step of ``step_seconds`` (and ``step_metres``, when known).
        prior: (R,) room prior ``pi`` (what the belief relaxes to after a long gap).
        step_seconds: nominal frame interval; gaps up to this long use ``matrix`` as is.
        relax_seconds: tau of the time-aware relaxation to the prior (``inf``: never relax).
        step_metres: nominal distance per step for the motion-aware model, ``None`` if unknown
            (then ``moved`` is ignored by :meth:`at`).

    Arrays are stored as read-only float64 copies; rows and the prior are renormalized
    exactly after checking they sum to 1 within 1e-6.
    """

    matrix: FloatArray
    prior: FloatArray
    step_seconds: float = COLD_STEP_SECONDS
    relax_seconds: float = DEFAULT_RELAX_SECONDS
    step_metres: float | None = None

    def __post_init__(self) -> None:
        matrix = stochastic_matrix(self.matrix, "Transitions.matrix")
        n_rooms = matrix.shape[0]
        prior = distribution(self.prior, "Transitions.prior", n_rooms)
        object.__setattr__(self, "matrix", frozen(matrix))
        object.__setattr__(self, "prior", frozen(prior))
        object.__setattr__(self, "step_seconds", positive_number(self.step_seconds, "step_seconds"))
        object.__setattr__(
            self,
            "relax_seconds",
            positive_number(self.relax_seconds, "relax_seconds", allow_inf=True),
        )
        if self.step_metres is not None:
            object.__setattr__(
                self, "step_metres", positive_number(self.step_metres, "step_metres")
            )

    @property
    def n_rooms(self) -> int:
        """R, the number of rooms."""
        return int(self.matrix.shape[0])

    def relax_weight(self, dt_seconds: float) -> float:
        """``w = exp(-max(0, dt - step_seconds) / relax_seconds)``, the weight kept on ``T``."""
        dt = nonnegative_number(dt_seconds, "dt_seconds", allow_inf=True)
        excess = max(0.0, dt - self.step_seconds)
        if excess == 0.0:
            return 1.0
        return math.exp(-excess / self.relax_seconds)

    def at(self, dt_seconds: float, moved_metres: float | None = None) -> FloatArray:
        """The (R, R) transition matrix for one interval of ``dt_seconds`` (message time).

        ``T_m = I + min(1, moved / step_metres) (T - I)`` when ``moved_metres`` is given and
        ``step_metres`` is set (otherwise ``T_m = T``), then
        ``T_dt = w T_m + (1 - w) 1 pi^T`` with ``w`` from :meth:`relax_weight`.
        ``dt_seconds`` must be >= 0 (``inf`` gives the prior); ``moved_metres`` >= 0 or None.
        A new array every call; rows sum to 1.
        """
        w = self.relax_weight(dt_seconds)
        if moved_metres is not None and self.step_metres is not None:
            moved = nonnegative_number(moved_metres, "moved_metres", allow_inf=True)
            a = min(1.0, moved / self.step_metres)
            base = a * self.matrix
            base.flat[:: self.matrix.shape[0] + 1] += 1.0 - a  # the diagonal
        else:
            base = self.matrix.copy()
        if w < 1.0:
            base *= w
            base += (1.0 - w) * self.prior[None, :]
        return base

    def stack(self, dt_seconds: ArrayLike, moved_metres: ArrayLike | None = None) -> FloatArray:
        """(N-1, R, R) matrices ``at(dt[k], moved[k])`` for the N-1 steps between N frames.

        This is the ``matrices`` argument of the batch smoothers. ``moved_metres`` may be
        ``None`` (no odometry); NaN entries in it also mean "unknown" for that step.
        """
        dts = np.asarray(dt_seconds, dtype=np.float64).reshape(-1)
        if moved_metres is None:
            moves: list[float | None] = [None] * dts.size
        else:
            moved = np.asarray(moved_metres, dtype=np.float64).reshape(-1)
            if moved.shape != dts.shape:
                raise UsageError(f"moved_metres has {moved.size} steps, dt_seconds {dts.size}.")
            moves = [None if math.isnan(m) else float(m) for m in moved]
        out = np.empty((dts.size, self.n_rooms, self.n_rooms), dtype=np.float64)
        for k, (dt, move) in enumerate(zip(dts, moves, strict=True)):
            out[k] = self.at(float(dt), move)
        return out


def uniform_stay(
    n_rooms: int,
    stay: float,
    prior: ArrayLike | None = None,
    *,
    step_seconds: float = COLD_STEP_SECONDS,
    relax_seconds: float = DEFAULT_RELAX_SECONDS,
    step_metres: float | None = None,
) -> Transitions:
    """Wu et al. (2009) transitions (Hasasneh 2012, sec. 2.3): ``stay`` on the diagonal,
    ``(1 - stay) / (R - 1)`` elsewhere; ``stay`` in (0, 1] (thesis: 0.9 to 0.99).

    ``prior`` defaults to uniform. With one room the matrix is ``[[1]]``.
    """
    if isinstance(n_rooms, bool) or not isinstance(n_rooms, int | np.integer) or n_rooms < 1:
        raise UsageError(f"n_rooms must be an integer >= 1, got {n_rooms!r}.")
    p_stay = float(stay)
    if not 0.0 < p_stay <= 1.0:
        raise UsageError(f"stay must be in (0, 1], got {stay!r}.")
    r = int(n_rooms)
    if r == 1:
        matrix = np.ones((1, 1), dtype=np.float64)
    else:
        matrix = np.full((r, r), (1.0 - p_stay) / (r - 1), dtype=np.float64)
        np.fill_diagonal(matrix, p_stay)
    pi = np.full(r, 1.0 / r) if prior is None else distribution(prior, "prior", r)
    return Transitions(matrix, pi, step_seconds, relax_seconds, step_metres)


def _label_array(sequence: ArrayLike, index: int, n_rooms: int) -> NDArray[np.int64]:
    array = np.asarray(sequence)
    if array.ndim != 1 or (array.size > 0 and array.dtype.kind not in "iu"):
        raise UsageError(
            f"label sequence {index} must be a 1-D integer array, got {array.dtype} "
            f"of shape {array.shape}."
        )
    labels = array.astype(np.int64)
    bad = (labels < UNKNOWN_LABEL) | (labels >= n_rooms)
    if np.any(bad):
        value = int(labels[np.argmax(bad)])
        raise UsageError(f"label sequence {index} holds {value}, outside -1..{n_rooms - 1}.")
    return labels


def intervals_seconds(times: ArrayLike) -> FloatArray:
    """Intervals between consecutive message times, in seconds.

    Integer arrays are nanoseconds (differenced as integers, then scaled, so no precision is
    lost); float arrays are seconds. Never the wall clock.
    """
    array = np.asarray(times)
    if array.ndim != 1:
        raise UsageError(f"times must be 1-D, got shape {array.shape}.")
    if array.dtype.kind in "iu":
        diffs: FloatArray = np.diff(array.astype(np.int64)).astype(np.float64) * 1e-9
        return diffs
    seconds = np.asarray(array, dtype=np.float64)
    if not np.all(np.isfinite(seconds)):
        raise UsageError("times must be finite.")
    return np.diff(seconds)


def learned_transitions(
    label_sequences: Sequence[NDArray[np.int64]],
    n_rooms: int,
    *,
    pseudo_count: float = 1.0,
    floor: float = 1e-4,
    prior_pseudo_count: float = 1.0,
    times: Sequence[ArrayLike] | None = None,
    step_seconds: float | None = None,
) -> Transitions:
    """Per-step transitions counted from training label sequences (maximum a posteriori).

    ``C[i, j]`` counts consecutive frames (k, k+1) of the same sequence labelled i then j;
    pairs never cross sequences, and a pair with an unknown label (-1) is skipped. Then

        ``T_c[i, j] = (C[i, j] + pseudo_count [i == j]) / (sum_j C[i, j] + pseudo_count)``
        ``T = (1 - R floor) T_c + floor``

    so a room never seen leaving stays put, rooms that never adjoin get exactly ``floor``
    (small but non-zero: the filter can still recover from a wrong belief) and rows sum to 1.
    ``floor`` must be in (0, 1/R). The prior is the label frequency plus
    ``prior_pseudo_count`` per room, normalized.

    ``step_seconds``: given, or the median positive interval of ``times`` (one array of
    message times per sequence, ns ints or float seconds), or 0.204 s. Not both. The rest
    of the interval model is not counted: ``relax_seconds`` is the default and
    ``step_metres`` unknown (``dataclasses.replace`` sets them).
    """
    if isinstance(n_rooms, bool) or not isinstance(n_rooms, int | np.integer) or n_rooms < 1:
        raise UsageError(f"n_rooms must be an integer >= 1, got {n_rooms!r}.")
    r = int(n_rooms)
    pseudo = nonnegative_number(pseudo_count, "pseudo_count")
    prior_pseudo = nonnegative_number(prior_pseudo_count, "prior_pseudo_count")
    low = float(floor)
    if not 0.0 < low < 1.0 / r:
        raise UsageError(f"floor must be in (0, 1/R) = (0, {1.0 / r:.6g}), got {floor!r}.")
    if isinstance(label_sequences, np.ndarray) and label_sequences.ndim == 1:
        raise UsageError("label_sequences must be a sequence of 1-D label arrays, not one array.")
    counts, frequency = _pair_counts(label_sequences, r)
    rows = counts + pseudo * np.eye(r)
    totals = rows.sum(axis=1)
    # A row with no data and no pseudo count: the room stays put.
    empty = totals == 0.0
    rows[empty] = np.eye(r)[empty]
    totals[empty] = 1.0
    matrix = (1.0 - r * low) * (rows / totals[:, None]) + low
    prior_counts = frequency + prior_pseudo
    if float(prior_counts.sum()) == 0.0:
        prior_counts = np.ones(r)
    prior = prior_counts / prior_counts.sum()
    step = _step_seconds(times, step_seconds, len(label_sequences))
    return Transitions(matrix, prior, step)


def _pair_counts(
    label_sequences: Sequence[NDArray[np.int64]], n_rooms: int
) -> tuple[FloatArray, FloatArray]:
    """``C`` (R, R) of :func:`learned_transitions`, and how many frames have each label."""
    counts = np.zeros((n_rooms, n_rooms), dtype=np.float64)
    frequency = np.zeros(n_rooms, dtype=np.float64)
    for index, sequence in enumerate(label_sequences):
        labels = _label_array(sequence, index, n_rooms)
        known = labels[labels != UNKNOWN_LABEL]
        frequency += np.bincount(known, minlength=n_rooms)
        if labels.size > 1:
            src, dst = labels[:-1], labels[1:]
            keep = (src != UNKNOWN_LABEL) & (dst != UNKNOWN_LABEL)
            np.add.at(counts, (src[keep], dst[keep]), 1.0)
    return counts, frequency


def _step_seconds(
    times: Sequence[ArrayLike] | None, step_seconds: float | None, n_sequences: int
) -> float:
    if times is not None and step_seconds is not None:
        raise UsageError("give step_seconds or times, not both.")
    if step_seconds is not None:
        return positive_number(step_seconds, "step_seconds")
    if times is None:
        return COLD_STEP_SECONDS
    if len(times) != n_sequences:
        raise UsageError(f"times has {len(times)} sequences, label_sequences {n_sequences}.")
    intervals = [intervals_seconds(t) for t in times]
    joined = np.concatenate(intervals) if intervals else np.zeros(0)
    positive = joined[joined > 0.0]
    if positive.size == 0:
        raise UsageError("times hold no positive interval to estimate step_seconds from.")
    return float(np.median(positive))
