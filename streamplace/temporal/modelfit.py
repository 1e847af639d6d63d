"""Batch inference with an observation model, and fitting its parameters on labelled data.

Batch inference (:func:`model_filter`, :func:`model_smooth`, :func:`model_viterbi`) runs
the forward filter, forward-backward smoother and Viterbi of
:mod:`streamplace.temporal.smoothing` on a model's expanded state (Shkurti 2013 sec. 2.1-2.2)
and returns room beliefs (the marginal over the auxiliary state) or a room path. The
likelihood of each frame is ``p_T(r | I_t) / pi(r)^b`` (:func:`~streamplace.temporal.
likelihood`), a frame whose largest posterior falls below ``threshold`` (the rejection
threshold of the classifier, Hasasneh 2012 sec. 5.5, passed in) tempered
:data:`~streamplace.temporal.calibration.REJECTED_TEMPERATURE_FACTOR` times more
(:func:`~streamplace.temporal.calibration.frame_likelihoods`), exactly as the replay makes it
for a model ``train`` calibrated so.

Fitting (:func:`fit_observation_model`). The objective is the mean negative log-likelihood
of the true room under the *filtered* room belief, ``-mean_t log b_t(r*_t)``, over the
labelled frames of whole segments, each filtered from the prior on its own: the use the
filter is put to (a causal answer on a drive), on segments long enough to contain room
changes (or the filtered accuracy). The search is on grids: jointly over T, b and the
model's own parameters, or by coordinate descent. Ties go to the first grid point (grids
list the HMM-like settings first). Pure and deterministic.

Choosing on few frames (:func:`one_se_choice`). Held-out blocks are few (``train`` holds
out a fifth of one drive: 80 to 280 frames in 8 to 28 blocks on the twins), and a setting
that leans hard on the filter (a high T, a sticky mode) can win there by less than the
noise between blocks, then trail every room change and ride out every run of wrong frames
on a new drive. With ``se`` > 0 the fit takes the *one-standard-error rule* (Breiman et al.
1984, "Classification and regression trees", sec. 3.4.3; Hastie, Tibshirani & Friedman
2009, "The elements of statistical learning", sec. 7.10): of the settings whose loss is
within ``se`` standard errors of the least (the error of the paired per-segment difference),
the one that trusts each frame most, the lowest T (then the least loss).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from streamplace.errors import UsageError
from streamplace.temporal._checks import FloatArray
from streamplace.temporal.bayes import forward_step
from streamplace.temporal.calibration import REJECTED_TEMPERATURE_FACTOR, frame_likelihoods
from streamplace.temporal.grids import candidates, mean_dwell_frames
from streamplace.temporal.observation import (
    HMM,
    ObservationModel,
    Regimes,
    Switching,
    room_marginal,
    room_path,
)
from streamplace.temporal.smoothing import smooth_window, viterbi_path
from streamplace.temporal.transitions import Transitions

#: The temperatures and prior exponents searched with an observation model's own parameters
#: (T = 1, b = 1 would be Bayes' rule as it is; b stops at 1/4, as for the HMM's:
#: :data:`streamplace.classifier.calibrate.HMM_PRIOR_EXPONENTS` says why). Coarser than the
#: HMM's grid there: every point is tried with every setting of the model.
OBSERVATION_TEMPERATURES = tuple(float(2.0 ** (k / 2)) for k in range(11))
OBSERVATION_PRIOR_EXPONENTS = (0.0, 0.125, 0.25)
#: The one-standard-error rule's tolerance ``train`` fits with (:func:`one_se_choice`) ...
ONE_SE = 1.0
#: ... and the fewest segments it applies to: the standard error of fewer is itself too
#: noisy to judge by (on two segments of ten frames the rule chose a switching filter that
#: sat in its confused mode and ignored every frame), so the least loss is taken.
MIN_SEGMENTS = 5


def one_se_choice(losses: ArrayLike, temperatures: Sequence[float], se: float = ONE_SE) -> int:
    """The setting chosen from ``losses`` (options, segments), each option's summed loss per
    segment, with ``temperatures`` (options,) its T: the least total loss when ``se`` is 0
    or there are fewer than :data:`MIN_SEGMENTS` segments; else, of the options whose total
    is within ``se`` standard errors of the least (the error of the mean per-segment
    difference to it, paired), the lowest T, then the least total (the first of equal
    ones). Module docstring: why."""
    loss = np.asarray(losses, dtype=np.float64)
    temps = np.asarray(temperatures, dtype=np.float64)
    if loss.ndim != 2 or loss.shape[0] == 0 or loss.shape[1] == 0:
        raise UsageError(f"losses must be (options, segments), got {loss.shape}.")
    if temps.shape != (loss.shape[0],):
        raise UsageError(f"one temperature per option: {temps.shape} for {loss.shape[0]}.")
    if not se >= 0:
        raise UsageError(f"se must be >= 0, got {se}.")
    total = loss.sum(axis=1)
    best = int(np.argmin(total))
    segments = loss.shape[1]
    if se == 0 or segments < MIN_SEGMENTS:
        return best
    differences = (loss - loss[best]) * segments  # per segment, mean = the totals' difference
    error = differences.std(axis=1, ddof=1) / math.sqrt(segments)
    within = np.flatnonzero(total - total[best] <= se * error)
    return int(min(within, key=lambda i: (temps[i], total[i], i)))


@dataclass(frozen=True)
class Steps:
    """What a batch run needs per frame: likelihoods (N, R), the mask of frames whose
    likelihood is applied (``evidence``; False: prediction only, as for a frame without a
    posterior), intervals ``dt`` (N,) in seconds (``dt[0]`` unused), odometry metres (N,)
    (NaN: unknown) and novelty features (N, 3)."""

    likelihoods: FloatArray
    evidence: NDArray[np.bool_]
    dt: FloatArray
    moved: FloatArray
    novelty: FloatArray


def make_steps(
    posteriors: ArrayLike,
    times_s: ArrayLike,
    novelty: ArrayLike,
    transitions: Transitions,
    temperature: float,
    prior_exponent: float,
    threshold: float,
    rejected_factor: float | None = REJECTED_TEMPERATURE_FACTOR,
) -> Steps:
    """The :class:`Steps` of one segment (posteriors (N, R), times (N,), novelty (N, 3)):
    a rejected frame (below ``threshold``) tempered ``rejected_factor`` times more, or no
    evidence when it is None (:func:`~streamplace.temporal.calibration.frame_likelihoods`).
    Odometry metres are the novelty's second column."""
    post = np.asarray(posteriors, dtype=np.float64)
    times = np.asarray(times_s, dtype=np.float64)
    feats = np.asarray(novelty, dtype=np.float64)
    n = post.shape[0]
    if post.ndim != 2 or post.shape[1] != transitions.n_rooms:
        raise UsageError(f"posteriors must be (N, {transitions.n_rooms}), got {post.shape}.")
    if times.shape != (n,) or feats.shape != (n, 3):
        raise UsageError(f"times must be ({n},) and novelty ({n}, 3).")
    liks, evidence = frame_likelihoods(
        post, transitions.prior, temperature, prior_exponent, threshold, rejected_factor
    )
    dt = np.zeros(n, dtype=np.float64)
    if n > 1:
        dt[1:] = np.maximum(np.diff(times), 0.0)
    return Steps(liks, evidence, dt, feats[:, 1].copy(), feats)


