"""The cells of an evaluation and their units of work.

A :class:`Cell` is one column of one block (feature mode x normalization) of thesis Tables
5.1-5.2: a model, then one test record per test run of the column. :class:`CellWork` has
each cell's units done, each taken from the cache when it holds it (keys:
:mod:`.cache`), else submitted to the :class:`~.schedule.Scheduler`:

1. for transductive features (``"all"``), one shared DBN per lab and normalization;
2. per cell, its model: the caller's (given), the cache's, or trained (on the shared DBN
   for transductive features);
3. per cell, its test records: the cache's, or tested, all the missing runs of a cell in
   one unit.

A unit gets the cache entries it needs as bytes and returns its results as values
(:class:`~.work.Done`); its follow-up, in this process, stores them in the cache (each
entry atomically, a model before its sidecar) before anything depends on them: the cache
is written by this process alone, wherever the units run.

Every unit is counted in :class:`~.config.WorkCounts` and told as an
:class:`~.config.Event` when it is done or found in the cache, in the order of the steps
above, cell by cell.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from streamplace.atomic import file_sha256
from streamplace.classifier.configs import SoftmaxConfig
from streamplace.classifier.features import Normalization
from streamplace.classifier.modelfile import load_model
from streamplace.errors import RecordingError, StreamplaceError
from streamplace.evaluate.cache import (
    RunDigest,
    dbn_key,
    model_key,
    read_json,
    record_key,
    write_json,
)
from streamplace.evaluate.config import (
    EvaluateConfig,
    EventKind,
    Features,
    Source,
    TrainedModel,
    WorkCounts,
)
from streamplace.evaluate.runs import Column, Run
from streamplace.evaluate.schedule import Scheduler
from streamplace.evaluate.testing import TestTask, test_column
from streamplace.evaluate.work import (
    Done,
    Entry,
    SharedDBNTask,
    TrainTask,
    baseline_settings,
    frozen_path,
    task_settings,
    train_column_model,
    train_shared_dbn,
)
from streamplace.replay import ReplayConfig

#: Tells one event: (kind, source, text, progress steps done).
Tell = Callable[[EventKind, Source, str, int], None]


@dataclass
class Cell:
    """One column of one block: its model and test records."""

    features: Features
    normalization: Normalization
    column: Column
    model: Path | None = None
    frozen: Path | None = None  #: the thesis's frozen-code model of the same training
    model_sha256: str = ""
    source: Source = ""
    train_seconds: float | None = None
    records: list[Path] = field(default_factory=list)  #: cache/tests/<key>.json per test run
    meta: dict[str, Any] = field(default_factory=dict)  #: what every record of the cell says

    @property
    def label(self) -> str:
        mode = "transductive" if self.features == "all" else "inductive"
        return f"{self.column.label} ({self.normalization}, {mode})"


def plan_cells(config: EvaluateConfig, columns: Sequence[Column]) -> list[Cell]:
    """The cells, block by block (feature mode, then normalization), column by column."""
    return [
        Cell(features, norm, column)
        for features in config.features
        for norm in config.normalizations
        for column in columns
    ]


def shared_dbns(cells: Sequence[Cell]) -> list[tuple[str, Normalization]]:
    """The (lab, normalization) of each shared DBN the cells need, sorted."""
    return sorted({(c.column.environment, c.normalization) for c in cells if c.features == "all"})


def count_steps(cells: Sequence[Cell]) -> int:
    """The progress bar's steps: the shared DBNs, the models and the test runs."""
    return len(shared_dbns(cells)) + len(cells) + sum(len(c.column.tests) for c in cells)


def _loads(path: Path) -> bool:
    """A cached model that loads; one that does not is trained again."""
    if not path.is_file():
        return False
    try:
        load_model(path)
    except StreamplaceError:
        return False
    return True


def read_records(cells: Sequence[Cell]) -> list[dict[str, Any]]:
    """Every cell's test records from the cache, each with its cell's ``meta`` (how the
    model was had is this call's answer, not the cached one's)."""
    records = []
    for cell in cells:
        for path in cell.records:
            doc = read_json(path)
            if not isinstance(doc, dict):
                raise StreamplaceError(f"{path}: cache entry vanished while evaluating")
            records.append({**doc, **cell.meta})
    return records


