"""The report of an evaluation, each file written atomically into the report folder:

- ``report.md`` (:mod:`.markdown`): tables in the layout of thesis Tables 5.1-5.2, the
  thesis's effects checked one by one (:mod:`.comparisons`), the figures;
- ``results.csv``: the table in long form (:func:`~.tables.csv_rows`);
- ``results.json``: everything, per test run too (records :func:`~.testing.without_arrays`);
- ``figures/*.png`` (:mod:`.figures`), unless ``plots`` is off or matplotlib is missing.

The three report files are written from one table, so they agree cell for cell.

The folder is evaluate's own (:mod:`streamplace.outdir`, owner :data:`OWNER`): its marker
lists what evaluate wrote there. :func:`report_files` names the files before any work, so a
file of the same name that evaluate did not write is refused first; a figure of an earlier
call that this one does not draw is removed only when evaluate wrote it.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import streamplace.outdir as outdir
from streamplace.atomic import atomic_file
from streamplace.evaluate.cache import code_versions
from streamplace.evaluate.comparisons import comparisons
from streamplace.evaluate.config import EvaluateConfig, Findings
from streamplace.evaluate.markdown import report_markdown
from streamplace.evaluate.runs import Column
from streamplace.evaluate.tables import csv_rows
from streamplace.evaluate.testing import without_arrays

#: The owner of report folders, as their marker names it.
OWNER = "evaluate"


def report_files(report_dir: Path, config: EvaluateConfig, columns: Sequence[Column]) -> list[Path]:
    """The files :func:`write_report` may write: the report, the results and the figures."""
    names = [report_dir / n for n in ("report.md", "results.csv", "results.json")]
    if not config.plots:
        return names
    from streamplace.evaluate.figures import figure_paths

    blocks = [(f, n) for f in config.features for n in config.normalizations]
    return [*names, *figure_paths(report_dir, blocks, columns)]


def write_report(
    report_dir: Path, found: Findings, on_warning: Callable[[str], None]
) -> tuple[list[Path], dict[str, Any]]:
    """Write report.md, results.csv, results.json and the figures of ``found``; returns
    the files written and the comparisons."""
    with outdir.sealing(report_dir, OWNER):  # each file written is provably evaluate's
        return _write_report(report_dir, found, on_warning)


def _write_report(
    report_dir: Path, found: Findings, on_warning: Callable[[str], None]
) -> tuple[list[Path], dict[str, Any]]:
    config, table, records = found.config, found.table, found.records
    comp = comparisons(table, records, config.baselines)
    figures: list[tuple[str, Path]] = []
    sweeps: dict[str, Any] = {}
    removed: list[Path] = []
    if config.plots:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            on_warning("matplotlib is not installed: the report has no figures")
        else:
            from streamplace.evaluate.figures import draw_figures

            figures, sweeps = draw_figures(report_dir, config, table, found.columns, records)
            removed = _remove_stale(report_dir, [p for _, p in figures])
    text = report_markdown(report_dir, found, comp, figures)
    report_md = report_dir / "report.md"
    _write_text(report_md, text)
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows(csv_rows(table))
    results_csv = report_dir / "results.csv"
    _write_text(results_csv, buffer.getvalue())
    doc = {
        "config": asdict(config),
        "runs": [
            {**asdict(r), "log": str(r.log), "environment": r.environment} for r in found.runs
        ],
        "columns": [
            {
                "label": c.label,
                "environment": c.environment,
                "condition": c.condition,
                "train_run": c.train.key,
                "test_runs": [t.key for t in c.tests],
            }
            for c in found.columns
        ],
        "table": table.to_json(),
        "comparisons": comp,
        "records": [without_arrays(r) for r in records],
        "sweep": sweeps,
        "figures": [path.relative_to(report_dir).as_posix() for _, path in figures],
        "work": asdict(found.work),
        "seconds": found.seconds,
        "versions": code_versions(),
        "warnings": list(found.warnings),
    }
    results_json = report_dir / "results.json"
    _write_text(results_json, json.dumps(doc, indent=1, default=str) + "\n")
    files = [report_md, results_csv, results_json, *(p for _, p in figures)]
    outdir.record(report_dir, OWNER, files, removed)
    return files, comp


def _remove_stale(report_dir: Path, drawn: Sequence[Path]) -> list[Path]:
    """Remove the figures of an earlier call with other settings that this one did not
    draw, those evaluate wrote only; returns them."""
    removed = []
    for stale in sorted((report_dir / "figures").glob("*.png")):
        if stale not in drawn and outdir.is_ours(report_dir, OWNER, stale):
            stale.unlink()
            removed.append(stale)
    return removed


def _write_text(path: Path, text: str) -> None:
    with atomic_file(path) as stream:
        stream.write(text.encode("utf-8"))
