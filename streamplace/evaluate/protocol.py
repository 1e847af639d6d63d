"""``streamplace evaluate`` as a library call: the thesis's protocol (Hasasneh 2012 §5.2.2,
after Ullah et al. 2008) over some logs, into a report folder.

Per lab (and lab part), per training condition, per normalization and feature mode: train
on the condition's first run, test on every other run of the lab, under every condition.
The work is a small graph: (for transductive features) one DBN per lab and normalization,
then one model per column, then the column's test runs; each unit is cached by content
hash (:mod:`.cache`), so an interrupted evaluation resumes and a second one only rewrites
the report. ``jobs`` runs independent units in worker processes, each with one torch
thread, so the figures are the same for any ``jobs``.

Map: :func:`evaluate` plans the cells (columns x blocks), schedules their units (in this
process or in workers, resumable) and gathers the records; its types are in :mod:`.config`,
the units themselves in :mod:`.work`, the report in :mod:`.report`.
"""

from __future__ import annotations

import itertools
import multiprocessing
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from streamplace.classifier.features import Normalization
from streamplace.classifier.modelfile import load_model
from streamplace.classifier.softmax import SoftmaxConfig
from streamplace.errors import ConfigError, ModelError, StreamplaceError, UsageError
from streamplace.evaluate.cache import cache_key, prepare, read_json, write_json
from streamplace.evaluate.config import (
    EvaluateConfig,
    EvaluateReport,
    Event,
    EventKind,
    Source,
    TrainedModel,
    WorkCounts,
)
from streamplace.evaluate.runs import Column, Run, find_runs, plan_columns
from streamplace.evaluate.tables import build_table, row_specs
from streamplace.evaluate.work import (
    Done,
    Features,
    SharedDBNTask,
    TestTask,
    TrainTask,
    baseline_settings,
    frozen_path,
    task_settings,
    test_column,
    train_column_model,
    train_shared_dbn,
)
from streamplace.replay.pipeline import file_sha256 as file_digest

# ---------------------------------------------------------------------- scheduling


class _Inline(Executor):
    """Runs the units in this process (``jobs`` = 1), one at a time, in submission order,
    when :meth:`run_next` is called: each unit's follow-up is handled before the next unit
    starts, as with worker processes."""

    def __init__(self) -> None:
        self.queue: list[tuple[Future[Any], Callable[[], Any]]] = []

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        future: Future[Any] = Future()
        self.queue.append((future, lambda: fn(*args, **kwargs)))
        return future

    def run_next(self) -> Future[Any]:
        future, call = self.queue.pop(0)
        try:
            future.set_result(call())
        except Exception as exc:  # a KeyboardInterrupt propagates at once
            future.set_exception(exc)
        return future


@contextmanager
def _executor(jobs: int) -> Iterator[Executor]:
    if jobs == 1:
        yield _Inline()
        return
    # spawn, not fork: a forked torch with live OpenMP threads can hang
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"))
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


@dataclass
class _Cell:
    """One column of one block: its model and test records."""

    features: Features
    normalization: Normalization
    column: Column
    model: Path | None = None
    frozen: Path | None = None  #: the thesis's frozen-code model of the same training
    model_sha256: str = ""
    source: Source = ""
    train_seconds: float | None = None
    records: list[Path] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)  #: what every record of the cell says

    @property
    def label(self) -> str:
        mode = "transductive" if self.features == "all" else "inductive"
        return f"{self.column.label} ({self.normalization}, {mode})"


