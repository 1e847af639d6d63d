"""``streamplace evaluate`` as a library call: the thesis's protocol (Hasasneh 2012 §5.2.2,
after Ullah et al. 2008) over some logs, into a report folder.

Per lab (and lab part), per training condition, per normalization and feature mode: train
on the condition's first run, test on every other run of the lab, under every condition.
The work is a small graph: (for transductive features) one DBN per lab and normalization,
then one model per column, then the column's test runs; each unit is cached by content
hash (:mod:`.cache`), so an interrupted evaluation resumes and a second one only rewrites
the report. ``jobs`` runs independent units in worker processes, each with one torch
thread, so the figures are the same for any ``jobs``; ``cluster`` runs them on the workers
of a Dask cluster instead (:mod:`streamplace.cluster`), with the same figures. Wherever the units
run, they return their results and this process alone writes the cache.

Map: :func:`evaluate` is its steps in order: plan the columns (:mod:`.runs`), claim the
report folder (:func:`claim_report_dir`), check the caller's models
(:func:`check_given_models`), do the cells' units (:mod:`.cells`, scheduled by
:mod:`.schedule`, the units in :mod:`.work` and :mod:`.testing`), :func:`gather` the
records into the table (:mod:`.tables`) and write the report (:mod:`.report`). Its types
are in :mod:`.config`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from tqdm import tqdm

import streamplace.outdir as outdir
from streamplace.atomic import refuse_inputs
from streamplace.classifier.configs import SoftmaxConfig
from streamplace.classifier.modelfile import load_model
from streamplace.errors import ConfigError, ModelError, UsageError
from streamplace.evaluate.cache import prepare
from streamplace.evaluate.cells import (
    Cell,
    CellWork,
    Tell,
    count_steps,
    plan_cells,
    read_records,
)
from streamplace.evaluate.config import (
    EvaluateConfig,
    EvaluateReport,
    Event,
    EventKind,
    Findings,
    Source,
    TrainedModel,
    WorkCounts,
)
from streamplace.evaluate.report import OWNER, report_files, write_report
from streamplace.evaluate.runs import Column, Run, find_runs, plan_columns
from streamplace.evaluate.schedule import Scheduler
from streamplace.evaluate.tables import build_table, row_specs
from streamplace.evaluate.testing import without_arrays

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
    force: bool = False,
    cluster: str | None = None,
) -> EvaluateReport:
    """Run the thesis protocol on ``logs`` (files or folders of them) and write the report
    into ``report_dir`` (``report.md``, ``results.csv``, ``results.json``, ``figures/``),
    with its cache in ``report_dir/cache``.

    ``trained`` models are used for their columns instead of training (the demo's model);
    ``on_event`` is told of every unit as it is trained, tested or reused; ``progress``
    shows a progress bar. ``cluster`` is the address of a Dask scheduler whose workers run
    the units (``config.jobs`` must then be 1); it is reached and its workers checked
    before the report folder is touched. Raises
    :class:`~streamplace.errors.StreamplaceError` on bad input (no logs, a lab with one run,
    a folder that cannot be written, a cluster that cannot be used) before any training.

    ``report_dir`` must be new, empty or an earlier report folder of evaluate's; ``force``
    writes into another folder too. Either way no file evaluate did not write is replaced
    or deleted (:func:`claim_report_dir`)."""
    started = time.perf_counter()
    scheduler = Scheduler(config.jobs, cluster)  # refuses a cluster with jobs
    runs, columns, warnings = plan_protocol(logs, config)
    report_dir = Path(report_dir)
    work = WorkCounts()
    with scheduler:  # a cluster is reached and checked here
        claim_report_dir(
            report_dir, config, columns, [*logs, *(r.log for r in runs)], trained, force
        )
        cache = prepare(report_dir)
        given = check_given_models(trained, runs, columns, config)
        cells = plan_cells(config, columns)
        bar = tqdm(
            total=count_steps(cells),
            desc="evaluate",
            unit="step",
            disable=not progress,
            leave=False,
        )
        tell = _teller(bar, on_event)
        for text in warnings:
            tell("warning", "", text, 0)
        with bar:
            CellWork(
                config=config,
                runs=runs,
                cells=cells,
                cache=cache,
                given=given,
                scheduler=scheduler,
                work=work,
                tell=tell,
                progress=progress and config.jobs == 1 and cluster is None,
            ).run()
        workers = scheduler.workers
    where = (
        None if cluster is None else f"on the {workers} worker(s) of the Dask cluster at {cluster}"
    )
    found = gather(config, runs, columns, cells, work, warnings, started, where)
    files, comparisons = write_report(
        report_dir, found, on_warning=lambda text: tell("warning", "", text, 0)
    )
    return EvaluateReport(
        report_dir=report_dir,
        files=tuple(files),
        runs=found.runs,
        columns=found.columns,
        table=found.table,
        records=tuple(without_arrays(r) for r in found.records),
        work=work,
        seconds=time.perf_counter() - started,
        warnings=found.warnings,
        comparisons=comparisons,
    )


def plan_protocol(
    logs: Sequence[Path], config: EvaluateConfig
) -> tuple[list[Run], list[Column], list[str]]:
    """The runs of ``logs``, the columns ``config`` asks for, and the warnings of finding
    the runs; :class:`UsageError` for no column or an unknown ``timeline`` run."""
    runs, warnings = find_runs(logs)
    columns = plan_columns(runs)
    if config.conditions is not None:
        present = sorted({c.condition for c in columns})
        missing = [c for c in config.conditions if c not in present]
        columns = [c for c in columns if c.condition in config.conditions]
        if missing or not columns:  # every condition asked for, not only some
            raise UsageError(
                f"no training run under {', '.join(missing) or 'no condition'} among the "
                f"logs (their training conditions: {', '.join(present) or 'none'})"
            )
    if config.timeline is not None and config.timeline not in {r.key for r in runs}:
        raise UsageError(f"{{timeline}} {config.timeline}: no such run among the logs", "timeline")
    return runs, columns, warnings


def claim_report_dir(
    report_dir: Path,
    config: EvaluateConfig,
    columns: Sequence[Column],
    logs: Sequence[Path],
    trained: Sequence[TrainedModel],
    force: bool,
) -> None:
    """Refuse a report folder that is one of the inputs (the logs, their folders, the
    given models), or one that holds files evaluate did not write (unless ``force``), or
    whose report files or cache exist and are not evaluate's (``force`` or not); then
    mark it as evaluate's (:mod:`streamplace.outdir`)."""
    models = [Path(p) for t in trained for p in (t.model, t.frozen) if p is not None]
    refuse_inputs(report_dir, [*logs, *models], "report folder")
    outdir.claim_folder(report_dir, OWNER, force=force, what="the report here")
    outdir.reserve(
        report_dir,
        OWNER,
        files=report_files(report_dir, config, columns),
        folders=[report_dir / "cache"],
    )


def check_given_models(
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


def gather(
    config: EvaluateConfig,
    runs: Sequence[Run],
    columns: Sequence[Column],
    cells: Sequence[Cell],
    work: WorkCounts,
    warnings: Sequence[str],
    started: float,
    where: str | None = None,
) -> Findings:
    """The cells' test records, read back from the cache, in thesis Tables 5.1-5.2 (one
    block per feature mode and normalization); the warnings of the records join those of
    finding the runs, each once. ``where`` says where the units ran when not in this
    machine's ``jobs``."""
    records = read_records(cells)
    labels = [c.label for c in columns]
    blocks = [(f, n) for f in config.features for n in config.normalizations]
    table = build_table(
        records, labels, blocks, row_specs(config.baselines, config.threshold, config.lag)
    )
    said = list(warnings)
    for record in records:
        said.extend(w for w in record.get("warnings", []) if w not in said)
    return Findings(
        config=config,
        runs=tuple(runs),
        columns=tuple(columns),
        table=table,
        records=tuple(records),
        work=work,
        seconds=time.perf_counter() - started,
        warnings=tuple(said),
        where=where,
    )


def _teller(bar: tqdm[Any], on_event: Callable[[Event], None] | None) -> Tell:
    """Tell an event: advance the progress bar by ``steps`` and pass it to ``on_event``."""

    def tell(kind: EventKind, source: Source, text: str, steps: int) -> None:
        bar.update(steps)
        if on_event is not None:
            on_event(Event(kind, source, text))

    return tell
