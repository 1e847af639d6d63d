"""Calibration of the per-frame classifier's posteriors into Bayes-filter likelihoods.

Contract. The classifier (DBN + softmax, Hasasneh 2012) gives ``p(r | I_t)`` per frame, which
is overconfident. Three pure functions:

* :func:`temper`: ``q(r) = p(r)^(1/T) / sum_r' p(r')^(1/T)``, in log space. For a softmax
  posterior this is exactly temperature scaling of the logits, ``softmax(z / T)``
  (Guo et al. 2017, "On calibration of modern neural networks"). A zero stays zero; a row of
  all zeros becomes uniform.
* :func:`likelihood`: Bayes' rule turned round, ``p(I_t | r) ∝ q(r | I_t) / pi(r)^b``, the
  tempered posterior divided by the class prior the classifier was trained under, raised to
  the prior exponent ``b`` (1: Bayes' rule for a calibrated posterior), scaled so each row's
  maximum is 1 (the scale cancels in the filter update, Hasasneh 2012 eq. 2.7).
* :func:`frame_temperatures`, :func:`frame_likelihoods`: the filter's temperature and
  likelihood of each frame, a rejected one's (below the rejection threshold) tempered
  :data:`REJECTED_TEMPERATURE_FACTOR` times more (or none, as model files before format
  version 5 were calibrated).
* :func:`fit_temperature`: ``T* = argmin_T -mean_t log q_T(y_t | I_t)`` on held-out frames,
  a 1-D search in ``log T`` (log grid, then golden-section refinement). The objective is
  convex in ``1/T`` (a log-sum-exp of a linear function of ``1/T`` minus a linear term), so
  it is unimodal in ``log T`` and the search finds the global minimum within ``bounds``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from streamplace.errors import UsageError
from streamplace.temporal._checks import FloatArray, distribution, float_array, positive_number

#: How many times more a frame the classifier rejects (its largest posterior below the
#: threshold, Hasasneh 2012 sec. 5.5) is tempered than an accepted one, in the filter's
#: likelihood: weak evidence, not none. The threshold says the frame's own answer is not to be
#: trusted; its posterior still leans toward the right room more often than the filter's
#: prediction alone, on the drives measured (docs/measurements.md, "Dynamics regimes").
REJECTED_TEMPERATURE_FACTOR = 8.0
#: Number of log-spaced temperatures scanned before the golden-section refinement.
GRID_POINTS = 49
#: Golden-section iterations (each shrinks the bracket by 0.618; 60 is far below 1e-9).
GOLDEN_ITERATIONS = 60
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0


def _log(values: FloatArray) -> FloatArray:
    with np.errstate(divide="ignore"):
        logs: FloatArray = np.log(values)
    return logs


def _normalize_logs(logs: FloatArray) -> FloatArray:
    """Row-wise ``exp(logs) / sum exp(logs)``; rows that are all ``-inf`` become uniform."""
    top = np.max(logs, axis=-1, keepdims=True)
    dead = ~np.isfinite(top)
    shifted = np.where(dead, 0.0, logs - np.where(dead, 0.0, top))
    weights = np.exp(shifted)
    out: FloatArray = weights / weights.sum(axis=-1, keepdims=True)
    return out


def temper(posterior: ArrayLike, temperature: float) -> FloatArray:
    """Tempered posterior ``p^(1/T)`` renormalized per row; (R,) or (N, R) in, same shape out.

    Computed as ``softmax(log p / T)``. Rows need not sum to 1 (they are renormalized);
    entries must be finite and >= 0. ``temperature`` must be in (0, inf).
    """
    t = positive_number(temperature, "temperature")
    p = float_array(posterior, "posterior", (1, 2))
    if p.shape[-1] == 0:
        raise UsageError("posterior has no rooms (last dimension is 0).")
    return _normalize_logs(_log(p) / t)


def frame_temperatures(
    posteriors: ArrayLike,
    temperature: float,
    threshold: float,
    rejected_factor: float | None = REJECTED_TEMPERATURE_FACTOR,
) -> FloatArray:
    """(N,) the temperature of each row of ``posteriors`` (N, R) in the filter's likelihood:
    ``temperature`` for a row whose largest posterior reaches ``threshold``,
    ``rejected_factor`` times it for one below, NaN (no evidence) for one below when
    ``rejected_factor`` is None."""
    p = float_array(posteriors, "posteriors", 2)
    t = positive_number(temperature, "temperature")
    hot = math.nan
    if rejected_factor is not None:
        hot = t * positive_number(rejected_factor, "rejected_factor")
    accepted = p.max(axis=1) >= threshold if p.shape[0] else np.zeros(0, dtype=bool)
    out: FloatArray = np.where(accepted, t, hot)
    return out


def frame_likelihoods(
    posteriors: ArrayLike,
    prior: ArrayLike,
    temperature: float,
    prior_exponent: float,
    threshold: float,
    rejected_factor: float | None = REJECTED_TEMPERATURE_FACTOR,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """The filter's likelihood of each row of ``posteriors`` (N, R), :func:`likelihood` at
    its :func:`frame_temperatures` temperature, and which rows are evidence (a row of no
    evidence keeps its row of ones, not applied)."""
    p = float_array(posteriors, "posteriors", 2)
    temps = frame_temperatures(p, temperature, threshold, rejected_factor)
    out = np.ones_like(p)
    for t in np.unique(temps[~np.isnan(temps)]):
        rows = temps == t
        out[rows] = likelihood(p[rows], prior, float(t), prior_exponent)
    return out, ~np.isnan(temps)


def likelihood(
    posterior: ArrayLike, prior: ArrayLike, temperature: float, prior_exponent: float = 1.0
) -> FloatArray:
    """Observation likelihood ``p(I | r) ∝ temper(p(r | I), T)(r) / pi(r)^b``, max 1 per row.

    Bayes' rule gives the likelihood, up to a constant, as the *calibrated* posterior
    divided by the class prior ``pi`` the classifier was trained under (thesis eq. 2.7 with
    Bayes' rule on the softmax output): ``b = 1``. Calibration here is temperature scaling of
    the posterior (:func:`temper`), which flattens it toward *uniform*, not toward the prior:
    divided by the whole prior, a flattened posterior becomes evidence for the rarest rooms.
    The prior exponent ``b`` in [0, 1] says how much of the prior to divide out; ``train``
    fits it with T on held-out frames (``b = 0``: the tempered posterior itself). ``prior``
    is (R,), strictly positive. The result is finite and >= 0; a row of all-zero posteriors
    gives ``1 / pi^b`` scaled (the likelihood of a uniform posterior). Shape as
    ``posterior``: (R,) or (N, R).
    """
    t = positive_number(temperature, "temperature")
    b = float(prior_exponent)
    if not 0.0 <= b <= 1.0:
        raise UsageError(f"prior_exponent must be in [0, 1], got {prior_exponent!r}.")
    p = float_array(posterior, "posterior", (1, 2))
    n_rooms = p.shape[-1]
    pi = distribution(prior, "prior", n_rooms)
    if np.any(pi <= 0.0):
        raise UsageError("prior must be > 0 for every room to divide the posterior by it.")
    logs = _log(_normalize_logs(_log(p) / t)) - b * np.log(pi)
    top = np.max(logs, axis=-1, keepdims=True)
    out: FloatArray = np.exp(logs - top)
    return out


def _mean_nll(log_p: FloatArray, log_p_true: FloatArray, temperature: float) -> float:
    """``-mean(log q_T(y))`` with ``log q_T = log p / T - logsumexp(log p / T)``."""
    scaled = log_p / temperature
    top = scaled.max(axis=1)
    lse = top + np.log(np.exp(scaled - top[:, None]).sum(axis=1))
    return float(np.mean(lse - log_p_true / temperature))


def fit_temperature(
    posterior: ArrayLike,
    truth: ArrayLike,
    *,
    bounds: tuple[float, float] = (0.05, 20.0),
    eps: float = 1e-12,
) -> float:
    """Temperature T in ``bounds`` minimizing the mean NLL of ``temper(posterior, T)``.

    ``posterior`` (N, R) on held-out frames, ``truth`` (N,) integer rooms; frames with truth
    -1 are ignored. Posteriors are clipped below at ``eps`` for the fit only (a zero on the
    true room would make the NLL infinite for every T). Temperature scaling (Guo et al. 2017)
    applied to posteriors: ``p^(1/T)`` renormalized equals ``softmax(logits / T)``.
    Search: NLL on a log grid of ``GRID_POINTS`` temperatures, then golden-section search in
    ``log T`` on the bracket around the best grid point. Deterministic.
    """
    low, high = (float(b) for b in bounds)
    if not (0.0 < low < high < math.inf):
        raise UsageError(f"bounds must satisfy 0 < low < high < inf, got {bounds!r}.")
    floor_eps = float(eps)
    if not 0.0 < floor_eps < 1.0:
        raise UsageError(f"eps must be in (0, 1), got {eps!r}.")
    p = float_array(posterior, "posterior", 2)
    labels = np.asarray(truth)
    if labels.ndim != 1 or labels.shape[0] != p.shape[0]:
        raise UsageError(f"truth must have shape ({p.shape[0]},), got {labels.shape}.")
    if labels.size and labels.dtype.kind not in "iu":
        raise UsageError(f"truth must hold integer rooms, got dtype {labels.dtype}.")
    labels = labels.astype(np.int64)
    n_rooms = p.shape[1]
    if np.any((labels < -1) | (labels >= n_rooms)):
        raise UsageError(f"truth holds rooms outside -1..{n_rooms - 1}.")
    keep = labels >= 0
    if not np.any(keep):
        raise UsageError("fit_temperature needs at least one frame with a known room.")
    sums = p[keep].sum(axis=1, keepdims=True)
    if np.any(sums <= 0.0):
        raise UsageError("posterior has an all-zero row on a frame with a known room.")
    log_p = np.log(np.maximum(p[keep] / sums, floor_eps))
    log_true = log_p[np.arange(log_p.shape[0]), labels[keep]]

    def objective(log_t: float) -> float:
        return _mean_nll(log_p, log_true, math.exp(log_t))

    grid = np.linspace(math.log(low), math.log(high), GRID_POINTS)
    values = [objective(float(g)) for g in grid]
    best = int(np.argmin(values))
    a = float(grid[max(best - 1, 0)])
    b = float(grid[min(best + 1, GRID_POINTS - 1)])
    c = b - _INV_PHI * (b - a)
    d = a + _INV_PHI * (b - a)
    fc, fd = objective(c), objective(d)
    for _ in range(GOLDEN_ITERATIONS):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - _INV_PHI * (b - a)
            fc = objective(c)
        else:
            a, c, fc = c, d, fd
            d = a + _INV_PHI * (b - a)
            fd = objective(d)
    candidates = [(values[best], float(grid[best])), (fc, c), (fd, d)]
    _, log_best = min(candidates)
    return float(min(max(math.exp(log_best), low), high))
