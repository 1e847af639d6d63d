"""The training protocol of a place model: pretraining, the head, fine-tuning, selection on
held-out frames, calibration and the refit on every frame.

One call, :func:`fit_calibrated`, serves ``streamplace train`` and ``streamplace evaluate``:

1. **Held out.** A fifth of the training frames, in blocks of consecutive frames
   (:func:`~streamplace.classifier.calibrate.held_out`), are set aside.
2. **Fit on the rest** (:func:`fit_model`): the DBN greedily, layer by layer (thesis §5.4);
   the softmax on its frozen codes (eq. 2.27), its λ chosen from :data:`SOFTMAX_DECAYS` by
   the held-out cross-entropy; then, unless the thesis's frozen mode is asked for, the whole
   stack fine-tuned (§2.4.6, :mod:`streamplace.classifier.finetune`) on varied copies of the
   frames (:mod:`streamplace.classifier.augment`), its λ chosen from :data:`FINE_TUNE_DECAYS`
   and its epoch count by early stopping, both on the held-out frames. When nothing can be
   held out (fewer than 100 frames, or a room seen only in held-out blocks), the config's
   λ is kept and the training frames themselves end the fine-tuning by early stopping
   (:func:`~streamplace.classifier.finetune.fine_tune`), never ``max_epochs`` regardless.
3. **Calibrate** the Bayes filter on the held-out frames, which that model has not seen
   (:func:`~streamplace.classifier.calibrate.calibrate`): T and b of the HMM, and, when
   asked for, another observation model with its own T and b.
4. **Refit** (``refit``, the default): the same protocol on every frame, with the λs and the
   epoch count step 2 chose; the calibration of step 3 is kept. The held-out blocks are
   stretches of the path the first fit never saw, and a test drive comes along the same
   path, so the refit model knows more of it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import torch
from numpy.typing import NDArray

from streamplace.classifier.calibrate import calibrate, held_out, label_indices
from streamplace.classifier.configs import FineTuneConfig, SoftmaxConfig, TrainConfig
from streamplace.classifier.dbn import DBN, as_pixels, train_dbn
from streamplace.classifier.finetune import FineTuned, FineTuneRun, LabelledImages, fine_tune
from streamplace.classifier.model import PlaceModel, TrainingInfo
from streamplace.classifier.softmax import fit_softmax
from streamplace.classifier.trainingset import TrainingSet
from streamplace.temporal.localization import PlaceMap, place_maps

#: The softmax's λ (eq. 2.27) is chosen from these by the held-out cross-entropy.
SOFTMAX_DECAYS: tuple[float, ...] = (1e-5, 1e-4, 1e-3, 1e-2)
#: The fine-tuning's λ is chosen from these, the same way.
FINE_TUNE_DECAYS: tuple[float, ...] = (1e-5, 1e-4, 1e-3)


@dataclass(frozen=True)
class Fitted:
    """A fitted model, the RBMs' error curves, and the thesis's frozen-code model of the
    same pretraining (the model itself when it is not fine-tuned)."""

    model: PlaceModel
    errors: list[list[float]]
    frozen: PlaceModel
    #: every fine-tuning run, in order (one per λ tried on held-out frames, then the refit)
    fine_tuning: tuple[FineTuneRun, ...] = ()


@dataclass(frozen=True, eq=False)
class RoomFrames:
    """Tiny images ``pixels`` (N, 768) with the room of each (``rooms``)."""

    pixels: NDArray[np.floating]
    rooms: Sequence[str]


def fit_model(
    pixels: NDArray[np.floating],
    rooms: Sequence[str],
    label_set: tuple[str, ...],
    config: TrainConfig,
    held: RoomFrames | None = None,
    *,
    dbn: DBN | None = None,
    refit_of: TrainingInfo | None = None,
    progress: bool = False,
) -> Fitted:
    """Steps 2 (or 4, given ``refit_of``, the choices of step 2) of the protocol on tiny
    images ``pixels`` (N, 768) with ``rooms``, over ``label_set``, choosing on the ``held``
    frames. A given ``dbn`` (trained without labels elsewhere) is used as it is instead of
    pretraining one."""
    x = as_pixels(pixels)
    frames = LabelledImages(x, label_indices(tuple(rooms), label_set))
    judged = None
    if held is not None and len(held.rooms) and refit_of is None:
        judged = LabelledImages(as_pixels(held.pixels), label_indices(tuple(held.rooms), label_set))
    errors: list[list[float]] = []
    if dbn is None:
        dbn, errors = train_dbn(x, config.dbn, progress=progress)
    frozen = _frozen_model(dbn, frames, judged, label_set, config, refit_of)
    if config.fine_tune is None:
        return Fitted(frozen, errors, frozen)
    tuned, chosen, runs = _fine_tune_stack(frozen, frames, judged, config, refit_of, progress)
    assert frozen.training is not None
    info = replace(frozen.training, fine_tune=chosen)
    model = PlaceModel(label_set, tuned.dbn, tuned.softmax, frozen.softmax_config, training=info)
    return Fitted(model, errors, frozen, runs)


def _frozen_model(
    dbn: DBN,
    frames: LabelledImages,
    held: LabelledImages | None,
    label_set: tuple[str, ...],
    config: TrainConfig,
    refit_of: TrainingInfo | None,
) -> PlaceModel:
    """The thesis's model on the frozen codes of ``dbn`` (§5.4): the softmax (eq. 2.27)
    with the λ of ``refit_of``, or the one the ``held`` frames choose, or the config's."""
    with torch.no_grad():
        codes = dbn.code(frames.pixels)
    if refit_of is not None:
        decay = refit_of.softmax_decay
    elif held is not None:
        decay = _choose_decay(codes, frames.labels, dbn, held, len(label_set), config.softmax)
    else:
        decay = config.softmax.weight_decay
    softmax_config = replace(config.softmax, weight_decay=decay)
    softmax = fit_softmax(codes, frames.labels, len(label_set), softmax_config)
    info = TrainingInfo(
        fine_tune=None, augment=config.augment, refit=config.refit, softmax_decay=decay
    )
    return PlaceModel(label_set, dbn, softmax, softmax_config, training=info)


