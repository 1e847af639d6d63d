"""The forward Bayes filter over rooms (an HMM forward pass), Hasasneh (2012) eq. 2.7:

    ``Bel(x_t) ∝ P(y_t | x_t) sum_{x_{t-1}} P(x_t | x_{t-1}) Bel(x_{t-1})``

split into a prediction ``b^-_t = T_t^T b_{t-1}`` (:func:`predict`) and a measurement update
``b_t ∝ L_t ⊙ b^-_t`` (:func:`update`), as in the Bayesian filtering section of Shkurti
(2013), which estimates ``p(x_t | z_1, ..., z_t)``.

Contract. Beliefs are (R,) float64 arrays, finite, >= 0, summing to 1, always, for any
finite non-negative likelihood: when ``L ⊙ b^-`` is all zero (the evidence contradicts the
prediction) the update returns the prediction unchanged, i.e. that frame's likelihood is
treated as uniform. The scale of a likelihood is irrelevant; a uniform likelihood leaves the
prediction unchanged. Functions are pure: inputs are never modified, new arrays returned.

:class:`BayesFilter` streams this over frames. After construction or :meth:`~BayesFilter.reset`
the first frame is treated as a frame after a long gap: its prediction is the room prior,
whatever ``dt`` says. A frame without a likelihood (``None``: no evidence, as for a frame
whose JPEG could not be read) is predicted but not updated.
"""

from __future__ import annotations

import functools
import math
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike

from streamplace.errors import UsageError
from streamplace.temporal._checks import FloatArray, distribution, float_array
from streamplace.temporal.transitions import Transitions


@functools.cache
def _discrete_bayes() -> ModuleType:
    """filterpy's ``discrete_bayes``, imported when a filter first updates: filterpy imports
    every part of itself, scipy.stats included (about 0.9 s), which a command that never
    filters (``--help``, ``pack``, ``info``, ``render``) should not wait for."""
    from filterpy import discrete_bayes

    module: ModuleType = discrete_bayes
    return module


def _predict(belief: FloatArray, matrix: FloatArray) -> FloatArray:
    """Unchecked ``T^T b`` renormalized (the sum is 1 up to rounding for valid inputs)."""
    predicted: FloatArray = matrix.T @ belief
    total = float(predicted.sum())
    if not math.isfinite(total) or total <= 0.0:
        return belief.copy()
    return predicted / total


def _update(prior: FloatArray, likelihood: FloatArray) -> tuple[FloatArray, FloatArray | None]:
    """Unchecked measurement update; also the likelihood it applied (None: not applied).

    The likelihood is first scaled to max 1 (no overflow); that scaled likelihood is the one
    returned. filterpy's ``update`` returns NaN on an all-zero product, in which case the
    prior is returned and ``None``.
    """
    top = float(likelihood.max())
    if not top > 0.0:  # all zero (or NaN): no evidence
        return prior.copy(), None
    scaled = likelihood / top
    # filterpy divides by the product's sum: NaN when it is zero, so that case is caught
    # first (for non-negative inputs, a zero sum is an all-zero product)
    if not float(scaled @ prior) > 0.0:
        return prior.copy(), None
    posterior = np.asarray(_discrete_bayes().update(scaled, prior), dtype=np.float64)
    if abs(float(posterior.sum()) - 1.0) > 1e-9:  # an underflow no rescaling can save
        return prior.copy(), None
    return posterior, scaled


def forward_step(
    belief: FloatArray,
    matrix: FloatArray | None,
    prior: FloatArray,
    likelihood: FloatArray | None,
) -> tuple[FloatArray, FloatArray]:
    """One unchecked filter step: ``(new belief, effective likelihood)``.

    ``matrix`` ``None`` starts a sequence (the prediction is ``prior``). The effective
    likelihood is the one applied: ``likelihood`` scaled to max 1, or all ones when it is
    ``None`` (no evidence) or its product with the prediction is all zero. Replaying the
    effective likelihoods through eq. 2.7 reproduces the filter exactly, which is what the
    smoothers rely on.
    """
    predicted = prior.copy() if matrix is None else _predict(belief, matrix)
    if likelihood is None:
        return predicted, np.ones(prior.shape[0], dtype=np.float64)
    posterior, applied = _update(predicted, likelihood)
    if applied is None:
        return posterior, np.ones(prior.shape[0], dtype=np.float64)
    return posterior, applied


