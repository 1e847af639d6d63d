"""The report's figures: which are drawn, from which records, under which names
(``figures/*.png``); :mod:`.plots` draws each one.

- ``accuracy-vs-acceptance.png``: every classifier's accuracy against acceptance as the
  rejection threshold sweeps (thesis §5.5), one panel per block;
- ``confusion-<features>-<normalization>-<lab>-<condition>.png``: per column, the summed
  confusion of its test runs, per frame and filtered;
- ``timeline.png``: one test run frame by frame (thesis Fig. 5.8).

:func:`figure_paths` names them before any work (so that the report folder's files can be
checked first); :func:`draw_figures` draws them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from streamplace.evaluate.comparisons import block_mean
from streamplace.evaluate.config import EvaluateConfig
from streamplace.evaluate.markdown import block_title, short_title
from streamplace.evaluate.runs import Column
from streamplace.evaluate.tables import CLASSIFIER_NAMES, Table, sweep


def _timeline_record(
    records: Sequence[Mapping[str, Any]], blocks: Sequence[tuple[str, str]], chosen: str | None
) -> Mapping[str, Any] | None:
    """The test run drawn as Fig. 5.8: ``chosen`` in the first block and column that tests
    it, else the first column's first test run under another condition."""
    first = [r for r in records if (r["features"], r["normalization"]) == tuple(blocks[0])]
    if chosen is not None:
        for r in first:
            if r["test_run"] == chosen:
                return r
        return None
    if not first:
        return None
    column = first[0]["column"]
    mine = [r for r in first if r["column"] == column]
    other = [r for r in mine if r["test_condition"] != r["train_condition"]]
    return (other or mine)[0]


def _slug(*parts: str) -> str:
    text = "-".join(parts)
    return "".join(c if c.isalnum() or c in "-_." else "-" for c in text)


def sweep_path(report_dir: Path) -> Path:
    return report_dir / "figures" / "accuracy-vs-acceptance.png"


def confusion_path(report_dir: Path, features: str, norm: str, column: Column) -> Path:
    slug = _slug(features, norm, column.environment, column.condition)
    return report_dir / "figures" / f"confusion-{slug}.png"


def timeline_path(report_dir: Path) -> Path:
    return report_dir / "figures" / "timeline.png"


def figure_paths(
    report_dir: Path, blocks: Sequence[tuple[str, str]], columns: Sequence[Column]
) -> list[Path]:
    """Every figure :func:`draw_figures` may draw for these blocks and columns."""
    return [
        sweep_path(report_dir),
        *(confusion_path(report_dir, f, n, c) for f, n in blocks for c in columns),
        timeline_path(report_dir),
    ]


def draw_figures(
    report_dir: Path,
    config: EvaluateConfig,
    table: Table,
    columns: Sequence[Column],
    records: Sequence[Mapping[str, Any]],
) -> tuple[list[tuple[str, Path]], dict[str, Any]]:
    """Draw the PNGs; returns (caption, path) per figure and the sweep's points."""
    (report_dir / "figures").mkdir(exist_ok=True)
    blocks = table.blocks()
    sweep_figure, sweeps = _draw_sweep(report_dir, config, table, columns, records)
    figures = [sweep_figure]
    for features, norm in blocks:
        for column in columns:
            mine = [
                r
                for r in records
                if (r["features"], r["normalization"], r["column"])
                == (features, norm, column.label)
            ]
            if mine:
                figures.append(_draw_confusion(report_dir, features, norm, column, mine))
    chosen = _timeline_record(records, blocks, config.timeline)
    if chosen is not None:
        figures.append(_draw_timeline(report_dir, config, chosen))
    return figures, sweeps


def _sweep_grid(threshold: float) -> list[float]:
    """The sweep's thresholds: steps of 0.01, then ever closer to 1 (the softmax is
    confident, and its curve only reaches low acceptance at thresholds like 0.9999), and
    the evaluation's own."""
    close = {1.0 - 10.0 ** (-k / 4) for k in range(9, 49)}
    return sorted({round(float(x), 2) for x in np.linspace(0.0, 1.0, 101)} | close | {threshold})


def _draw_sweep(
    report_dir: Path,
    config: EvaluateConfig,
    table: Table,
    columns: Sequence[Column],
    records: Sequence[Mapping[str, Any]],
) -> tuple[tuple[str, Path], dict[str, Any]]:
    """The accuracy-against-acceptance figure (thesis §5.5), one panel per block with each
    classifier's curve and the filtered, lagged and smoothed streams' points; returns its
    (caption, path) and the curves' points per block."""
    from streamplace.evaluate import plots

    labels = [c.label for c in columns]
    grid = _sweep_grid(config.threshold)
    names = {
        "softmax": "softmax" if config.fine_tune is None else "fine-tuned softmax",
        "thesis": CLASSIFIER_NAMES["thesis"],
        **{b: CLASSIFIER_NAMES.get(b, b) for b in config.baselines},
    }
    panels = []
    streams = []
    sweeps: dict[str, Any] = {}
    for features, norm in table.blocks():
        mine = [r for r in records if (r["features"], r["normalization"]) == (features, norm)]
        curves = {name: sweep(mine, labels, name, grid) for name in names}
        sweeps[f"{features}/{norm}"] = {k: [list(p) for p in v] for k, v in curves.items()}
        panels.append((block_title(features, norm), curves))
        streams.append(
            {
                "filtered": block_mean(table, features, norm, "filtered"),
                f"{config.lag:g} s lag": block_mean(table, features, norm, "lagged"),
                "smoothed": block_mean(table, features, norm, "smoothed"),
            }
        )
    path = sweep_path(report_dir)
    plots.plot_sweep(path, panels, names, config.threshold, streams)
    return ("Accuracy against acceptance as the threshold sweeps", path), sweeps


def _draw_confusion(
    report_dir: Path,
    features: str,
    norm: str,
    column: Column,
    records: Sequence[Mapping[str, Any]],
) -> tuple[str, Path]:
    """The summed confusion of a column's test ``records`` in one block, per frame and
    filtered; returns its (caption, path)."""
    from streamplace.evaluate import plots

    rooms = records[0]["rooms"]
    matrices = [
        (
            title,
            np.sum([np.array(r["confusion"][stream], dtype=np.int64) for r in records], axis=0),
        )
        for title, stream in (("softmax, no thr.", "per_frame"), ("filtered", "filtered"))
    ]
    path = confusion_path(report_dir, features, norm, column)
    title = (
        f"Trained on {column.train.key} ({short_title(features, norm)}),\n"
        f"tested on the {len(records)} other run(s)"
    )
    plots.plot_confusion(path, title, rooms, matrices)
    return f"Confusion, {column.label}, {block_title(features, norm)}", path


def _draw_timeline(
    report_dir: Path, config: EvaluateConfig, chosen: Mapping[str, Any]
) -> tuple[str, Path]:
    """The test run ``chosen`` frame by frame (thesis Fig. 5.8); returns its (caption,
    path)."""
    from streamplace.evaluate import plots

    path = timeline_path(report_dir)
    title = (
        f"{chosen['test_run']} ({chosen['test_condition']}), model trained on "
        f"{chosen['train_run']} ({short_title(chosen['features'], chosen['normalization'])})"
    )
    plots.plot_timeline(
        path, title, chosen["rooms"], chosen["timeline"], config.threshold, config.lag
    )
    return f"Timeline (cf. thesis Fig. 5.8) of {chosen['test_run']}", path