def _fine_tune_stack(
    frozen: PlaceModel,
    frames: LabelledImages,
    held: LabelledImages | None,
    config: TrainConfig,
    refit_of: TrainingInfo | None,
    progress: bool,
) -> tuple[FineTuned, FineTuneConfig, tuple[FineTuneRun, ...]]:
    """The whole stack of ``frozen`` fine-tuned (§2.4.6), with the config chosen (the λ and
    the epoch count to refit with) and every run: one per λ of :data:`FINE_TUNE_DECAYS` on
    the ``held`` frames, the refit's epoch count of ``refit_of``, or (nothing held out)
    early stopping on the training frames."""
    tune, variation = config.fine_tune, config.augment
    assert tune is not None
    if held is not None:  # choose λ, and the epochs by early stopping, on held-out frames
        trials = [
            fine_tune(
                frozen,
                frames,
                replace(tune, weight_decay=d),
                variation,
                held=held,
                progress=progress,
            )
            for d in FINE_TUNE_DECAYS
        ]
        best = int(np.argmin([min(t.held_out_loss, default=np.inf) for t in trials]))
        chosen = replace(
            tune, weight_decay=FINE_TUNE_DECAYS[best], max_epochs=max(trials[best].epochs, 1)
        )
        return trials[best], chosen, tuple(t.run for t in trials)
    if refit_of is not None and refit_of.fine_tune is not None:
        chosen = refit_of.fine_tune  # the refit: the epoch count the held-out frames chose
        tuned = fine_tune(
            frozen, frames, chosen, variation, epochs=chosen.max_epochs, progress=progress
        )
        return tuned, chosen, (tuned.run,)
    # nothing held out: early stopping on the training frames, max_epochs at most
    tuned = fine_tune(frozen, frames, tune, variation, progress=progress)
    return tuned, replace(tune, max_epochs=max(tuned.epochs, 1)), (tuned.run,)