def predict(belief: ArrayLike, matrix: ArrayLike) -> FloatArray:
    """Prediction ``b^- = T^T b`` (``matrix[i, j] = P(j | i)``), renormalized. New array."""
    b = distribution(belief, "belief")
    t = float_array(matrix, "matrix", 2)
    if t.shape != (b.size, b.size):
        raise UsageError(f"matrix must have shape ({b.size}, {b.size}), got {t.shape}.")
    return _predict(b, t)


def update(prior: ArrayLike, likelihood: ArrayLike) -> FloatArray:
    """Measurement update ``b ∝ L ⊙ b^-`` via ``filterpy.discrete_bayes.update``.

    Returns the (normalized) prior when the product is all zero. ``likelihood`` must be
    finite and >= 0 with the prior's shape. New array.
    """
    b = distribution(prior, "prior")
    lik = float_array(likelihood, "likelihood", 1)
    if lik.shape != b.shape:
        raise UsageError(f"likelihood must have shape {b.shape}, got {lik.shape}.")
    return _update(b, lik)[0]


class BayesFilter:
    """Streaming forward filter: holds only the belief (and whether a sequence has started).

    ``step(likelihood, dt, moved)`` predicts with ``transitions.at(dt, moved)`` and updates
    with ``likelihood`` (``None``: rejected frame, prediction only). The first step after
    construction or :meth:`reset` predicts the prior (a frame after a long gap).
    """

    def __init__(self, transitions: Transitions) -> None:
        if not isinstance(transitions, Transitions):
            raise UsageError(f"BayesFilter needs a Transitions, got {type(transitions).__name__}.")
        self._transitions = transitions
        self._belief = transitions.prior.copy()
        self._started = False

    @property
    def transitions(self) -> Transitions:
        """The transition model."""
        return self._transitions

    @property
    def belief(self) -> FloatArray:
        """A copy of the current belief (the prior after :meth:`reset`)."""
        return self._belief.copy()

    def reset(self) -> None:
        """Start a new sequence: belief := prior; the next step ignores its ``dt``."""
        self._belief = self._transitions.prior.copy()
        self._started = False

    def step(
        self, likelihood: ArrayLike | None, dt: float, moved: float | None = None
    ) -> FloatArray:
        """Advance one frame; returns the new belief (a new array).

        ``dt``: message-time seconds since the previous frame; ``moved``: metres travelled
        since then (``None`` if unknown). Both are ignored on the first step of a sequence.
        """
        belief, _ = self.step_detail(likelihood, dt, moved)
        return belief

    def step_detail(
        self, likelihood: ArrayLike | None, dt: float, moved: float | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """As :meth:`step`, returning ``(belief, effective_likelihood)``.

        The effective likelihood is the one the update applied: the likelihood scaled to
        max 1, or all ones for a rejected frame or one whose product with the prediction is
        all zero. It is what a smoother needs to reproduce this filter exactly.
        """
        n_rooms = self._transitions.n_rooms
        if likelihood is None:
            lik = None
        else:
            lik = float_array(likelihood, "likelihood", 1)
            if lik.shape != (n_rooms,):
                raise UsageError(f"likelihood must have shape ({n_rooms},), got {lik.shape}.")
        matrix = self._transitions.at(dt, moved) if self._started else None
        self._belief, effective = forward_step(self._belief, matrix, self._transitions.prior, lik)
        self._started = True
        return self._belief.copy(), effective