def _given_models(
    trained: Sequence[TrainedModel],
    runs: Sequence[Run],
    columns: Sequence[Column],
    config: EvaluateConfig,
) -> dict[tuple[str, str], TrainedModel]:
    """The caller's models by (training run, normalization), each checked against the
    evaluation's settings."""
    out: dict[tuple[str, str], TrainedModel] = {}
    trains = {c.train.key for c in columns}
    for given in trained:
        log, path = Path(given.log), Path(given.model)
        mine = [r for r in runs if r.log.resolve() == log.resolve()]
        if len(mine) != 1:
            raise UsageError(
                f"{log}: a given model's training log must be one of the logs evaluated and "
                f"hold one run (it holds {len(mine)})"
            )
        run = mine[0]
        if run.key not in trains:
            raise UsageError(
                f"{log}: {run.key} is not the first run of its condition, so no column trains on it"
            )
        model = load_model(path)
        norm = model.dbn.config.normalization
        if norm not in config.normalizations:
            continue
        expected = config.dbn_config(norm).to_json()
        got = model.dbn.config.to_json()
        diff = {k: (got.get(k), v) for k, v in expected.items() if got.get(k) != v}
        if diff:
            detail = ", ".join(f"{k} {a} (evaluate: {b})" for k, (a, b) in sorted(diff.items()))
            raise ConfigError(f"{path}: model trained with other settings: {detail}")
        # the softmax's λ is chosen on held-out frames: the other settings must agree
        theirs = {**asdict(model.softmax_config), "weight_decay": None}
        if theirs != {**asdict(SoftmaxConfig()), "weight_decay": None}:
            raise ConfigError(f"{path}: model's softmax has other settings than evaluate's")
        head = "frozen" if config.fine_tune is None else "fine-tuned"
        if model.head != head:
            raise ConfigError(f"{path}: model's head is {model.head}, evaluate's is {head}")
        if model.calibration is None:
            raise ModelError(
                f"{path}: model has no calibration for the Bayes filter; train it with "
                "`streamplace train`"
            )
        out[(run.key, norm)] = given
    return out


def _loads(path: Path) -> bool:
    """A cached model that loads; one that does not is trained again."""
    if not path.is_file():
        return False
    try:
        load_model(path)
    except StreamplaceError:
        return False
    return True


#: The thesis's protocol with every default (frozen, so one shared instance is safe).
DEFAULT_CONFIG = EvaluateConfig()


