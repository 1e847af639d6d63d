"""The thesis's effects, measured on an evaluation's table (Hasasneh 2012 §5.4-5.5, Tables
5.1-5.2): per block, the rejection's gain and cost, the softmax against the SVM, the filter
against the best per-frame classifier, and the same against the other test conditions;
across blocks, local normalization against whitening and transductive against inductive
features. :func:`comparisons` gives them as JSON values (``results.json``'s
``comparisons``); :mod:`.markdown` states them with a verdict.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from streamplace.evaluate.tables import Table, mean


def block_mean(table: Table, features: str, normalization: str, key: str) -> float | None:
    """The mean of the row ``key`` of a block, None when the block has no such row."""
    row = table.row(features, normalization, key)
    return row.mean if row is not None else None


def _diff(a: float | None, b: float | None) -> float | None:
    return a - b if a is not None and b is not None else None


def comparisons(
    table: Table, records: Sequence[Mapping[str, Any]], baselines: Sequence[str]
) -> dict[str, Any]:
    """The thesis's effects (§5.4-5.5, Tables 5.1-5.2), measured on the table's means:
    per block, the rejection's gain and cost, softmax against SVM, the filter against the
    best per-frame classifier, same against other test conditions; across blocks, local
    normalization against whitening and transductive against inductive features."""
    blocks = table.blocks()
    return {
        "blocks": {
            f"{features}/{norm}": _block_effects(table, records, baselines, features, norm)
            for features, norm in blocks
        },
        "local_minus_zca": _local_minus_zca(table, blocks),
        "transductive_minus_inductive": _transductive_minus_inductive(table, blocks),
    }


def _block_effects(
    table: Table,
    records: Sequence[Mapping[str, Any]],
    baselines: Sequence[str],
    features: str,
    norm: str,
) -> dict[str, Any]:
    """One block's effects: the softmax without and with the rejection (thesis §5.5), its
    acceptance, the SVM of Table 5.1, the best per-frame classifier, the filtered, lagged
    and smoothed streams, and the softmax's accuracy on test runs of the training run's
    condition against the others (COLD's illumination conditions)."""
    v = {key: block_mean(table, features, norm, key) for key in ("softmax", "softmax@thr")}
    per_frame = {name: block_mean(table, features, norm, name) for name in ("softmax", *baselines)}
    known = {k: x for k, x in per_frame.items() if x is not None}
    best = max(known, key=lambda k: known[k]) if known else None
    mine = [r for r in records if r["features"] == features and r["normalization"] == norm]
    return {
        "features": features,
        "normalization": norm,
        "softmax": v["softmax"],
        "softmax_thr": v["softmax@thr"],
        "accepted": block_mean(table, features, norm, "softmax/accepted"),
        "rejection_gain": _diff(v["softmax@thr"], v["softmax"]),
        "svm": block_mean(table, features, norm, "svm-poly2"),
        "softmax_minus_svm": _diff(v["softmax"], block_mean(table, features, norm, "svm-poly2")),
        "best_per_frame": best,
        "best_per_frame_accuracy": known.get(best) if best else None,
        "filtered": block_mean(table, features, norm, "filtered"),
        "lagged": block_mean(table, features, norm, "lagged"),
        "smoothed": block_mean(table, features, norm, "smoothed"),
        "same_condition": _softmax_accuracy(mine, same=True),
        "other_conditions": _softmax_accuracy(mine, same=False),
    }


def _softmax_accuracy(records: Sequence[Mapping[str, Any]], *, same: bool) -> float | None:
    """The mean softmax accuracy of the test records under the training condition
    (``same``), or under another."""
    return mean(
        [
            r["classifiers"]["softmax"]["accuracy"]
            for r in records
            if (r["test_condition"] == r["train_condition"]) == same
        ]
    )


def _local_minus_zca(
    table: Table, blocks: Sequence[tuple[str, str]]
) -> dict[str, dict[str, float | None]]:
    """Per feature mode with both normalizations, local normalization's means minus ZCA
    whitening's (thesis Table 5.2 against Table 5.1)."""
    out = {}
    for features in dict.fromkeys(f for f, _ in blocks):
        if (features, "local") in blocks and (features, "zca") in blocks:
            out[features] = {
                key: _diff(
                    block_mean(table, features, "local", key),
                    block_mean(table, features, "zca", key),
                )
                for key in ("softmax", "softmax@thr", "filtered", "smoothed")
            }
    return out


def _transductive_minus_inductive(
    table: Table, blocks: Sequence[tuple[str, str]]
) -> dict[str, dict[str, Any]]:
    """Per normalization with both feature modes, each row's mean with DBN features from
    every run of the lab minus with the training run's only, and the accuracy cell that
    moves most."""
    out = {}
    for norm in dict.fromkeys(n for _, n in blocks):
        if ("train", norm) in blocks and ("all", norm) in blocks:
            deltas = {}
            worst: tuple[float, str, str] = (0.0, "", "")
            for row in table.rows:
                if row.features != "train" or row.normalization != norm:
                    continue
                other_row = table.row("all", norm, row.key)
                assert other_row is not None
                deltas[row.key] = _diff(other_row.mean, row.mean)
                if row.kind != "accuracy":
                    continue
                for a, b, column in zip(other_row.cells, row.cells, table.columns, strict=True):
                    if a is not None and b is not None and abs(a - b) > abs(worst[0]):
                        worst = (a - b, row.label, column)
            out[norm] = {
                "mean_delta": deltas,
                "largest_cell_delta": worst[0],
                "largest_cell": {"row": worst[1], "column": worst[2]},
            }
    return out
