"""Batch inference over a whole sequence: forward filter, forward-backward smoother, Viterbi.

Model (an HMM over rooms, Hasasneh 2012 eq. 2.7): frame 0 is predicted from the prior
``pi``; frame ``t >= 1`` from frame ``t - 1`` through ``A_t = matrices[t - 1]``
(``A_t[i, j] = P(x_t = j | x_{t-1} = i)``), and observed through the likelihood ``L_t``.

* :func:`forward_filter`: ``alpha_t ∝ L_t ⊙ A_t^T alpha_{t-1}``, ``alpha_0 ∝ L_0 ⊙ pi``,
  i.e. ``p(x_t | y_0..y_t)``, the filtering density of Shkurti (2013) sec. 2.1.
* :func:`forward_backward`: ``beta_{N-1} = 1``, ``beta_t ∝ A_{t+1} (L_{t+1} ⊙ beta_{t+1})``,
  ``gamma_t ∝ alpha_t ⊙ beta_t = p(x_t | y_0..y_{N-1})``, the smoothing density of Shkurti
  (2013) sec. 2.2 (per-frame marginals). Each ``alpha`` and ``beta`` is normalized per step,
  so no underflow on long sequences. ``gamma_{N-1} = alpha_{N-1}``.
* :func:`viterbi`: ``argmax_x p(x_0..x_{N-1} | y)``, by max-product in log space
  (``log 0 = -inf``), ties broken towards the lowest room index.

Conventions. ``matrices`` is one (R, R) matrix for every step or an (N-1, R, R) stack (a
list of N-1 matrices works), e.g. ``Transitions.stack(dts, moved)``. ``observed`` is an
optional (N,) boolean mask; ``False`` marks a rejected frame, whose likelihood row is
ignored (its values may be anything, even NaN). A uniform likelihood row is equivalent: it
leaves the prediction unchanged. Likelihoods are used exactly as :class:`BayesFilter` uses
them: scaled to max 1, and a frame whose likelihood product with the prediction is all zero
counts as unobserved. So ``forward_filter`` equals the streaming filter frame by frame and
all three functions share one model.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from streamplace.errors import UsageError
from streamplace.temporal._checks import FloatArray, distribution, float_array, matrix_stack
from streamplace.temporal.bayes import forward_step


def _inputs(
    likelihoods: ArrayLike, matrices: ArrayLike, prior: ArrayLike, observed: ArrayLike | None
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    pi = distribution(prior, "prior")
    n_rooms = pi.size
    try:
        raw = np.array(likelihoods, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise UsageError(f"likelihoods must be an (N, R) array of numbers ({error}).") from None
    if raw.ndim != 2 or raw.shape[1] != n_rooms:
        raise UsageError(f"likelihoods must have shape (N, {n_rooms}), got {raw.shape}.")
    n_frames = raw.shape[0]
    if observed is None:
        mask = np.ones(n_frames, dtype=np.bool_)
    else:
        mask = np.asarray(observed)
        if mask.shape != (n_frames,) or mask.dtype != np.bool_:
            raise UsageError(f"observed must be a boolean array of shape ({n_frames},).")
    raw[~mask] = 1.0
    liks = float_array(raw, "likelihoods", 2)
    stack = matrix_stack(matrices, "matrices", max(n_frames - 1, 0), n_rooms)
    return liks, stack, pi, mask


def _forward(
    liks: FloatArray, stack: FloatArray, pi: FloatArray, mask: NDArray[np.bool_]
) -> tuple[FloatArray, FloatArray]:
    """Filtered beliefs (N, R) and effective likelihoods (N, R)."""
    alphas = np.empty_like(liks)
    effective = np.empty_like(liks)
    belief = pi
    for t in range(liks.shape[0]):
        matrix = None if t == 0 else stack[t - 1]
        lik = liks[t] if mask[t] else None
        belief, effective[t] = forward_step(belief, matrix, pi, lik)
        alphas[t] = belief
    return alphas, effective


def smooth_window(
    alphas: FloatArray, effective: FloatArray, stack: FloatArray, count: int | None = None
) -> FloatArray:
    """Unchecked backward pass: smoothed marginals of the first ``count`` rows (all if None).

    ``alphas`` (W, R) filtered beliefs of W consecutive frames, ``effective`` their effective
    likelihoods, ``stack`` (W-1, R, R) the matrices between them. The marginals condition on
    everything up to the last of the W frames.
    """
    n = alphas.shape[0]
    wanted = n if count is None else count
    out = np.empty((wanted, alphas.shape[1]), dtype=np.float64)
    beta = np.ones(alphas.shape[1], dtype=np.float64)
    for t in range(n - 1, -1, -1):
        if t < wanted:
            joint = alphas[t] * beta
            total = float(joint.sum())
            out[t] = joint / total if np.isfinite(total) and total > 0.0 else alphas[t]
        if t == 0:
            break
        message = stack[t - 1] @ (effective[t] * beta)
        top = float(message.max())
        beta = message / top if np.isfinite(top) and top > 0.0 else np.ones_like(beta)
    return out


def forward_filter(
    likelihoods: ArrayLike,
    matrices: ArrayLike,
    prior: ArrayLike,
    observed: ArrayLike | None = None,
) -> FloatArray:
    """(N, R) filtered beliefs ``p(x_t | y_0..y_t)``, identical to stepping a BayesFilter."""
    return _forward(*_inputs(likelihoods, matrices, prior, observed))[0]


def forward_backward(
    likelihoods: ArrayLike,
    matrices: ArrayLike,
    prior: ArrayLike,
    observed: ArrayLike | None = None,
) -> FloatArray:
    """(N, R) smoothed marginals ``p(x_t | y_0..y_{N-1})``; the last row is the filtered one."""
    liks, stack, pi, mask = _inputs(likelihoods, matrices, prior, observed)
    alphas, effective = _forward(liks, stack, pi, mask)
    if liks.shape[0] == 0:
        return alphas
    return smooth_window(alphas, effective, stack)


def viterbi(
    likelihoods: ArrayLike,
    matrices: ArrayLike,
    prior: ArrayLike,
    observed: ArrayLike | None = None,
) -> NDArray[np.int64]:
    """(N,) most probable room sequence (max-product, log space, lowest index on ties).

    Uses the effective likelihoods of the forward filter, so a frame the filter ignored
    (all-zero evidence against the prediction) is ignored here too and a finite-probability
    path always exists.
    """
    liks, stack, pi, mask = _inputs(likelihoods, matrices, prior, observed)
    if liks.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    _, effective = _forward(liks, stack, pi, mask)
    return viterbi_path(effective, stack, pi)


def viterbi_path(effective: FloatArray, stack: FloatArray, pi: FloatArray) -> NDArray[np.int64]:
    """Unchecked max-product pass of :func:`viterbi` over the forward filter's effective
    likelihoods (N >= 1, R), the (N-1, R, R) matrices and the prior: for a caller that holds
    the filter's own steps (the replay), as :func:`smooth_window` is for smoothing."""
    n_frames, n_rooms = effective.shape
    path = np.zeros(n_frames, dtype=np.int64)
    with np.errstate(divide="ignore"):
        log_e = np.log(effective)
        log_a = np.log(stack)
        score = np.log(pi) + log_e[0]
    back = np.zeros((n_frames, n_rooms), dtype=np.int64)
    for t in range(1, n_frames):
        candidates = score[:, None] + log_a[t - 1]
        back[t] = np.argmax(candidates, axis=0)
        score = candidates[back[t], np.arange(n_rooms)] + log_e[t]
        top = float(score.max())
        if np.isfinite(top):
            score = score - top
    path[-1] = int(np.argmax(score))
    for t in range(n_frames - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return path
