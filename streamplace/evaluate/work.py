"""The evaluation's training units, each a pure function of its inputs that runs alike in
this process or in a worker process (``--jobs N``), with one torch thread (:data:`THREADS`),
so that results never depend on the number of jobs; the test unit is in :mod:`.testing`.

- :func:`train_shared_dbn`: transductive features only: one DBN per lab and normalization,
  trained without labels on the images of every run of the lab (thesis §4.4 trained its DBN
  on the whole database; ``--features all``);
- :func:`train_column_model`: the place model of one column (thesis §5.2.2: the training
  condition's first run), calibrated for the Bayes filter exactly as ``streamplace train``
  calibrates (a fifth of the frames held out, :mod:`streamplace.classifier.calibrate`);
- what every unit shares: :func:`one_thread`, :func:`read_run` (one run's labelled frames),
  :class:`Done` (what a unit returns), and :func:`task_settings` / :func:`baseline_settings`
  (the settings as JSON, for cache keys).

Every result is written to the cache before the function returns (atomic writes), so an
interrupted evaluation loses at most the units in flight.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from streamplace.classifier.augment import AugmentConfig
from streamplace.classifier.baselines import BaselineConfig
from streamplace.classifier.dbn import DBN, DBNConfig
from streamplace.classifier.finetune import FineTuneConfig
from streamplace.classifier.fitting import Fitted, TrainConfig, fit_calibrated
from streamplace.classifier.model import fit_place_model
from streamplace.classifier.modelfile import load_model, save_model
from streamplace.classifier.softmax import SoftmaxConfig
from streamplace.classifier.training import train_model
from streamplace.classifier.trainingset import TrainingSet, read_training_set
from streamplace.errors import RecordingError
from streamplace.evaluate.config import Features
from streamplace.evaluate.runs import Run

#: Torch threads per unit of work: BLAS sums in an order that depends on the thread count,
#: so one fixed count makes the model bytes the same whatever ``--jobs`` is.
THREADS = 1


@contextmanager
def one_thread() -> Iterator[None]:
    """Run with :data:`THREADS` torch threads and subnormals flushed (as every command
    runs, :func:`streamplace.cli.process.setup_torch`); the thread count is restored."""
    before = torch.get_num_threads()
    torch.set_num_threads(THREADS)
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_num_threads(before)


# ---------------------------------------------------------------------- training


def run_rows(data: TrainingSet, key: str) -> TrainingSet:
    """The rows of ``data`` that belong to the run ``key`` ("<lab>/<sequence>")."""
    rows = np.flatnonzero(np.array([s == key for s in data.sequences], dtype=bool))
    return TrainingSet(
        pixels=np.ascontiguousarray(data.pixels[rows]),
        rooms=tuple(data.rooms[i] for i in rows),
        sequences=tuple(data.sequences[i] for i in rows),
        skipped=0,
        times_ns=data.times_ns[rows] if data.times_ns.size == len(data.rooms) else data.times_ns,
        odometry=(
            data.odometry[rows] if data.odometry.shape[0] == len(data.rooms) else data.odometry
        ),
    )


def read_run(run: Run) -> TrainingSet:
    """The labelled frames of one run, as tiny images."""
    data = run_rows(read_training_set([run.log]), run.key)
    if not data.rooms:
        raise RecordingError(f"{run.log}: run {run.key} has no labelled frames")
    return data


def frozen_path(model: Path) -> Path:
    """The thesis's frozen-code model beside ``model`` (``m.safetensors`` -> ``m.frozen.
    safetensors``)."""
    return model.with_name(f"{model.stem}.frozen{model.suffix}")


def fit_run_model(
    data: TrainingSet,
    config: TrainConfig,
    dbn: DBN | None = None,
    *,
    progress: bool = False,
) -> Fitted:
    """The calibrated place model of one run's frames, as ``train_model`` fits it
    (:func:`~streamplace.classifier.fitting.fit_calibrated`), on a shared ``dbn`` if given."""
    label_set = sorted(set(data.rooms))
    if len(label_set) < 2 or len(data.rooms) < 2:
        raise RecordingError(
            f"{data.sequences[0] if data.sequences else '?'}: need labelled frames of at "
            f"least two rooms to train on, got {len(data.rooms)} frame(s) of {label_set}"
        )
    return fit_calibrated(data, config, dbn=dbn, progress=progress)


@dataclass(frozen=True)
class SharedDBNTask:
    """Train one DBN on the images of all runs of a lab (transductive features)."""

    environment: str
    normalization: str
    runs: tuple[Run, ...]
    dbn_config: DBNConfig
    softmax_config: SoftmaxConfig
    out: Path  #: cache/dbn/<key>.safetensors
    progress: bool


@dataclass(frozen=True)
class TrainTask:
    """Train the model of one column (a training run, a normalization, a feature mode)."""

    features: Features
    run: Run
    dbn_config: DBNConfig
    softmax_config: SoftmaxConfig
    dbn: Path | None  #: the shared DBN (features "all"), else None
    out: Path  #: cache/models/<key>.safetensors
    progress: bool
    #: fine-tuning (the default head), or None for the thesis's frozen codes + softmax
    fine_tune: FineTuneConfig | None = field(default_factory=FineTuneConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)

    @property
    def frozen_out(self) -> Path:
        """Where the thesis's frozen-code model of the same pretraining is written."""
        return frozen_path(self.out)

    def train_config(self) -> TrainConfig:
        return TrainConfig(
            dbn=self.dbn_config,
            softmax=self.softmax_config,
            fine_tune=self.fine_tune,
            augment=self.augment,
        )


