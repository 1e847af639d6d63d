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

A unit writes nothing where it runs but scratch files of its own (deleted before it
returns): it takes the cache entries it needs as bytes (a shared DBN, a model to test) and
returns its results as values, :class:`Entry` items of its :class:`Done`, which the
evaluation's follow-up stores in the cache, each atomically, in this process
(:meth:`Done.store`). So a unit runs alike on a cluster's worker, whose disk is not this
process's, and a worker that dies mid-unit leaves no entry; an interrupted evaluation loses
at most the units in flight. The logs are read at their paths (on a cluster: shared
storage, the same path on every node).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from streamplace.atomic import atomic_file
from streamplace.classifier.baselines import BaselineConfig
from streamplace.classifier.configs import (
    AugmentConfig,
    DBNConfig,
    FineTuneConfig,
    SoftmaxConfig,
    TrainConfig,
)
from streamplace.classifier.dbn import DBN
from streamplace.classifier.fitting import Fitted, fit_calibrated
from streamplace.classifier.model import fit_place_model
from streamplace.classifier.modelfile import load_model, model_bytes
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
        poses=data.poses[rows] if data.poses.shape[0] == len(data.rooms) else data.poses,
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


@contextmanager
def scratch_files(entries: Sequence[Entry]) -> Iterator[list[Path]]:
    """Each entry as a file of its name in a scratch folder of this unit's own, deleted on
    the way out: a model given as bytes, for the readers that take a path."""
    with tempfile.TemporaryDirectory(prefix="streamplace-unit-") as folder:
        paths = []
        for entry in entries:
            path = Path(folder) / entry.path.name
            path.write_bytes(entry.data)
            paths.append(path)
        yield paths


@dataclass(frozen=True)
class SharedDBNTask:
    """Train one DBN on the images of all runs of a lab (transductive features)."""

    environment: str
    normalization: str
    runs: tuple[Run, ...]
    dbn_config: DBNConfig
    softmax_config: SoftmaxConfig
    out: Path  #: cache/dbn/<key>.safetensors, where the client stores it
    progress: bool


@dataclass(frozen=True)
class TrainTask:
    """Train the model of one column (a training run, a normalization, a feature mode)."""

    features: Features
    run: Run
    dbn_config: DBNConfig
    softmax_config: SoftmaxConfig
    dbn: Entry | None  #: the shared DBN's model file (features "all"), else None
    out: Path  #: cache/models/<key>.safetensors, where the client stores it
    progress: bool
    #: fine-tuning (the default head), or None for the thesis's frozen codes + softmax
    fine_tune: FineTuneConfig | None = field(default_factory=FineTuneConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)

    @property
    def frozen_out(self) -> Path:
        """Where the thesis's frozen-code model of the same pretraining is stored."""
        return frozen_path(self.out)

    def train_config(self) -> TrainConfig:
        return TrainConfig(
            dbn=self.dbn_config,
            softmax=self.softmax_config,
            fine_tune=self.fine_tune,
            augment=self.augment,
        )


@dataclass(frozen=True)
class Entry:
    """A cache entry as a value: where it is (or is to be) in the client's cache, and its
    bytes (a unit's input or result)."""

    path: Path
    data: bytes


@dataclass(frozen=True)
class Done:
    """What a unit of work did (returned to the scheduler): its results, in the order they
    are stored (a model before its frozen twin), and how long it took."""

    outputs: tuple[Entry, ...]  #: what to store in the cache
    seconds: float

    def store(self) -> None:
        """Write every output into the cache, each atomically (a temporary file, then a
        rename): an interruption leaves the entries before it, never a partial one."""
        for output in self.outputs:
            with atomic_file(output.path, force=True) as stream:
                stream.write(output.data)


def train_shared_dbn(task: SharedDBNTask) -> Done:
    """The DBN of a lab, trained without labels on every run's images, as a place model
    (its softmax fitted on all those frames, and unused) so that the safe model file format
    holds it."""
    started = time.perf_counter()
    with one_thread():
        parts = [read_run(run) for run in task.runs]
        pixels = np.concatenate([p.pixels for p in parts])
        rooms = [room for p in parts for room in p.rooms]
        model, _ = fit_place_model(
            pixels, rooms, task.dbn_config, task.softmax_config, progress=task.progress
        )
        data = model_bytes(model)
    return Done((Entry(task.out, data),), time.perf_counter() - started)


def train_column_model(task: TrainTask) -> Done:
    """The column's place model and its frozen-code twin. A run that is all of its log (the
    usual case) is trained by :func:`~streamplace.classifier.training.train_model` itself,
    the library call of ``streamplace train`` (into scratch files): the model is the one
    that command writes."""
    started = time.perf_counter()
    with one_thread():
        if task.dbn is None and task.run.alone:
            with tempfile.TemporaryDirectory(prefix="streamplace-unit-") as folder:
                out = Path(folder) / task.out.name
                frozen = Path(folder) / task.frozen_out.name
                train_model(
                    [task.run.log],
                    out,
                    task.train_config(),
                    force=True,
                    progress=task.progress,
                    frozen_output=frozen,
                )
                model, frozen_model = out.read_bytes(), frozen.read_bytes()
        else:
            dbn = None
            if task.dbn is not None:
                with scratch_files([task.dbn]) as (path,):
                    dbn = load_model(path).dbn
            fitted = fit_run_model(
                read_run(task.run), task.train_config(), dbn, progress=task.progress
            )
            model, frozen_model = model_bytes(fitted.model), model_bytes(fitted.frozen)
    outputs = (Entry(task.out, model), Entry(task.frozen_out, frozen_model))
    return Done(outputs, time.perf_counter() - started)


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
