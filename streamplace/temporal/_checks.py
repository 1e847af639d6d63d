"""Private argument checks and small pure helpers shared by the temporal modules.

Every check raises :class:`streamplace.errors.UsageError` with a one-line message and
returns a new float64 array (inputs are never modified).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from streamplace.errors import UsageError

FloatArray = NDArray[np.float64]

#: Tolerance for "sums to one" on rows of stochastic matrices and on distributions.
STOCHASTIC_TOLERANCE = 1e-6


def positive_number(value: float, name: str, *, allow_inf: bool = False) -> float:
    """``value`` as a float, checked to be > 0 (and finite unless ``allow_inf``)."""
    number = float(value)
    if math.isnan(number) or number <= 0.0 or (math.isinf(number) and not allow_inf):
        bound = "(0, inf]" if allow_inf else "(0, inf)"
        raise UsageError(f"{name} must be in {bound}, got {value!r}.")
    return number


def nonnegative_number(value: float, name: str, *, allow_inf: bool = False) -> float:
    """``value`` as a float, checked to be >= 0 (and finite unless ``allow_inf``)."""
    number = float(value)
    if math.isnan(number) or number < 0.0 or (math.isinf(number) and not allow_inf):
        bound = "[0, inf]" if allow_inf else "[0, inf)"
        raise UsageError(f"{name} must be in {bound}, got {value!r}.")
    return number


def unit_probability(value: float, name: str, *, low_open: bool = False) -> float:
    """``value`` as a float in [0, 1] (in (0, 1] when ``low_open``)."""
    number = float(value)
    if not (0.0 <= number <= 1.0) or (low_open and number == 0.0):
        raise UsageError(f"{name} must be in {'(0' if low_open else '[0'}, 1], got {value!r}.")
    return number


def optional_scale(value: float | None, name: str) -> float | None:
    """``value`` as a float in (0, inf), or None."""
    if value is None:
        return None
    number = float(value)
    if not (0.0 < number < math.inf):
        raise UsageError(f"{name} must be a positive number or None, got {value!r}.")
    return number


def float_array(values: ArrayLike, name: str, ndim: int | tuple[int, ...]) -> FloatArray:
    """A new float64 array of ``values`` with ``ndim`` dimensions, all finite and >= 0."""
    try:
        array = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise UsageError(f"{name} must be an array of numbers ({error}).") from None
    allowed = (ndim,) if isinstance(ndim, int) else ndim
    if array.ndim not in allowed:
        raise UsageError(
            f"{name} must have {' or '.join(map(str, allowed))} dimensions, "
            f"got shape {array.shape}."
        )
    if not np.all(np.isfinite(array)):
        raise UsageError(f"{name} must be finite (no NaN or inf).")
    if np.any(array < 0.0):
        raise UsageError(f"{name} must be >= 0 everywhere.")
    return array


def distribution(values: ArrayLike, name: str, n_rooms: int | None = None) -> FloatArray:
    """A new (R,) probability vector: finite, >= 0, summing to 1 (renormalized exactly)."""
    array = float_array(values, name, 1)
    if array.size == 0 or (n_rooms is not None and array.shape != (n_rooms,)):
        expected = f"({n_rooms},)" if n_rooms is not None else "(R,) with R >= 1"
        raise UsageError(f"{name} must have shape {expected}, got {array.shape}.")
    total = float(array.sum())
    if abs(total - 1.0) > STOCHASTIC_TOLERANCE:
        raise UsageError(f"{name} must sum to 1, sums to {total:.9g}.")
    return array / total


def stochastic_matrix(values: ArrayLike, name: str, n_rooms: int | None = None) -> FloatArray:
    """A new (R, R) row-stochastic matrix (rows renormalized exactly)."""
    array = float_array(values, name, 2)
    rows = array.shape[0]
    if rows == 0 or array.shape != (rows, rows) or (n_rooms is not None and rows != n_rooms):
        expected = f"({n_rooms}, {n_rooms})" if n_rooms is not None else "(R, R) with R >= 1"
        raise UsageError(f"{name} must have shape {expected}, got {array.shape}.")
    sums = array.sum(axis=1)
    worst = int(np.argmax(np.abs(sums - 1.0)))
    if abs(float(sums[worst]) - 1.0) > STOCHASTIC_TOLERANCE:
        raise UsageError(
            f"{name} is not row-stochastic: row {worst} sums to {float(sums[worst]):.9g}."
        )
    normalized: FloatArray = array / sums[:, None]
    return normalized


def matrix_stack(values: ArrayLike, name: str, n_steps: int, n_rooms: int) -> FloatArray:
    """A new (n_steps, R, R) stack of row-stochastic matrices; one (R, R) matrix is repeated."""
    array = float_array(values, name, (2, 3))
    if array.ndim == 2:
        single = stochastic_matrix(array, name, n_rooms)
        return np.repeat(single[None, :, :], n_steps, axis=0)
    if array.shape != (n_steps, n_rooms, n_rooms):
        raise UsageError(
            f"{name} must have shape ({n_rooms}, {n_rooms}) or "
            f"({n_steps}, {n_rooms}, {n_rooms}) (one matrix per step between frames), "
            f"got {array.shape}."
        )
    sums = array.sum(axis=2)
    bad = np.abs(sums - 1.0) > STOCHASTIC_TOLERANCE
    if np.any(bad):
        step, row = (int(i) for i in np.argwhere(bad)[0])
        total = float(sums[step, row])
        raise UsageError(f"{name}[{step}] is not row-stochastic: row {row} sums to {total:.9g}.")
    stack: FloatArray = array / sums[:, :, None]
    return stack


def frozen(array: FloatArray) -> FloatArray:
    """``array`` marked read-only (for arrays stored in frozen dataclasses)."""
    array.setflags(write=False)
    return array
