"""The figures of an evaluation in the layout of thesis Tables 5.1-5.2: labs x training
conditions as columns, one row per classifier and decision stream, one block of rows per
normalization (local: Table 5.2, ZCA whitening: Table 5.1) and feature mode.

A cell is the mean, over the column's test runs, of a per-run figure (thesis §5.2.2: "the
average classification rate over the corresponding testing sequences"); the last column is
the mean of the cells. Accuracy without threshold counts every labelled frame; with the
threshold, the accepted frames only; "accepted" is the share of frames kept (§5.5).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

#: What the baselines are called in the tables (their keys in
#: :data:`streamplace.classifier.baselines.BASELINES`).
CLASSIFIER_NAMES = {
    "softmax": "softmax",
    "thesis": "thesis (frozen codes + softmax)",
    "pixels-1nn": "1-NN L1 on pixels",
    "pixels-logreg": "log. regression on pixels",
    "svm-poly2": "SVM poly-2",
    "knn-l1": "kNN-L1",
    "bagging": "bagging",
    "adaboost": "AdaBoost",
}

#: Thesis Table 5.2 (local normalization) and 5.1 (whitened), the DBN rows, Saarbruecken,
#: Freiburg, Ljubljana x cloudy, night, sunny: the reference the report compares with.
THESIS = {
    "local": {
        "softmax": (80.41, 81.29, 83.66, 81.65, 80.08, 79.64, 83.14, 82.38, 83.87),
        "softmax@thr": (86.00, 88.35, 87.36, 88.15, 85.00, 87.98, 85.95, 90.63, 86.86),
    },
    "zca": {
        "softmax": (70.21, 70.80, 70.59, 70.43, 70.26, 67.89, 72.64, 72.70, 74.69),
        "svm-poly2": (69.92, 71.21, 70.70, 70.88, 70.46, 67.40, 72.20, 72.57, 74.93),
        "softmax@thr": (84.73, 87.44, 87.32, 85.85, 83.49, 86.96, 84.99, 89.64, 85.26),
    },
}

Kind = Literal["accuracy", "acceptance"]
Record = Mapping[str, Any]


@dataclass(frozen=True)
class RowSpec:
    """One row: its key in results.json, its label, and how a test record gives its value."""

    key: str
    label: str
    kind: Kind
    value: Callable[[Record], float | None]


@dataclass(frozen=True)
class TableRow:
    features: str  #: "train" (features learned from the training run) or "all" (transductive)
    normalization: str  #: "local" or "zca"
    key: str  #: e.g. "softmax", "softmax@thr", "softmax/accepted", "filtered", "svm-poly2"
    label: str  #: e.g. "softmax, 0.55 thr."
    kind: Kind
    cells: tuple[float | None, ...]  #: one per column, a fraction in [0, 1]
    mean: float | None  #: the mean of the cells


@dataclass(frozen=True)
class Table:
    columns: tuple[str, ...]  #: "<environment> <training condition>"
    rows: tuple[TableRow, ...]

    def row(self, features: str, normalization: str, key: str) -> TableRow | None:
        for row in self.rows:
            if (row.features, row.normalization, row.key) == (features, normalization, key):
                return row
        return None

    def blocks(self) -> list[tuple[str, str]]:
        """The (features, normalization) blocks, in order."""
        return list(dict.fromkeys((r.features, r.normalization) for r in self.rows))

    def to_json(self) -> dict[str, object]:
        return {
            "columns": list(self.columns),
            "rows": [
                {
                    "features": r.features,
                    "normalization": r.normalization,
                    "key": r.key,
                    "label": r.label,
                    "kind": r.kind,
                    "cells": list(r.cells),
                    "mean": r.mean,
                }
                for r in self.rows
            ],
        }


def _classifier(name: str, field: str) -> Callable[[Record], float | None]:
    def value(record: Record) -> float | None:
        got = record["classifiers"].get(name, {}).get(field)
        return float(got) if got is not None else None

    return value


def _stream(name: str) -> Callable[[Record], float | None]:
    def value(record: Record) -> float | None:
        got = record["streams"].get(name)
        return float(got) if got is not None else None

    return value


def row_specs(baselines: Sequence[str], threshold: float, lag: float) -> list[RowSpec]:
    """The rows of one block: the model's softmax without and with the rejection, the
    filter's streams, then the thesis's frozen-code softmax and each baseline without and
    with the rejection."""
    thr = f"{threshold:g} thr."
    specs = [
        RowSpec("softmax", "softmax, no thr.", "accuracy", _classifier("softmax", "accuracy")),
        RowSpec(
            "softmax@thr",
            f"softmax, {thr}",
            "accuracy",
            _classifier("softmax", "accuracy_accepted"),
        ),
        RowSpec(
            "softmax/accepted",
            "softmax, accepted",
            "acceptance",
            _classifier("softmax", "accepted"),
        ),
        RowSpec("filtered", "filtered", "accuracy", _stream("filtered")),
        RowSpec("lagged", f"{lag:g} s lag", "accuracy", _stream("lagged")),
        RowSpec("smoothed", "smoothed", "accuracy", _stream("smoothed")),
    ]
    for name in ("thesis", *baselines):
        shown = CLASSIFIER_NAMES.get(name, name)
        specs += [
            RowSpec(name, f"{shown}, no thr.", "accuracy", _classifier(name, "accuracy")),
            RowSpec(
                f"{name}@thr", f"{shown}, {thr}", "accuracy", _classifier(name, "accuracy_accepted")
            ),
            RowSpec(
                f"{name}/accepted",
                f"{shown}, accepted",
                "acceptance",
                _classifier(name, "accepted"),
            ),
        ]
    return specs


def mean(values: Sequence[float | None]) -> float | None:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def build_table(
    records: Sequence[Record],
    columns: Sequence[str],
    blocks: Sequence[tuple[str, str]],
    specs: Sequence[RowSpec],
) -> Table:
    """The table of ``records`` (one per test run and column and block): for each block
    (features, normalization) and row, the mean over each column's test runs."""
    rows: list[TableRow] = []
    for features, normalization in blocks:
        mine = [
            r for r in records if r["features"] == features and r["normalization"] == normalization
        ]
        for spec in specs:
            cells = tuple(
                mean([spec.value(r) for r in mine if r["column"] == column]) for column in columns
            )
            rows.append(
                TableRow(
                    features, normalization, spec.key, spec.label, spec.kind, cells, mean(cells)
                )
            )
    return Table(tuple(columns), tuple(rows))


