"""Calibrating the Bayes filter on the training logs (the extension the thesis proposes in
its conclusion, built on eq. 2.7).

Two things are measured, and stored in the model file (:class:`~streamplace.classifier.
model.Calibration`):

- **the likelihood's temperature and prior exponent.** The DBN softmax is overconfident on
  a new drive (the training frames are fitted to ~100%). Frames are held out of the fit in
  blocks of ``block`` consecutive frames (every ``every``-th block), the model is trained on
  the rest, and the likelihood ``p_T(r | I) / pi(r)^b`` (temperature scaling, Guo et al.
  2017, applied to the posterior: p^(1/T), renormalized; then divided by the class prior to
  the power ``b``) is fitted on the held-out blocks: T on a log grid and b in [0, 1], jointly,
  so as to minimize the negative log-likelihood of the true room under the *filtered* belief,
  each held-out block filtered as a short drive of its own (:func:`filter_nll`), a frame
  below the rejection threshold weighed as the replay weighs it (tempered
  :data:`~streamplace.temporal.REJECTED_TEMPERATURE_FACTOR` times more). Held-out
  blocks are runs of frames the model has not seen, between frames it has: as close as the
  training logs come to another drive through the same rooms. They are few (a fifth of
  one drive), so the choice follows the one-standard-error rule
  (:func:`~streamplace.temporal.modelfit.one_se_choice`): of the settings within a standard
  error of the least loss, the lowest T.

  Why both. Tempering flattens the posterior toward uniform; divided by the whole prior
  (``b = 1``, Bayes' rule for a calibrated posterior) a flat posterior is evidence for the
  rarest rooms, and wherever the fit wants a high T the filter then drifts into them
  (measured: docs/measurements.md, "The prior exponent b"). The filter so fitted is slow
  to follow the classifier: it rides out runs of wrong frames, and trails
  true room changes. b is now fitted in [0, 1/4] (:data:`HMM_PRIOR_EXPONENTS`): on the
  real-trajectory twins a larger b, chosen on the training drive's easy held-out frames,
  leaned the filter toward the rare rooms of a new drive;
- **the transitions**, counted frame to frame on all training label sequences (never across
  sequences), with the room prior, the median frame interval and odometry step. Rooms the
  training drive never moved between get :data:`TRANSITION_FLOOR` a step, not the counts'
  near-zero: the classifier's errors come in runs at particular places (a corridor read as
  the toilet for seconds), and a belief a run has led into a room not adjacent to the true
  one could otherwise only leave it through the rooms between, seconds late; under another
  light (COLD's night runs) such runs are long and frequent, and a filter whose
  transitions only allow the training drive's moves ended below the per-frame answer.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from streamplace.classifier.configs import MIN_HELD_FRAMES
from streamplace.classifier.model import Calibration, ObservationFit, PlaceModel
from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.classifier.trainingset import TrainingSet
from streamplace.temporal import (
    COLD_STEP_SECONDS,
    REJECTED_TEMPERATURE_FACTOR,
    FitSettings,
    HeldOutSegments,
    Transitions,
    forward_filter,
    frame_likelihoods,
    learned_transitions,
)
from streamplace.temporal.modelfit import ONE_SE, fit_observation_model, one_se_choice
from streamplace.temporal.novelty import novelty_of_rows
from streamplace.temporal.observation import HMM

#: Frames per held-out block (about 2 s of COLD at 5 fps) ...
BLOCK_FRAMES = 10
#: ... and the folds the blocks go to in turn, one of which is held out (20% of the frames).
FOLDS = 5
#: The temperatures tried for the HMM, 0.5 to 32 in steps of 2^(1/6) (T = 1 is the softmax
#: as it is) ...
HMM_TEMPERATURES = 2.0 ** (np.arange(-6, 31) / 6)
#: ... and its prior exponents, with every temperature: at most 1/4 (b = 1 would divide by
#: the whole prior). The held-out blocks are frames of the training drive, easier than a new
#: drive's; fitted there, b up to 1 leaned the filter toward the rare rooms on new drives.
#: (Another observation model searches the coarser grid of
#: :data:`~streamplace.temporal.modelfit.OBSERVATION_TEMPERATURES` with its own parameters.)
HMM_PRIOR_EXPONENTS = np.linspace(0.0, 0.25, 3)
#: The probability per step of moving between two rooms the training drive never moved
#: between (the transitions' ``floor``, :func:`~streamplace.temporal.learned_transitions`).
#: Not the counts' near-zero: a belief the classifier led into the wrong room must be able
#: to leave it for the right one directly, or the filter sticks (module docstring).
TRANSITION_FLOOR = 0.01


def folds(
    data: TrainingSet, block_frames: int = BLOCK_FRAMES, n_folds: int = FOLDS
) -> NDArray[np.int64]:
    """The fold of each row of ``data``: blocks of ``block_frames`` consecutive frames,
    counted within each sequence, go to folds 0, 1, ..., ``n_folds - 1`` in turn."""
    out = np.zeros(len(data.rooms), dtype=np.int64)
    position = 0
    last = None
    for i, seq in enumerate(data.sequences):
        position = position + 1 if seq == last else 0
        last = seq
        out[i] = (position // block_frames) % n_folds
    return out


def held_out(
    data: TrainingSet, block_frames: int = BLOCK_FRAMES, n_folds: int = FOLDS
) -> NDArray[np.bool_]:
    """Which rows of ``data`` are held out: fold ``n_folds // 2`` of :func:`folds`; none when
    a room would then be missing from the fit (seen only in held-out blocks) or there are
    too few frames."""
    mask = np.zeros(len(data.rooms), dtype=bool)
    if len(data.rooms) < MIN_HELD_FRAMES:  # all used for training, T = b = 1
        return mask
    mask = np.asarray(folds(data, block_frames, n_folds) == n_folds // 2, dtype=bool)
    if len({data.rooms[i] for i in np.flatnonzero(~mask)}) < len(set(data.rooms)):
        mask[:] = False
    return mask


def label_indices(rooms: tuple[str, ...], labels: tuple[str, ...]) -> NDArray[np.int64]:
    index = {label: i for i, label in enumerate(labels)}
    return np.array([index.get(r, -1) for r in rooms], dtype=np.int64)


@dataclass(frozen=True, eq=False)
class HeldBlocks:
    """The held-out blocks under a model: its ``posterior`` (n, R) of each held-out row, the
    ``truth`` (n,) of each (the room's index, < 0: not scored), and the ``runs`` of
    consecutive held-out rows of one sequence (slices into the n rows), each filtered as a
    short drive of its own from the room prior."""

    posterior: NDArray[np.float64]
    truth: NDArray[np.int64]
    runs: Sequence[slice]


def calibrate(
    model: PlaceModel,
    data: TrainingSet,
    held: NDArray[np.bool_],
    observation: str = HMM.name,
) -> Calibration:
    """The calibration of ``model``, fitted on the rows ``held`` of ``data`` (held out of its
    training) and the label sequences of all of ``data``: the HMM's T and b, and unless
    ``observation`` is ``"hmm"`` that observation model's fit (with its own T and b) by
    :func:`~streamplace.temporal.fit_observation_model`, on the same held-out blocks, each
    filtered as a short drive from the room prior."""
    y = label_indices(data.rooms, model.labels)
    step_seconds, step_metres = _steps(data)
    sequences = [y[start:end] for start, end in _spans(data.sequences)]
    trans = learned_transitions(
        sequences, len(model.labels), step_seconds=step_seconds, floor=TRANSITION_FLOOR
    )
    temperature, exponent = 1.0, 1.0
    fit: ObservationFit | None = None
    if held.any():
        runs = _runs(np.flatnonzero(held), data.sequences)
        blocks = HeldBlocks(model.posterior(data.pixels[held]), y[held], runs)
        temperature, exponent = _fit_hmm(blocks, trans)
        if observation != HMM.name:
            moving = replace(trans, step_metres=step_metres)
            fit = _fit_blocks(data, held, blocks, moving, observation)
    return Calibration(
        temperature=temperature,
        prior_exponent=exponent,
        prior=trans.prior,
        transitions=trans.matrix,
        step_seconds=step_seconds,
        step_metres=step_metres,
        held_out=int(held.sum()),
        observation=fit,
        rejected_temperature_factor=REJECTED_TEMPERATURE_FACTOR,
    )


def _steps(data: TrainingSet) -> tuple[float, float | None]:
    """The median interval between consecutive frames of one sequence (COLD's when none
    is known), and the median distance the odometry moved between them (None: unknown)."""
    steps: list[float] = []
    metres: list[float] = []
    rows = len(data.rooms)
    for start, end in _spans(data.sequences):
        if data.times_ns.size == rows:
            steps.extend(np.diff(data.times_ns[start:end]).astype(np.float64) / 1e9)
        if data.odometry.shape[0] == rows:
            d = np.hypot(*np.diff(data.odometry[start:end], axis=0).T)
            metres.extend(d[np.isfinite(d)])
    median_step = float(np.median(steps)) if steps else 0.0
    moving = [m for m in metres if m > 1e-4]
    return (
        median_step if median_step > 0 else COLD_STEP_SECONDS,
        float(np.median(moving)) if moving else None,
    )


def _fit_hmm(blocks: HeldBlocks, trans: Transitions) -> tuple[float, float]:
    """The HMM's (T, b) of the grid, by the one-standard-error rule on the blocks'
    filtered NLL; (1, 1) when no setting of the grid tells them apart."""
    grid = [(float(t), float(b)) for t in HMM_TEMPERATURES for b in HMM_PRIOR_EXPONENTS]
    losses = np.array([run_losses(blocks, trans, t, b) for t, b in grid])
    if np.ptp(losses.sum(axis=1)) > 0:  # else nothing tells them apart: keep T = b = 1
        return grid[one_se_choice(losses, [t for t, _ in grid], ONE_SE)]
    return 1.0, 1.0


def _fit_blocks(
    data: TrainingSet,
    held: NDArray[np.bool_],
    blocks: HeldBlocks,
    moving: Transitions,
    observation: str,
) -> ObservationFit:
    """The observation model ``observation`` fitted on the held-out blocks, under the
    motion-aware transitions ``moving``."""
    rows = np.flatnonzero(held)
    segments = [(r.start, r.stop) for r in blocks.runs]
    n = len(data.rooms)
    times = data.times_ns[rows] if data.times_ns.size == n else np.zeros(len(rows))
    times_s = (np.asarray(times, dtype=np.int64) - int(times[0])) / 1e9
    odometry = data.odometry[rows] if data.odometry.shape[0] == n else None
    novelty = novelty_of_rows(data.pixels[rows], odometry, [a for a, _ in segments])
    frames = HeldOutSegments(blocks.posterior, blocks.truth, times_s, novelty, segments)
    # the NLL of the filtered belief, as for the HMM's T and b (the filtered accuracy
    # instead gained on more of 18 measured drives, but lost 12 points on one)
    settings = FitSettings(objective="nll", se=ONE_SE)
    got = fit_observation_model(
        observation, frames, moving, threshold=REJECT_THRESHOLD, settings=settings
    )
    return ObservationFit.of(got.model, got.temperature, got.prior_exponent)


def filter_nll(
    blocks: HeldBlocks,
    transitions: Transitions,
    temperature: float,
    prior_exponent: float = 1.0,
    rejected_factor: float | None = REJECTED_TEMPERATURE_FACTOR,
) -> float:
    """Mean negative log-likelihood of the true rooms under the filtered belief, each run of
    rows filtered from the room prior on its own (thesis eq. 2.7 with the likelihood
    p_T(r | I) / p(r)^b). A row the replay rejects (below :data:`REJECT_THRESHOLD`) is
    weighed as the replay weighs it: tempered ``rejected_factor`` times more, or no evidence
    when it is None (:func:`~streamplace.temporal.calibration.frame_likelihoods`)."""
    count = sum(int((blocks.truth[run] >= 0).sum()) for run in blocks.runs)
    losses = run_losses(blocks, transitions, temperature, prior_exponent, rejected_factor)
    return float(losses.sum()) / max(count, 1)


def run_losses(
    blocks: HeldBlocks,
    transitions: Transitions,
    temperature: float,
    prior_exponent: float = 1.0,
    rejected_factor: float | None = REJECTED_TEMPERATURE_FACTOR,
) -> NDArray[np.float64]:
    """(runs,) the summed negative log-likelihood of the true rooms (``truth`` >= 0) of each
    run under :func:`filter_nll`'s filtered belief."""
    out = np.zeros(len(blocks.runs), dtype=np.float64)
    for k, run in enumerate(blocks.runs):
        lik, _ = frame_likelihoods(
            blocks.posterior[run],
            transitions.prior,
            temperature,
            prior_exponent,
            REJECT_THRESHOLD,
            rejected_factor,
        )
        belief = forward_filter(lik, transitions.matrix, transitions.prior)
        truth = blocks.truth[run]
        known = truth >= 0
        picked = belief[np.flatnonzero(known), truth[known]]
        out[k] = -float(np.log(np.clip(picked, 1e-12, 1.0)).sum())
    return out


def _runs(rows: NDArray[np.int64], sequences: tuple[str, ...]) -> list[slice]:
    """Runs of consecutive held-out rows of one sequence, as slices into the held-out rows."""
    runs: list[slice] = []
    start = 0
    for k in range(1, len(rows) + 1):
        if (
            k == len(rows)
            or rows[k] != rows[k - 1] + 1
            or sequences[rows[k]] != sequences[rows[k - 1]]
        ):
            runs.append(slice(start, k))
            start = k
    return runs


def _spans(sequences: tuple[str, ...]) -> list[tuple[int, int]]:
    """The (start, end) rows of each sequence (consecutive rows of one name)."""
    bounds = [0, *(i for i in range(1, len(sequences)) if sequences[i] != sequences[i - 1])]
    return list(zip(bounds, [*bounds[1:], len(sequences)], strict=True))