def _forward(
    model: ObservationModel, expanded: Transitions, steps: Steps, keep: bool
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Expanded filtered beliefs (N, S), effective likelihoods (N, S), matrices (N-1, S, S)
    (the last two empty unless ``keep``)."""
    n = steps.likelihoods.shape[0]
    s = expanded.n_rooms
    alphas = np.empty((n, s), dtype=np.float64)
    effective = np.empty((n if keep else 0, s), dtype=np.float64)
    matrices = np.empty((max(n - 1, 0) if keep else 0, s, s), dtype=np.float64)
    belief = expanded.prior
    room_prior = room_marginal(expanded.prior, model.states_per_room())
    for t in range(n):
        matrix = None
        if t > 0:
            moved = float(steps.moved[t])
            matrix = expanded.at(float(steps.dt[t]), None if math.isnan(moved) else moved)
        lik = None
        if steps.evidence[t]:
            lik = model.expand_likelihood(steps.likelihoods[t], steps.novelty[t], room_prior)
        belief, eff = forward_step(belief, matrix, expanded.prior, lik)
        alphas[t] = belief
        if keep:
            effective[t] = eff
            if matrix is not None:
                matrices[t - 1] = matrix
    return alphas, effective, matrices


def model_filter(model: ObservationModel, transitions: Transitions, steps: Steps) -> FloatArray:
    """(N, R) filtered room beliefs ``p(r_t | y_0..y_t)`` of one segment."""
    expanded = model.expand(transitions)
    alphas, _, _ = _forward(model, expanded, steps, keep=False)
    return room_marginal(alphas, model.states_per_room())


def model_smooth(model: ObservationModel, transitions: Transitions, steps: Steps) -> FloatArray:
    """(N, R) smoothed room marginals ``p(r_t | y_0..y_{N-1})`` of one segment."""
    expanded = model.expand(transitions)
    alphas, effective, matrices = _forward(model, expanded, steps, keep=True)
    if alphas.shape[0] == 0:
        return room_marginal(alphas, model.states_per_room())
    return room_marginal(smooth_window(alphas, effective, matrices), model.states_per_room())


def model_viterbi(
    model: ObservationModel, transitions: Transitions, steps: Steps
) -> NDArray[np.int64]:
    """(N,) rooms of the most probable expanded state path of one segment."""
    expanded = model.expand(transitions)
    _, effective, matrices = _forward(model, expanded, steps, keep=True)
    if effective.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    return room_path(viterbi_path(effective, matrices, expanded.prior), model.states_per_room())


@dataclass(frozen=True)
class ModelFit:
    """A fitted observation model with the likelihood settings it was fitted with."""

    model: ObservationModel
    temperature: float
    prior_exponent: float
    nll: float  #: the objective: mean -log filtered belief of the true room
    accuracy: float  #: filtered accuracy on the same frames
    frames: int  #: labelled frames the fit saw

    def as_dict(self) -> dict[str, object]:
        """JSON values: what a model file or a results log stores."""
        return {
            "observation_model": self.model.name,
            "parameters": self.model.parameters(),
            "temperature": self.temperature,
            "prior_exponent": self.prior_exponent,
            "nll": self.nll,
            "accuracy": self.accuracy,
            "frames": self.frames,
        }


@dataclass(frozen=True, eq=False)
class HeldOutSegments:
    """Labelled frames held out of the classifier's training, in segments: what
    :func:`fit_observation_model` fits on.

    ``posteriors`` (N, R) the classifier's posteriors, ``truth`` (N,) true room indices
    (< 0: unknown, not scored), ``times_s`` (N,) message times in seconds, ``novelty``
    (N, 3) the frames' :data:`~streamplace.temporal.novelty.NOVELTY_FEATURES` (its metres
    column is also the odometry of the motion-aware transitions), ``segments`` (start,
    end) row ranges, each a drive segment filtered from the prior on its own (empty ones,
    and ones outside the N rows, are dropped). Arrays are read as float64 (``truth`` as
    int64); a :class:`~streamplace.errors.UsageError` when shapes disagree, or no segment
    or no labelled frame in one is left.
    """

    posteriors: FloatArray
    truth: NDArray[np.int64]
    times_s: FloatArray
    novelty: FloatArray
    segments: Sequence[tuple[int, int]]
    #: labelled frames (truth >= 0) in the segments
    labelled: int = field(init=False)

    def __post_init__(self) -> None:
        post = np.asarray(self.posteriors, dtype=np.float64)
        y = np.asarray(self.truth, dtype=np.int64)
        times = np.asarray(self.times_s, dtype=np.float64)
        feats = np.asarray(self.novelty, dtype=np.float64)
        n = post.shape[0]
        if y.shape != (n,) or times.shape != (n,) or feats.shape != (n, 3):
            raise UsageError(f"truth and times must be ({n},), novelty ({n}, 3).")
        spans = tuple((int(a), int(b)) for a, b in self.segments if 0 <= a < b <= n)
        if not spans:
            raise UsageError("no segment to fit on.")
        labelled = sum(int((y[a:b] >= 0).sum()) for a, b in spans)
        if labelled == 0:
            raise UsageError("no labelled frame in the segments.")
        for name, value in (
            ("posteriors", post),
            ("truth", y),
            ("times_s", times),
            ("novelty", feats),
            ("segments", spans),
            ("labelled", labelled),
        ):
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class FitSettings:
    """How :func:`fit_observation_model` chooses (module docstring).

    ``objective``: the filtered NLL (smallest), or the filtered accuracy (largest, ties to
    the smaller NLL); with ``se`` > 0, the NLL's choice follows the one-standard-error rule
    (:func:`one_se_choice`). ``search``: every (T, b, model parameters) of the grids
    (``joint``), or coordinate descent (T and b for the HMM, then the model's parameters,
    then T and b again: cheaper, but it stays where the HMM's T and b are best, which for
    a mode-switching model is a flat likelihood that leaves the modes nothing to do).
    """

    temperatures: Sequence[float] = OBSERVATION_TEMPERATURES
    prior_exponents: Sequence[float] = OBSERVATION_PRIOR_EXPONENTS
    objective: Literal["nll", "accuracy"] = "accuracy"
    search: Literal["joint", "coordinate"] = "joint"
    se: float = 0.0

    def __post_init__(self) -> None:
        if self.objective not in ("nll", "accuracy"):
            raise UsageError(f"objective must be 'nll' or 'accuracy', got {self.objective!r}.")

    def grid(self) -> list[tuple[float, float]]:
        """Every (T, b), T first."""
        return [(float(t), float(b)) for t in self.temperatures for b in self.prior_exponents]


#: One point of the search: a model with the likelihood's T and b.
Option = tuple[ObservationModel, float, float]


def fit_observation_model(
    name: str,
    held: HeldOutSegments,
    transitions: Transitions,
    *,
    threshold: float,
    settings: FitSettings = FitSettings(),
) -> ModelFit:
    """Fit the observation model ``name`` (hmm, switching, discounted, dwell, regimes) with
    the likelihood's T and b, on the labelled frames ``held`` out of the classifier's
    training, as ``settings`` say (regimes: the switching model's fit, wrapped);
    ``transitions`` the room prior and per-step matrix (with its interval model),
    ``threshold`` the classifier's rejection threshold.
    """
    scorer = _Scorer(held, transitions, threshold, settings)
    if name == Regimes.name:
        # the switching model's fit, among the regimes: a regime's share shows only over
        # far longer drives than the held-out segments (a jump in hundreds of steps)
        got = fit_observation_model(
            Switching.name, held, transitions, threshold=threshold, settings=settings
        )
        assert isinstance(got.model, Switching)
        wrapped = Regimes.around(got.model)
        losses, acc = scorer.score(wrapped, got.temperature, got.prior_exponent)
        nll = float(losses.sum()) / held.labelled
        return ModelFit(wrapped, got.temperature, got.prior_exponent, nll, acc, held.labelled)
    models = candidates(name, mean_dwell_frames(held.truth, held.segments))
    if settings.search == "joint":
        options = [(m, t, b) for t, b in settings.grid() for m in models]
        i, nll, acc = scorer.best(options)
        return ModelFit(options[i][0], options[i][1], options[i][2], nll, acc, held.labelled)
    t0, b0, nll, acc = scorer.best_likelihood(HMM())
    chosen: ObservationModel = models[0]
    if len(models) > 1:
        i, nll, acc = scorer.best([(m, t0, b0) for m in models])
        chosen = models[i]
        t0, b0, nll, acc = scorer.best_likelihood(chosen)
    return ModelFit(chosen, t0, b0, nll, acc, held.labelled)


@dataclass
class _Scorer:
    """The options of a fit scored on its held-out segments, each segment's
    :class:`Steps` made once per (T, b)."""

    held: HeldOutSegments
    transitions: Transitions
    threshold: float
    settings: FitSettings
    _steps: dict[tuple[float, float], list[Steps]] = field(default_factory=dict)

    def steps(self, t: float, b: float) -> list[Steps]:
        """The steps of each segment under the likelihood's T = ``t`` and b = ``b``."""
        if (t, b) not in self._steps:
            h = self.held
            self._steps[(t, b)] = [
                make_steps(
                    h.posteriors[a:e],
                    h.times_s[a:e],
                    h.novelty[a:e],
                    self.transitions,
                    t,
                    b,
                    self.threshold,
                )
                for a, e in h.segments
            ]
        return self._steps[(t, b)]

    def score(self, model: ObservationModel, t: float, b: float) -> tuple[FloatArray, float]:
        """Summed NLL per segment, and the filtered accuracy."""
        y, segments = self.held.truth, self.held.segments
        losses = np.zeros(len(segments), dtype=np.float64)
        right = 0
        for k, ((a, e), steps) in enumerate(zip(segments, self.steps(t, b), strict=True)):
            beliefs = model_filter(model, self.transitions, steps)
            known = np.flatnonzero(y[a:e] >= 0)
            truth_rows = y[a:e][known]
            picked = beliefs[known, truth_rows]
            losses[k] = -float(np.log(np.clip(picked, 1e-12, 1.0)).sum())
            right += int((beliefs[known].argmax(axis=1) == truth_rows).sum())
        return losses, right / self.held.labelled

    def best(self, options: list[Option]) -> tuple[int, float, float]:
        """The index of the chosen option, its mean NLL and its accuracy."""
        scores = [self.score(m, t, b) for m, t, b in options]
        nll = [float(losses.sum()) / self.held.labelled for losses, _ in scores]
        if self.settings.objective == "nll":
            temps = [t for _, t, _ in options]
            i = one_se_choice([losses for losses, _ in scores], temps, self.settings.se)
        else:
            i = min(range(len(scores)), key=lambda k: (-scores[k][1], nll[k]))
        return i, nll[i], scores[i][1]

    def best_likelihood(self, model: ObservationModel) -> tuple[float, float, float, float]:
        """The (T, b) of the grid chosen for ``model``, its mean NLL and its accuracy."""
        grid = self.settings.grid()
        i, nll, acc = self.best([(model, t, b) for t, b in grid])
        return grid[i][0], grid[i][1], nll, acc
