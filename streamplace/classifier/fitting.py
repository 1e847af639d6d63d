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
from streamplace.classifier.configs import SoftmaxConfig, TrainConfig
from streamplace.classifier.dbn import DBN, as_pixels, train_dbn
from streamplace.classifier.finetune import FineTuneRun, fine_tune
from streamplace.classifier.model import PlaceModel, TrainingInfo
from streamplace.classifier.softmax import fit_softmax
from streamplace.classifier.trainingset import TrainingSet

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


def fit_model(
    pixels: NDArray[np.floating],
    rooms: Sequence[str],
    label_set: tuple[str, ...],
    config: TrainConfig,
    held_pixels: NDArray[np.floating] | None = None,
    held_rooms: Sequence[str] = (),
    *,
    dbn: DBN | None = None,
    refit_of: TrainingInfo | None = None,
    progress: bool = False,
) -> Fitted:
    """Steps 2 (or 4, given ``refit_of``, the choices of step 2) of the protocol on tiny
    images ``pixels`` (N, 768) with ``rooms``, over ``label_set``. A given ``dbn`` (trained
    without labels elsewhere) is used as it is instead of pretraining one."""
    x = as_pixels(pixels)
    y = label_indices(tuple(rooms), label_set)
    if held_pixels is not None and len(held_rooms) and refit_of is None:
        hx: NDArray[np.float32] | None = as_pixels(held_pixels)
        hy = label_indices(tuple(held_rooms), label_set)
    else:
        hx, hy = None, np.zeros(0, np.int64)
    errors: list[list[float]] = []
    if dbn is None:
        dbn, errors = train_dbn(x, config.dbn, progress=progress)
    with torch.no_grad():
        codes = dbn.code(x)
        held_codes = dbn.code(hx) if hx is not None else None
    if refit_of is not None:
        decay = refit_of.softmax_decay
    elif held_codes is not None:
        decay = _choose_decay(codes, y, held_codes, hy, len(label_set), config.softmax)
    else:
        decay = config.softmax.weight_decay
    softmax_config = replace(config.softmax, weight_decay=decay)
    softmax = fit_softmax(codes, y, len(label_set), softmax_config)
    tune = config.fine_tune
    info = TrainingInfo(
        fine_tune=None, augment=config.augment, refit=config.refit, softmax_decay=decay
    )
    frozen = PlaceModel(label_set, dbn, softmax, softmax_config, training=info)
    runs: list[FineTuneRun] = []
    if tune is not None:
        if hx is not None:  # choose λ, and the epochs by early stopping, on held-out frames
            trials = [
                fine_tune(
                    dbn,
                    softmax,
                    x,
                    y,
                    hx,
                    hy,
                    replace(tune, weight_decay=d),
                    config.augment,
                    progress=progress,
                )
                for d in FINE_TUNE_DECAYS
            ]
            runs.extend(t.run for t in trials)
            scores = [min(t.held_out_loss, default=np.inf) for t in trials]
            best = int(np.argmin(scores))
            tuned = trials[best]
            chosen = replace(
                tune, weight_decay=FINE_TUNE_DECAYS[best], max_epochs=max(tuned.epochs, 1)
            )
        elif refit_of is not None and refit_of.fine_tune is not None:
            chosen = refit_of.fine_tune  # the refit: the epoch count the held-out frames chose
            tuned = fine_tune(
                dbn,
                softmax,
                x,
                y,
                x[:0],
                y[:0],
                chosen,
                config.augment,
                progress=progress,
                epochs=chosen.max_epochs,
            )
            runs.append(tuned.run)
        else:  # nothing held out: early stopping on the training frames, max_epochs at most
            tuned = fine_tune(
                dbn, softmax, x, y, x[:0], y[:0], tune, config.augment, progress=progress
            )
            runs.append(tuned.run)
            chosen = replace(tune, max_epochs=max(tuned.epochs, 1))
        dbn, softmax = tuned.dbn, tuned.softmax
        info = replace(info, fine_tune=chosen)
    model = PlaceModel(label_set, dbn, softmax, softmax_config, training=info)
    return Fitted(model, errors, frozen if tune is not None else model, tuple(runs))


def fit_calibrated(
    data: TrainingSet,
    config: TrainConfig,
    *,
    dbn: DBN | None = None,
    progress: bool = False,
) -> Fitted:
    """The whole protocol (module docstring) on a training set of at least two rooms."""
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
        data.pixels[held],
        [r for r, h in zip(data.rooms, held, strict=True) if h],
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
    held_codes: torch.Tensor,
    held_y: NDArray[np.int64],
    classes: int,
    config: SoftmaxConfig,
) -> float:
    """The λ of :data:`SOFTMAX_DECAYS` whose softmax has the least held-out cross-entropy
    (the first of equal ones)."""
    known = held_y >= 0
    target = torch.from_numpy(held_y[known])
    losses = []
    for decay in SOFTMAX_DECAYS:
        head = fit_softmax(codes, y, classes, replace(config, weight_decay=decay))
        p = head.posterior(held_codes[torch.from_numpy(known)])
        losses.append(float(torch.nn.functional.nll_loss(torch.log(p.clamp_min(1e-12)), target)))
    return SOFTMAX_DECAYS[int(np.argmin(losses))]