def fit_calibrated(
    data: TrainingSet,
    config: TrainConfig,
    *,
    dbn: DBN | None = None,
    progress: bool = False,
) -> Fitted:
    """The whole protocol (module docstring) on a training set of at least two rooms, with
    the place maps of its labelled map poses (:func:`maps_of`)."""
    fitted = _fit_calibrated(data, config, dbn=dbn, progress=progress)
    maps = maps_of(data, fitted.model.labels)
    model = replace(fitted.model, place_maps=maps)
    frozen = model if fitted.frozen is fitted.model else replace(fitted.frozen, place_maps=maps)
    return replace(fitted, model=model, frozen=frozen)


def maps_of(data: TrainingSet, labels: Sequence[str]) -> tuple[PlaceMap, ...]:
    """One :class:`~streamplace.temporal.localization.PlaceMap` per lab of ``data``, of its
    rows with a map pose of their own (none for a set without poses)."""
    if data.poses.shape[0] != len(data.rooms):
        return ()
    own = np.isfinite(data.poses).all(axis=1)
    if not own.any():
        return ()
    index = {room: i for i, room in enumerate(labels)}
    rows = np.flatnonzero(own)
    return place_maps(
        [data.sequences[i].split("/", 1)[0] for i in rows],
        data.poses[rows],
        np.array([index[data.rooms[i]] for i in rows], dtype=np.int64),
    )


def _fit_calibrated(
    data: TrainingSet,
    config: TrainConfig,
    *,
    dbn: DBN | None = None,
    progress: bool = False,
) -> Fitted:
    label_set = tuple(sorted(set(data.rooms)))
    held = held_out(data) if config.calibrated else np.zeros(len(data.rooms), dtype=bool)
    if not held.any():
        fitted = fit_model(data.pixels, data.rooms, label_set, config, dbn=dbn, progress=progress)
        if not config.calibrated:
            return fitted
        model = replace(fitted.model, calibration=calibrate(fitted.model, data, held))
        frozen = replace(fitted.frozen, calibration=calibrate(fitted.frozen, data, held))
        return replace(
            fitted, model=model, frozen=model if fitted.frozen is fitted.model else frozen
        )
    first = fit_model(
        data.pixels[~held],
        [r for r, h in zip(data.rooms, held, strict=True) if not h],
        label_set,
        config,
        RoomFrames(data.pixels[held], [r for r, h in zip(data.rooms, held, strict=True) if h]),
        dbn=dbn,
        progress=progress,
    )
    assert first.model.training is not None
    calibration = calibrate(first.model, data, held, observation=config.observation)
    if first.frozen is first.model:
        frozen_calibration = calibration
    else:  # the thesis row's model: its HMM calibration is enough
        frozen_calibration = calibrate(first.frozen, data, held)
    final = first
    if config.refit:
        final = fit_model(
            data.pixels,
            data.rooms,
            label_set,
            config,
            dbn=dbn,
            refit_of=first.model.training,
            progress=progress,
        )
    model = replace(final.model, calibration=calibration)
    runs = first.fine_tuning + (final.fine_tuning if final is not first else ())
    if final.frozen is final.model:
        return replace(final, model=model, frozen=model, fine_tuning=runs)
    frozen = replace(final.frozen, calibration=frozen_calibration)
    return replace(final, model=model, frozen=frozen, fine_tuning=runs)


def _choose_decay(
    codes: torch.Tensor,
    y: NDArray[np.int64],
    dbn: DBN,
    held: LabelledImages,
    classes: int,
    config: SoftmaxConfig,
) -> float:
    """The λ of :data:`SOFTMAX_DECAYS` whose softmax on ``codes`` has the least cross-entropy
    on the ``held`` frames' codes (the first of equal ones)."""
    with torch.no_grad():
        held_codes = dbn.code(held.pixels)
    known = held.labels >= 0
    target = torch.from_numpy(held.labels[known])
    losses = []
    for decay in SOFTMAX_DECAYS:
        head = fit_softmax(codes, y, classes, replace(config, weight_decay=decay))
        p = head.posterior(held_codes[torch.from_numpy(known)])
        losses.append(float(torch.nn.functional.nll_loss(torch.log(p.clamp_min(1e-12)), target)))
    return SOFTMAX_DECAYS[int(np.argmin(losses))]