def pct(value: float | None) -> str:
    return f"{100 * value:.1f}%" if value is not None else "-"


def csv_rows(table: Table) -> list[list[str]]:
    """The table in long form: one line per block, row and column (fractions, 6 digits)."""
    out = [["features", "normalization", "row", "label", "column", "value"]]
    for row in table.rows:
        for column, cell in [*zip(table.columns, row.cells, strict=True), ("mean", row.mean)]:
            value = "" if cell is None else f"{cell:.6f}"
            out.append([row.features, row.normalization, row.key, row.label, column, value])
    return out


def sweep(
    records: Sequence[Record],
    columns: Sequence[str],
    classifier: str,
    thresholds: Sequence[float],
) -> list[tuple[float, float, float]]:
    """Accuracy against acceptance as the threshold sweeps (thesis §5.5): per threshold,
    (threshold, acceptance, accuracy of the accepted frames), each averaged like a table
    cell (over each column's test runs, then over the columns). Thresholds at which no
    frame is kept are left out."""
    conf = []
    for r in records:
        got = r["sweep"].get(classifier)
        if got is not None:
            conf.append(
                (
                    r["column"],
                    np.asarray(got["confidence"], dtype=np.float64),
                    np.asarray(got["correct"], dtype=bool),
                )
            )
    out: list[tuple[float, float, float]] = []
    for th in thresholds:
        kept_cols: list[float | None] = []
        acc_cols: list[float | None] = []
        for column in columns:
            kept: list[float | None] = []
            acc: list[float | None] = []
            for col, c, ok in conf:
                if col != column or c.size == 0:
                    continue
                keep = c >= th
                kept.append(float(keep.mean()))
                acc.append(float(ok[keep].mean()) if keep.any() else None)
            kept_cols.append(mean(kept))
            acc_cols.append(mean(acc))
        k, a = mean(kept_cols), mean(acc_cols)
        if k is not None and a is not None and k > 0:
            out.append((float(th), k, a))
    return out