@dataclass(eq=False, kw_only=True)
class CellWork:
    """Has the units of ``cells`` done (the module's docstring says which and in what
    order), in ``scheduler``, counting them in ``work``."""

    config: EvaluateConfig
    runs: Sequence[Run]
    cells: Sequence[Cell]
    cache: Path
    given: dict[tuple[str, str], TrainedModel]
    scheduler: Scheduler
    work: WorkCounts
    tell: Tell
    progress: bool  #: the units' own progress bars
    softmax_config: SoftmaxConfig = field(init=False, default_factory=SoftmaxConfig)
    replay_config: ReplayConfig = field(init=False)
    baselines: dict[str, object] = field(init=False)
    dbn_paths: dict[tuple[str, str], Path] = field(init=False, default_factory=dict)
    _digests: dict[Path, str] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.replay_config = self.config.replay_config()
        self.baselines = baseline_settings(self.config.baselines, self.config.baseline_config())

    def run(self) -> None:
        """Submit the shared DBNs and the inductive models, then run every unit; the rest
        is submitted by the follow-ups."""
        for env, norm in shared_dbns(self.cells):
            self._submit_dbn(env, norm)
        for cell in self.cells:
            if cell.features == "train":
                self._submit_model(cell)
        self.scheduler.run()

    def _digest(self, path: Path) -> str:
        if path not in self._digests:
            try:
                self._digests[path] = file_sha256(path)
            except OSError as exc:  # gone or unreadable since the plan read it
                raise RecordingError(f"{path}: cannot be read: {exc.strerror or exc}") from None
        return self._digests[path]

    def _settings(self, norm: Normalization) -> dict[str, object]:
        config = self.config
        return task_settings(
            config.dbn_config(norm), self.softmax_config, config.fine_tune, config.augment
        )

    # ------------------------------------------------------------------ shared DBNs

    def _submit_dbn(self, env: str, norm: Normalization) -> None:
        env_runs = tuple(r for r in self.runs if r.environment == env)
        key = dbn_key(
            runs=[(r.key, self._digest(r.log)) for r in env_runs], settings=self._settings(norm)
        )
        path = self.cache / "dbn" / f"{key}.safetensors"
        if _loads(path):
            self._dbn_ready(env, norm, path, len(env_runs), None)
            return
        task = SharedDBNTask(
            env,
            norm,
            env_runs,
            self.config.dbn_config(norm),
            self.softmax_config,
            path,
            self.progress,
        )
        then = partial(self._dbn_ready, env, norm, path, len(env_runs))
        self.scheduler.submit(train_shared_dbn, task, then, f"the shared DBN of {env} ({norm})")

    def _dbn_ready(
        self, env: str, norm: Normalization, path: Path, runs: int, done: Done | None
    ) -> None:
        """The shared DBN of ``env`` is at ``path`` (trained now, stored here; or None: the
        cache's): submit the models of its cells."""
        if done is not None:
            done.store()
        self.dbn_paths[(env, norm)] = path
        if done is None:
            self.work.dbn_reused += 1
            self.tell("dbn", "cache", f"reused the shared DBN of {env} ({norm})", 1)
        else:
            self.work.dbn_trained += 1
            self.work.training_seconds += done.seconds
            self.tell(
                "dbn",
                "trained",
                f"trained the shared DBN of {env} ({norm}, {runs} runs, "
                f"transductive) in {done.seconds:.0f} s",
                1,
            )
        for cell in self.cells:
            if (cell.features, cell.column.environment, cell.normalization) == ("all", env, norm):
                self._submit_model(cell)

    # ------------------------------------------------------------------ models

    def _submit_model(self, cell: Cell) -> None:
        config = self.config
        train = cell.column.train
        norm = cell.normalization
        if cell.features == "train" and (train.key, norm) in self.given:
            self._use_given(cell, self.given[(train.key, norm)])
            return
        dbn = (
            self.dbn_paths.get((cell.column.environment, norm)) if cell.features == "all" else None
        )
        key = model_key(
            features=cell.features,
            run=train.key,
            log_sha256=self._digest(train.log),
            alone=train.alone,
            dbn_sha256=self._digest(dbn) if dbn is not None else None,
            settings=self._settings(norm),
        )
        path = self.cache / "models" / f"{key}.safetensors"
        cell.model, cell.frozen = path, frozen_path(path)
        if _loads(path) and _loads(cell.frozen):
            note = read_json(path.with_suffix(".json"))
            seconds = note.get("seconds") if isinstance(note, dict) else None
            cell.source = "cache"
            cell.train_seconds = float(seconds) if isinstance(seconds, int | float) else None
            self.work.models_reused += 1
            self.tell("model", "cache", f"reused the model of {cell.label} from the cache", 1)
            self._submit_tests(cell)
            return
        task = TrainTask(
            features=cell.features,
            run=train,
            dbn_config=config.dbn_config(norm),
            softmax_config=self.softmax_config,
            dbn=Entry(dbn, dbn.read_bytes()) if dbn is not None else None,
            out=path,
            progress=self.progress,
            fine_tune=config.fine_tune,
            augment=config.augment,
        )
        self.scheduler.submit(
            train_column_model,
            task,
            partial(self._model_trained, cell, key),
            f"the training of {cell.label}",
        )

    def _use_given(self, cell: Cell, given: TrainedModel) -> None:
        cell.model, cell.source = given.model, "given"
        cell.frozen = Path(given.frozen) if given.frozen is not None else None
        self.work.models_given += 1
        self.tell("model", "given", f"using the given model {cell.model} for {cell.label}", 1)
        self._submit_tests(cell)

    def _model_trained(self, cell: Cell, key: str, done: Done) -> None:
        """The model of ``cell`` is trained: store it and its frozen twin, note what it was
        trained on beside it (the cache's sidecar), then submit its tests."""
        assert cell.model is not None
        done.store()
        train, norm = cell.column.train, cell.normalization
        cell.source, cell.train_seconds = "trained", done.seconds
        self.work.models_trained += 1
        self.work.training_seconds += done.seconds
        write_json(
            cell.model.with_suffix(".json"),
            {
                "key": key,
                "label": cell.label,
                "features": cell.features,
                "normalization": norm,
                "run": train.key,
                "log": str(train.log),
                "log_sha256": self._digest(train.log),
                "settings": self._settings(norm),
                "seconds": done.seconds,
            },
        )
        self.tell("model", "trained", f"trained {cell.label} in {done.seconds:.0f} s", 1)
        self._submit_tests(cell)

    # ------------------------------------------------------------------ tests

    def _submit_tests(self, cell: Cell) -> None:
        assert cell.model is not None
        cell.model_sha256 = self._digest(cell.model)
        train = cell.column.train
        cell.meta = {
            "features": cell.features,
            "normalization": cell.normalization,
            "environment": cell.column.environment,
            "column": cell.column.label,
            "train_condition": cell.column.condition,
            "train_run": train.key,
            "train_log": str(train.log),
            "train_log_sha256": self._digest(train.log),
            "model_sha256": cell.model_sha256,
            "model_source": cell.source,
            "model_seconds": cell.train_seconds,
        }
        missing: list[tuple[Run, str, Path]] = []
        for test in cell.column.tests:
            key = record_key(
                model_sha256=cell.model_sha256,
                frozen_sha256=self._digest(cell.frozen) if cell.frozen else None,
                train=RunDigest(train.key, self._digest(train.log)),
                test=RunDigest(test.key, self._digest(test.log)),
                replay=self.replay_config.settings(),
                baselines=self.baselines,
                block=(cell.features, cell.normalization, cell.column.label),
            )
            path = self.cache / "tests" / f"{key}.json"
            cell.records.append(path)
            doc = read_json(path)
            if isinstance(doc, dict) and doc.get("key") == key:
                self.work.tests_reused += 1
                self.tell("test", "cache", f"reused the results of {cell.label} on {test.key}", 1)
            else:
                missing.append((test, self._digest(test.log), path))
        if not missing:
            return
        task = TestTask(
            model=Entry(cell.model, cell.model.read_bytes()),
            frozen=(
                Entry(cell.frozen, cell.frozen.read_bytes()) if cell.frozen is not None else None
            ),
            train=train,
            tests=tuple(missing),
            baselines=self.config.baselines,
            baseline_config=self.config.baseline_config(),
            replay=self.replay_config,
            meta=cell.meta,
        )
        self.scheduler.submit(
            test_column,
            task,
            partial(self._tested, cell, len(missing)),
            f"the tests of {cell.label}",
        )

    def _tested(self, cell: Cell, runs: int, done: Done) -> None:
        done.store()
        self.work.tests_run += runs
        self.work.testing_seconds += done.seconds
        self.tell(
            "test",
            "computed",
            f"tested {cell.label} on {runs} run(s) in {done.seconds:.0f} s",
            runs,
        )
