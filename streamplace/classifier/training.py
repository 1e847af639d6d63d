"""Fitting a place model on logs, and drawing its filters: the library behind ``streamplace
train`` and ``streamplace filters``.

:func:`train_model` reads the labelled frames of MCAP logs (:mod:`streamplace.classifier.
trainingset`), fits the model by the protocol of :mod:`streamplace.classifier.fitting` (the
DBN layer by layer, the softmax on its codes, thesis §5.4, then fine-tuning, §2.4.6) and
writes one model file (:mod:`streamplace.classifier.modelfile`). :func:`draw_filters` draws
the first RBM layer's weights as 24x32 tiles, as thesis figures 4.13-4.14 show them.

Both raise :class:`~streamplace.errors.StreamplaceError` on bad input and return a report;
the command line turns those into lines and exit codes.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from streamplace.atomic import check_output
from streamplace.classifier.configs import TrainConfig
from streamplace.classifier.features import TINY_HEIGHT, TINY_WIDTH
from streamplace.classifier.filtergrid import filter_grid, write_filter_grid
from streamplace.classifier.finetune import FineTuneRun
from streamplace.classifier.fitting import fit_calibrated
from streamplace.classifier.model import Calibration, TrainingInfo
from streamplace.classifier.modelfile import load_model, save_model
from streamplace.classifier.trainingset import (
    ReadOptions,
    TrainingSet,
    expand_logs,
    open_inputs,
    rare_rooms,
    read_training_set,
)
from streamplace.errors import ConfigError, RecordingError, StreamplaceWarning, UsageError


@dataclass(frozen=True)
class TrainReport:
    """What :func:`train_model` did."""

    output: Path
    logs: tuple[Path, ...]
    frames: int  #: labelled frames trained on
    skipped: int  #: frames without a label
    rooms: tuple[str, ...]  #: the label set, in softmax order
    final_errors: tuple[float, ...]  #: each RBM's reconstruction error at its last epoch
    calibration: Calibration | None  #: what the Bayes filter will use
    training: TrainingInfo | None  #: the head, and what the held-out frames chose
    #: every fine-tuning run (one per weight decay tried, then the refit), none if frozen
    fine_tuning: tuple[FineTuneRun, ...] = ()
    #: (lab, labelled map poses) of each place map the replay localizes on
    place_maps: tuple[tuple[str, int], ...] = ()

    def maps_line(self) -> str:
        """What the place maps are, in one line: the labs and their labelled poses, or that
        the training logs had no map poses of their own."""
        if not self.place_maps:
            return "no place map (no map poses of their own): the replay filters over rooms"
        shown = ", ".join(f"{lab} ({n} poses)" for lab, n in self.place_maps)
        return f"place map of {shown}: the replay localizes on it where a log has odometry"

    @property
    def fine_tune_epochs_run(self) -> int:
        """Epochs of fine-tuning trained in all (every run, each early-stopped or fixed)."""
        return sum(run.epochs_run for run in self.fine_tuning)


@dataclass(frozen=True)
class FiltersReport:
    output: Path
    filters: int  #: tiles drawn (first-layer hidden units)


def train_model(
    logs: Sequence[Path],
    output: Path,
    config: TrainConfig | None = None,
    *,
    force: bool = False,
    progress: bool = False,
    on_read: Callable[[TrainingSet, Sequence[Path]], None] | None = None,
    frozen_output: Path | None = None,
    reading: ReadOptions | None = None,
) -> TrainReport:
    """Train a place model on the labelled frames of ``logs`` (files or folders of them) and
    write it to ``output``. The output is checked before any frame is read; ``on_read`` is
    told what was read before training starts. The protocol (held-out frames, selection,
    calibration, refit) is :func:`~streamplace.classifier.fitting.fit_calibrated`. With
    ``frozen_output``, the thesis's frozen-code model of the same pretraining is written
    there too (for ``evaluate``'s thesis row). The logs are read as ``reading`` says
    (:class:`~.trainingset.ReadOptions`: whether rooms of several labs merge, and how a
    robot's own recording among ``logs`` is read directly, :func:`~.trainingset.open_inputs`:
    the model is the one its packed log trains)."""
    config = config or TrainConfig()
    reading = reading or ReadOptions()
    out = Path(output)
    paths = expand_logs([Path(p) for p in logs], recordings=True)
    if not paths:
        raise UsageError("give at least one log to train on")
    check_output(out, force=force, inputs=paths)
    if frozen_output is not None:
        check_output(Path(frozen_output), force=force, inputs=[*paths, out])
    inputs = open_inputs(paths, reading.recording)
    data = read_training_set(inputs, progress=progress, merge_labs=reading.merge_labs)
    _check_trainable(data, paths)
    if on_read is not None:
        on_read(data, paths)
    fitted = fit_calibrated(data, config, progress=progress)
    model = fitted.model
    save_model(model, out, force=force)
    if frozen_output is not None:
        save_model(fitted.frozen, Path(frozen_output), force=force)
    return TrainReport(
        output=out,
        logs=tuple(paths),
        frames=int(data.pixels.shape[0]),
        skipped=data.skipped,
        rooms=model.labels,
        final_errors=tuple(float(curve[-1]) for curve in fitted.errors),
        calibration=model.calibration,
        training=model.training,
        fine_tuning=fitted.fine_tuning,
        place_maps=tuple((m.lab, int(m.rooms.shape[0])) for m in model.place_maps),
    )


def _check_trainable(data: TrainingSet, paths: Sequence[Path]) -> None:
    """A :class:`RecordingError` unless ``data`` holds two labelled frames of two rooms at
    least; a :class:`StreamplaceWarning` (at :func:`train_model`'s caller) for each room of
    a single frame."""
    where = paths[0] if len(paths) == 1 else f"{paths[0]} (and {len(paths) - 1} more)"
    if not data.rooms:
        raise RecordingError(f"{where}: no labelled frames to train on")
    label_set = sorted(set(data.rooms))
    if len(label_set) < 2:
        raise RecordingError(
            f"{where}: all labelled frames are in room {label_set[0]}; need at least two rooms"
        )
    if data.pixels.shape[0] < 2:
        raise RecordingError(f"{where}: only one labelled frame; need at least two")
    for room, log in rare_rooms(data):
        warnings.warn(
            StreamplaceWarning(
                f"{log or where}: room {room} has a single labelled frame; it becomes a "
                "class all the same, learnt from that one view"
            ),
            stacklevel=3,
        )


def draw_filters(
    model_path: Path, output: Path, *, scale: int = 2, force: bool = False
) -> FiltersReport:
    """Draw the first layer's filters of the model at ``model_path`` into ``output`` (PNG)."""
    out = Path(output)
    if scale < 1:
        raise ConfigError(f"{{scale}} must be at least 1, got {scale}", "scale")
    check_output(out, force=force, inputs=[model_path])
    model = load_model(model_path)
    weights = model.dbn.rbms[0].weights.detach().to(torch.float32).numpy()
    write_filter_grid(filter_grid(weights, (TINY_HEIGHT, TINY_WIDTH), scale=scale), out)
    return FiltersReport(out, int(weights.shape[1]))