@dataclass(frozen=True)
class Done:
    """What a unit of work did (returned to the scheduler)."""

    path: Path  #: what it wrote
    seconds: float


def train_shared_dbn(task: SharedDBNTask) -> Done:
    """The DBN of a lab, trained without labels on every run's images, saved as a place
    model (its softmax fitted on all those frames, and unused) so that the safe model file
    format holds it."""
    started = time.perf_counter()
    with one_thread():
        parts = [read_run(run) for run in task.runs]
        pixels = np.concatenate([p.pixels for p in parts])
        rooms = [room for p in parts for room in p.rooms]
        model, _ = fit_place_model(
            pixels, rooms, task.dbn_config, task.softmax_config, progress=task.progress
        )
        save_model(model, task.out, force=True)
    return Done(task.out, time.perf_counter() - started)


def train_column_model(task: TrainTask) -> Done:
    """The column's place model. A run that is all of its log (the usual case) is trained
    by :func:`~streamplace.classifier.training.train_model` itself, the library call of
    ``streamplace train``: the model is the one that command writes."""
    started = time.perf_counter()
    with one_thread():
        if task.dbn is None and task.run.alone:
            train_model(
                [task.run.log],
                task.out,
                task.train_config(),
                force=True,
                progress=task.progress,
                frozen_output=task.frozen_out,
            )
        else:
            dbn = load_model(task.dbn).dbn if task.dbn is not None else None
            fitted = fit_run_model(
                read_run(task.run), task.train_config(), dbn, progress=task.progress
            )
            save_model(fitted.model, task.out, force=True)
            save_model(fitted.frozen, task.frozen_out, force=True)
    return Done(task.out, time.perf_counter() - started)


#: The default head's settings (frozen dataclasses, so one shared instance is safe).
DEFAULT_FINE_TUNE = FineTuneConfig()
DEFAULT_AUGMENT = AugmentConfig()


def task_settings(
    dbn_config: DBNConfig,
    softmax_config: SoftmaxConfig,
    fine_tune: FineTuneConfig | None = DEFAULT_FINE_TUNE,
    augment: AugmentConfig = DEFAULT_AUGMENT,
) -> dict[str, object]:
    """The training settings as JSON values, for cache keys and the report."""
    return {
        "dbn": dbn_config.to_json(),
        "softmax": asdict(softmax_config),
        "fine_tune": None if fine_tune is None else asdict(fine_tune),
        "augment": asdict(augment),
        "threads": THREADS,
    }


def baseline_settings(names: Sequence[str], config: BaselineConfig) -> dict[str, object]:
    return {"names": list(names), "config": asdict(config)}