def evaluate(
    logs: Sequence[Path],
    report_dir: Path,
    config: EvaluateConfig = DEFAULT_CONFIG,
    *,
    trained: Sequence[TrainedModel] = (),
    progress: bool = False,
    on_event: Callable[[Event], None] | None = None,
) -> EvaluateReport:
    """Run the thesis protocol on ``logs`` (files or folders of them) and write the report
    into ``report_dir`` (``report.md``, ``results.csv``, ``results.json``, ``figures/``),
    with its cache in ``report_dir/cache``.

    ``trained`` models are used for their columns instead of training (the demo's model);
    ``on_event`` is told of every unit as it is trained, tested or reused; ``progress``
    shows a progress bar. Raises :class:`~streamplace.errors.StreamplaceError` on bad
    input (no logs, a lab with one run, a folder that cannot be written) before any
    training."""
    from streamplace.evaluate.report import write_report

    started = time.perf_counter()
    runs, warnings = find_runs(logs)
    columns = plan_columns(runs)
    if config.conditions is not None:
        columns = [c for c in columns if c.condition in config.conditions]
        if not columns:
            raise UsageError(
                f"no training run under {', '.join(config.conditions) or 'no condition'} "
                "among the logs"
            )
    if config.timeline is not None and config.timeline not in {r.key for r in runs}:
        raise UsageError(f"--timeline {config.timeline}: no such run among the logs")
    report_dir = Path(report_dir)
    cache = prepare(report_dir)
    given = _given_models(trained, runs, columns, config)
    digests: dict[Path, str] = {}

    def digest(path: Path) -> str:
        if path not in digests:
            digests[path] = file_digest(path)
        return digests[path]

    work = WorkCounts()
    softmax_config = SoftmaxConfig()
    replay_config = config.replay_config()
    baselines = baseline_settings(config.baselines, config.baseline_config())
    cells = [
        _Cell(features, norm, column)
        for features in config.features
        for norm in config.normalizations
        for column in columns
    ]
    shared = sorted({(c.column.environment, c.normalization) for c in cells if c.features == "all"})
    total = len(shared) + len(cells) + sum(len(c.column.tests) for c in cells)
    bar = tqdm(total=total, desc="evaluate", unit="step", disable=not progress, leave=False)

    def tell(kind: EventKind, source: Source, text: str, steps: int = 1) -> None:
        bar.update(steps)
        if on_event is not None:
            on_event(Event(kind, source, text))

    for text in warnings:
        tell("warning", "", text, 0)

    inner_progress = progress and config.jobs == 1
    with bar, _executor(config.jobs) as pool:
        pending: dict[Future[Done], tuple[int, Callable[[Done], None]]] = {}
        order = itertools.count()  #: finished units are handled in submission order
        dbn_paths: dict[tuple[str, str], Path] = {}

        def submit_tests(cell: _Cell) -> None:
            assert cell.model is not None
            cell.model_sha256 = digest(cell.model)
            train = cell.column.train
            meta = cell.meta = {
                "features": cell.features,
                "normalization": cell.normalization,
                "environment": cell.column.environment,
                "column": cell.column.label,
                "train_condition": cell.column.condition,
                "train_run": train.key,
                "train_log": str(train.log),
                "train_log_sha256": digest(train.log),
                "model_sha256": cell.model_sha256,
                "model_source": cell.source,
                "model_seconds": cell.train_seconds,
            }
            missing: list[tuple[Run, str, Path]] = []
            for test in cell.column.tests:
                key = cache_key(
                    {
                        "kind": "test",
                        "model_sha256": cell.model_sha256,
                        "frozen_sha256": digest(cell.frozen) if cell.frozen else None,
                        "train_run": train.key,
                        "train_log_sha256": digest(train.log),
                        "test_run": test.key,
                        "test_log_sha256": digest(test.log),
                        "replay": replay_config.settings(),
                        "baselines": baselines,
                        "block": [cell.features, cell.normalization, cell.column.label],
                    }
                )
                path = cache / "tests" / f"{key}.json"
                cell.records.append(path)
                doc = read_json(path)
                if isinstance(doc, dict) and doc.get("key") == key:
                    work.tests_reused += 1
                    tell("test", "cache", f"reused the results of {cell.label} on {test.key}")
                else:
                    missing.append((test, digest(test.log), path))
            if not missing:
                return
            task = TestTask(
                model=cell.model,
                frozen=cell.frozen,
                train=train,
                tests=tuple(missing),
                baselines=config.baselines,
                baseline_config=config.baseline_config(),
                replay=replay_config,
                meta=meta,
            )

            def tested(done: Done) -> None:
                work.tests_run += len(missing)
                work.testing_seconds += done.seconds
                tell(
                    "test",
                    "computed",
                    f"tested {cell.label} on {len(missing)} run(s) in {done.seconds:.0f} s",
                    len(missing),
                )

            pending[pool.submit(test_column, task)] = (next(order), tested)

        def submit_model(cell: _Cell) -> None:
            train = cell.column.train
            norm = cell.normalization
            if cell.features == "train" and (train.key, norm) in given:
                mine = given[(train.key, norm)]
                cell.model, cell.source = mine.model, "given"
                cell.frozen = Path(mine.frozen) if mine.frozen is not None else None
                work.models_given += 1
                tell("model", "given", f"using the given model {cell.model} for {cell.label}")
                submit_tests(cell)
                return
            dbn = dbn_paths.get((cell.column.environment, norm)) if cell.features == "all" else None
            key = cache_key(
                {
                    "kind": "model",
                    "features": cell.features,
                    "run": train.key,
                    "log_sha256": digest(train.log),
                    "alone": train.alone,
                    "dbn_sha256": digest(dbn) if dbn is not None else None,
                    "settings": task_settings(
                        config.dbn_config(norm), softmax_config, config.fine_tune, config.augment
                    ),
                }
            )
            path = cache / "models" / f"{key}.safetensors"
            sidecar = path.with_suffix(".json")
            cell.model, cell.frozen = path, frozen_path(path)
            if _loads(path) and _loads(cell.frozen):
                note = read_json(sidecar)
                seconds = note.get("seconds") if isinstance(note, dict) else None
                cell.source = "cache"
                cell.train_seconds = float(seconds) if isinstance(seconds, int | float) else None
                work.models_reused += 1
                tell("model", "cache", f"reused the model of {cell.label} from the cache")
                submit_tests(cell)
                return
            task = TrainTask(
                features=cell.features,
                run=train,
                dbn_config=config.dbn_config(norm),
                softmax_config=softmax_config,
                dbn=dbn,
                out=path,
                progress=inner_progress,
                fine_tune=config.fine_tune,
                augment=config.augment,
            )

            def done_training(done: Done) -> None:
                cell.source, cell.train_seconds = "trained", done.seconds
                work.models_trained += 1
                work.training_seconds += done.seconds
                write_json(
                    sidecar,
                    {
                        "key": key,
                        "label": cell.label,
                        "features": cell.features,
                        "normalization": norm,
                        "run": train.key,
                        "log": str(train.log),
                        "log_sha256": digest(train.log),
                        "settings": task_settings(
                            config.dbn_config(norm),
                            softmax_config,
                            config.fine_tune,
                            config.augment,
                        ),
                        "seconds": done.seconds,
                    },
                )
                tell("model", "trained", f"trained {cell.label} in {done.seconds:.0f} s")
                submit_tests(cell)

            pending[pool.submit(train_column_model, task)] = (next(order), done_training)

        def submit_dbn(env: str, norm: Normalization) -> None:
            env_runs = tuple(r for r in runs if r.environment == env)
            key = cache_key(
                {
                    "kind": "dbn",
                    "runs": [(r.key, digest(r.log)) for r in env_runs],
                    "settings": task_settings(
                        config.dbn_config(norm), softmax_config, config.fine_tune, config.augment
                    ),
                }
            )
            path = cache / "dbn" / f"{key}.safetensors"
            mine = [c for c in cells if c.features == "all" and c.column.environment == env]
            mine = [c for c in mine if c.normalization == norm]

            def ready(done: Done | None) -> None:
                dbn_paths[(env, norm)] = path
                if done is None:
                    work.dbn_reused += 1
                    tell("dbn", "cache", f"reused the shared DBN of {env} ({norm})")
                else:
                    work.dbn_trained += 1
                    work.training_seconds += done.seconds
                    tell(
                        "dbn",
                        "trained",
                        f"trained the shared DBN of {env} ({norm}, {len(env_runs)} runs, "
                        f"transductive) in {done.seconds:.0f} s",
                    )
                for cell in mine:
                    submit_model(cell)

            if _loads(path):
                ready(None)
                return
            task = SharedDBNTask(
                env,
                norm,
                env_runs,
                config.dbn_config(norm),
                softmax_config,
                path,
                inner_progress,
            )
            pending[pool.submit(train_shared_dbn, task)] = (next(order), ready)

        for env, norm in shared:
            submit_dbn(env, norm)
        for cell in cells:
            if cell.features == "train":
                submit_model(cell)
        while pending:
            if isinstance(pool, _Inline):
                finished = {pool.run_next()}
            else:
                finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=lambda f: pending[f][0]):
                _, then = pending.pop(future)
                then(future.result())  # a unit's error is raised here, in this process

    records = []
    for cell in cells:
        for path in cell.records:
            doc = read_json(path)
            if not isinstance(doc, dict):
                raise StreamplaceError(f"{path}: cache entry vanished while evaluating")
            records.append({**doc, **cell.meta})  # how the model was had: this run's answer
    labels = [c.label for c in columns]
    blocks = [(f, n) for f in config.features for n in config.normalizations]
    table = build_table(
        records, labels, blocks, row_specs(config.baselines, config.threshold, config.lag)
    )
    for record in records:
        warnings.extend(w for w in record.get("warnings", []) if w not in warnings)
    files, comparisons = write_report(
        report_dir,
        config=config,
        runs=runs,
        columns=columns,
        table=table,
        records=records,
        work=work,
        seconds=time.perf_counter() - started,
        warnings=warnings,
        on_warning=lambda text: tell("warning", "", text, 0),
    )
    slim = tuple({k: v for k, v in r.items() if k not in ("sweep", "timeline")} for r in records)
    return EvaluateReport(
        report_dir=report_dir,
        files=tuple(files),
        runs=tuple(runs),
        columns=tuple(columns),
        table=table,
        records=slim,
        work=work,
        seconds=time.perf_counter() - started,
        warnings=tuple(warnings),
        comparisons=comparisons,
    )
