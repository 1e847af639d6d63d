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
    out: dict[str, Any] = {"blocks": {}}
    blocks = table.blocks()
    for features, norm in blocks:
        v = {key: block_mean(table, features, norm, key) for key in ("softmax", "softmax@thr")}
        per_frame = {
            name: block_mean(table, features, norm, name) for name in ("softmax", *baselines)
        }
        known = {k: x for k, x in per_frame.items() if x is not None}
        best = max(known, key=lambda k: known[k]) if known else None
        mine = [r for r in records if r["features"] == features and r["normalization"] == norm]
        same = mean(
            [
                r["classifiers"]["softmax"]["accuracy"]
                for r in mine
                if r["test_condition"] == r["train_condition"]
            ]
        )
        other = mean(
            [
                r["classifiers"]["softmax"]["accuracy"]
                for r in mine
                if r["test_condition"] != r["train_condition"]
            ]
        )
        out["blocks"][f"{features}/{norm}"] = {
            "features": features,
            "normalization": norm,
            "softmax": v["softmax"],
            "softmax_thr": v["softmax@thr"],
            "accepted": block_mean(table, features, norm, "softmax/accepted"),
            "rejection_gain": _diff(v["softmax@thr"], v["softmax"]),
            "svm": block_mean(table, features, norm, "svm-poly2"),
            "softmax_minus_svm": _diff(
                v["softmax"], block_mean(table, features, norm, "svm-poly2")
            ),
            "best_per_frame": best,
            "best_per_frame_accuracy": known.get(best) if best else None,
            "filtered": block_mean(table, features, norm, "filtered"),
            "lagged": block_mean(table, features, norm, "lagged"),
            "smoothed": block_mean(table, features, norm, "smoothed"),
            "same_condition": same,
            "other_conditions": other,
        }
    local_vs_zca = {}
    for features in dict.fromkeys(f for f, _ in blocks):
        if (features, "local") in blocks and (features, "zca") in blocks:
            local_vs_zca[features] = {
                key: _diff(
                    block_mean(table, features, "local", key),
                    block_mean(table, features, "zca", key),
                )
                for key in ("softmax", "softmax@thr", "filtered", "smoothed")
            }
    out["local_minus_zca"] = local_vs_zca
    transductive = {}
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
            transductive[norm] = {
                "mean_delta": deltas,
                "largest_cell_delta": worst[0],
                "largest_cell": {"row": worst[1], "column": worst[2]},
            }
    out["transductive_minus_inductive"] = transductive
    return out
