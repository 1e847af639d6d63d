"""The text of ``report.md``: thesis Tables 5.1-5.2 in Markdown and the report around them.

- :func:`block_title`, :func:`short_title`: a block's name (feature mode, normalization);
- :func:`markdown_table`: one block of the table, with the thesis's means (also printed by
  the command);
- :func:`provenance`: what the images are (COLD, the COLD twin, a procedural twin);
- :func:`report_markdown`: the whole report of :class:`~.config.Findings`, section by
  section, the thesis's effects (:mod:`.comparisons`) each with a verdict.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.errors import StreamplaceError
from streamplace.evaluate.cache import code_versions
from streamplace.evaluate.config import Findings
from streamplace.evaluate.runs import Run
from streamplace.evaluate.tables import CLASSIFIER_NAMES, THESIS, Table, pct
from streamplace.logs import LOG_METADATA, read_metadata

NORMALIZATION_TITLES = {
    "local": "local normalization (cf. thesis Table 5.2)",
    "zca": "ZCA whitening (cf. thesis Table 5.1)",
}
FEATURE_TITLES = {
    "train": "DBN features learned from the training run only",
    "all": "TRANSDUCTIVE: DBN features learned from every run of the lab, the test images "
    "unlabelled among them",
}


def block_title(features: str, normalization: str) -> str:
    title = NORMALIZATION_TITLES.get(normalization, normalization)
    return title + (", transductive features" if features == "all" else "")


def short_title(features: str, normalization: str) -> str:
    """The block's name in figure titles: "local normalization", "ZCA whitening", and
    ", transductive" for features learned on every run."""
    title = {"local": "local normalization", "zca": "ZCA whitening"}.get(
        normalization, normalization
    )
    return title + (", transductive" if features == "all" else "")


def _temperature(value: object) -> str:
    return f"{value:.2f}" if isinstance(value, float) else "-"


def _exponent(value: object) -> str:
    return f"{value:.3g}" if isinstance(value, float) else "-"


def _points(value: float | None) -> str:
    return f"{100 * value:+.1f} points" if value is not None else "-"


def _effects(comp: Mapping[str, Any], threshold: float) -> list[str]:
    """The thesis's effects, one bullet each, with a verdict."""
    lines: list[str] = []
    for block in comp["blocks"].values():
        title = block_title(block["features"], block["normalization"])
        lines.append(f"**{title[0].upper() + title[1:]}**")
        lines.append("")
        gain = block["rejection_gain"]
        verdict = "holds" if gain is not None and gain > 0 else "does not hold"
        lines.append(
            f"- Rejection raises accuracy at a small cost in acceptance ({verdict}): softmax "
            f"{pct(block['softmax'])} without threshold, {pct(block['softmax_thr'])} at "
            f"{threshold:g} with {pct(block['accepted'])} of the frames kept "
            + (
                "(thesis Table 5.1, whitened: 71.4% -> 86.2% at 75-85% acceptance)."
                if block["normalization"] == "zca"
                else "(thesis Table 5.2: 81.8% -> 87.4% at 86-90% acceptance)."
            )
        )
        if block["svm"] is not None:
            d = block["softmax_minus_svm"]
            verdict = (
                "holds"
                if d is not None and abs(d) <= 0.05
                else f"does not hold: the {'softmax' if d and d > 0 else 'SVM'} is better"
            )
            lines.append(
                f"- The softmax is within a few points of the SVM ({verdict}): "
                f"{pct(block['softmax'])} vs {pct(block['svm'])} ({_points(d)}; thesis "
                "Table 5.1, whitened: 71.1% vs 71.1%)."
            )
        best = block["best_per_frame"]
        if best is not None:
            top = block["best_per_frame_accuracy"]
            beaten = [
                block[k] is not None and top is not None and block[k] > top
                for k in ("filtered", "smoothed")
            ]
            verdict = "holds" if all(beaten) else "does not hold"
            lines.append(
                f"- The filter and the smoother beat every per-frame classifier without "
                f"dropping a frame ({verdict}): filtered {pct(block['filtered'])}, 1 s lag "
                f"{pct(block['lagged'])}, smoothed {pct(block['smoothed'])}, against the best "
                f"per-frame classifier, {CLASSIFIER_NAMES.get(best, best)}, at {pct(top)}."
            )
        lines.append(
            f"- Softmax by test run: {pct(block['same_condition'])} under the training "
            f"condition, {pct(block['other_conditions'])} under the others."
        )
        lines.append("")
    for features, deltas in comp["local_minus_zca"].items():
        d = deltas["softmax"]
        verdict = "holds" if d is not None and d > 0 else "does not hold"
        mode = " (transductive features)" if features == "all" else ""
        lines.append(
            f"- Local normalization beats whitening{mode} ({verdict}): softmax "
            f"{_points(d)} without threshold, {_points(deltas['softmax@thr'])} at "
            f"{threshold:g}, {_points(deltas['filtered'])} filtered (thesis Tables 5.2 and 5.1: "
            "81.8% vs 71.1%, +10.7 points)."
        )
    for norm, got in comp["transductive_minus_inductive"].items():
        d = got["mean_delta"]
        lines.append(
            f"- Transductive features ({norm}) change the means by {_points(d.get('softmax'))} "
            f"(softmax), {_points(d.get('softmax@thr'))} (at {threshold:g}), "
            f"{_points(d.get('filtered'))} (filtered), {_points(d.get('smoothed'))} "
            f"(smoothed); the largest change of one accuracy cell is "
            f"{_points(got['largest_cell_delta'])} ({got['largest_cell']['row']}, "
            f"{got['largest_cell']['column']})."
        )
    return lines


def markdown_table(table: Table, features: str, normalization: str) -> list[str]:
    """One block of the table in Markdown, with the thesis's means for reference."""
    lines = [
        "| | " + " | ".join(table.columns) + " | mean |",
        "|---|" + "---:|" * (len(table.columns) + 1),
    ]
    for row in table.rows:
        if (row.features, row.normalization) != (features, normalization):
            continue
        label = f"*{row.label}*" if row.kind == "acceptance" else row.label
        cells = [pct(c) for c in row.cells]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {pct(row.mean)} |")
    for row in table.rows:
        if (row.features, row.normalization) == (features, normalization) and (
            row.kind == "acceptance" and row.mean is not None and row.mean == 0.0
        ):
            name = row.label.split(",")[0]
            lines.append("")
            lines.append(
                f"{name}: no frame's largest probability reaches the threshold (its "
                "probabilities are flat: AdaBoost's SAMME scores over several rooms), so the "
                "threshold keeps none and its accuracy there is undefined (-)."
                if row.key.startswith("adaboost")
                else f"{name}: no frame's largest probability reaches the threshold, so the "
                "threshold keeps none and its accuracy there is undefined (-)."
            )
    reference = THESIS.get(normalization, {})
    if reference:
        at = f" {REJECT_THRESHOLD:g} thr."  # the thesis's means are at its threshold
        shown = ", ".join(
            f"{CLASSIFIER_NAMES.get(k.split('@')[0], k)}{at if '@' in k else ''} "
            f"{float(np.mean(v)):.1f}%"
            for k, v in reference.items()
        )
        lines.append("")
        lines.append(f"Thesis means over its 3 labs x 3 conditions: {shown}.")
    return lines


def _runs(record: Mapping[str, Any], stream: str) -> str:
    got = record.get("error_runs", {}).get(stream) or {}
    length, share = got.get("mean_length"), got.get("share_in_long_runs")
    if length is None:
        return "-"
    return f"{length:.1f}, {pct(share)}"


def provenance(runs: Sequence[Run]) -> list[str]:
    """What the images and the paths are: rendered by the COLD twin along real COLD label
    files (real paths, timing and labels), procedural twin labs (all synthetic), or real
    COLD images; one paragraph, from the logs' metadata."""
    kinds: dict[str, set[str]] = {"real-path twin": set(), "procedural twin": set(), "COLD": set()}
    for log in sorted({r.log for r in runs}):
        try:
            meta = dict(read_metadata(log)).get(LOG_METADATA, {})
        except StreamplaceError:
            meta = {}
        twin = "twin" in meta.get("dataset", "").lower()
        for run in (r for r in runs if r.log == log):
            procedural = re.fullmatch(r"twin\d+", run.lab) is not None
            kind = "procedural twin" if procedural else "real-path twin" if twin else "COLD"
            kinds[kind].add(run.environment)
    said = []
    if kinds["real-path twin"]:
        said.append(
            f"The images of {', '.join(sorted(kinds['real-path twin']))} are rendered by the "
            "COLD twin; their paths, timing and labels are those of the real COLD label files."
        )
    if kinds["procedural twin"]:
        said.append(
            f"{', '.join(sorted(kinds['procedural twin']))}: procedural twin lab(s); the "
            "building, the paths and the images are all synthetic."
        )
    if kinds["COLD"]:
        said.append(f"{', '.join(sorted(kinds['COLD']))}: real COLD images.")
    return [" ".join(said), ""] if said else []


def report_markdown(
    report_dir: Path,
    found: Findings,
    comp: Mapping[str, Any],
    figures: Sequence[tuple[str, Path]],
) -> str:
    """The text of ``report.md``: the protocol and its settings, the runs, one table per
    block, the thesis's effects, the figures (paths relative to ``report_dir``), every test
    run, how the report was made, and the warnings."""
    config, table = found.config, found.table
    lines = [*_protocol(found), *_runs_table(found.runs)]
    for features, norm in table.blocks():
        lines += [
            f"## {block_title(features, norm)[0].upper()}{block_title(features, norm)[1:]}",
            "",
        ]
        if features == "all":
            lines += [f"*{FEATURE_TITLES['all']}.*", ""]
        lines += markdown_table(table, features, norm)
        lines.append("")
    lines += ["## The thesis's effects", "", *_effects(comp, config.threshold), ""]
    if figures:
        lines += ["## Figures", ""]
        for caption, path in figures:
            rel = path.relative_to(report_dir).as_posix()
            lines += [f"**{caption}**", "", f"![{caption}]({rel})", ""]
    lines += [*_per_test_run(found), *_how_made(found)]
    if found.warnings:
        lines += ["", "## Warnings", ""] + [f"- {w}" for w in found.warnings]
    return "\n".join(lines) + "\n"


def _protocol(found: Findings) -> list[str]:
    """The title, the protocol and its settings."""
    config, runs = found.config, found.runs
    return [
        "# Semantic place recognition: the thesis's protocol",
        "",
        f"Hasasneh (2012) §5.2, after Ullah et al. (2008): per lab and per training "
        f"condition, a model is trained on that condition's first run and tested on every "
        f"other run of the lab, under every condition. {len(runs)} runs, "
        f"{len({r.environment for r in runs})} lab(s), {len(found.columns)} column(s).",
        "",
        *provenance(runs),
        f"- DBN 768-{'-'.join(map(str, config.layers))}, "
        f"{'+'.join(map(str, config.epochs))} epochs, seed {config.seed}; "
        + (
            "softmax on the frozen codes (the thesis's head)"
            if config.fine_tune is None
            else "softmax on the codes, then the whole stack fine-tuned (§2.4.6) on frames "
            f"varied by {', '.join(config.augment.parts) or 'nothing'}; the thesis row is the "
            "frozen-code softmax of the same pretraining"
        )
        + "; baselines: "
        + (", ".join(CLASSIFIER_NAMES.get(b, b) for b in config.baselines) or "none")
        + ".",
        f"- Rejection below a largest posterior of {config.threshold:g} (§5.5). Bayes filter "
        f"(eq. 2.7) with the transitions, temperature and prior exponent calibrated by "
        f"`train`; fixed lag "
        f"{config.lag:g} s; forward-backward smoothing per drive.",
        "- Features: " + "; ".join(FEATURE_TITLES[f] for f in config.features) + ".",
        "- A cell is the mean over the column's test runs; *accepted* rows are the share of "
        "frames kept at the threshold; filter rows keep every frame.",
        "",
    ]


def _runs_table(runs: Sequence[Run]) -> list[str]:
    lines = [
        "## Runs",
        "",
        "| lab | run | condition | frames | log |",
        "|---|---|---|---:|---|",
    ]
    for run in runs:
        lines.append(
            f"| {run.environment} | {run.key} | {run.condition} | {run.frames} | `{run.log.name}` |"
        )
    lines.append("")
    return lines


def _per_test_run(found: Findings) -> list[str]:
    """One row per test record, and what its columns mean."""
    lines = [
        "## Per test run",
        "",
        "| features | norm. | column | test run | frames | softmax | "
        f"{found.config.threshold:g} thr. | accepted | filtered | lag | smoothed | T | b | "
        "error runs, per frame | error runs, filtered |",
        "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in found.records:
        soft = r["classifiers"]["softmax"]
        mode = "transductive" if r["features"] == "all" else "train"
        lines.append(
            f"| {mode} | {r['normalization']} | {r['column']} | {r['test_run']} | "
            f"{r['labelled']} | {pct(soft['accuracy'])} | {pct(soft['accuracy_accepted'])} | "
            f"{pct(soft['accepted'])} | {pct(r['streams'].get('filtered'))} | "
            f"{pct(r['streams'].get('lagged'))} | {pct(r['streams'].get('smoothed'))} | "
            f"{_temperature(r.get('temperature'))} | {_exponent(r.get('prior_exponent'))} | "
            f"{_runs(r, 'per_frame')} | {_runs(r, 'filtered')} |"
        )
    lines += [
        "",
        "*Error runs*: the mean length in frames of the runs of consecutive wrong frames, and "
        "the share of the errors in runs of 5 frames or more (a filter that counts frames as "
        "independent evidence is misled by those).",
        "",
        "*T* and *b* are the likelihood temperature and prior exponent (the filter's "
        "likelihood is p(r | I)^(1/T) / p(r)^b) that `train` calibrated for the model's "
        "filter (`streamplace/classifier/calibrate.py`).",
        *_ceiling(found),
    ]
    return lines


def _ceiling(found: Findings) -> list[str]:
    """How far the causal filter is from its best, per test run: per frame, the filter
    (localized or over rooms), the hindsight HMM and the map's ceiling (:mod:`.hindsight`)."""
    rows = [r for r in found.records if r.get("hindsight")]
    if not rows:
        return []
    lines = [
        "",
        "### How far the filter is from its best",
        "",
        "| features | norm. | column | test run | per frame | filtered | filter | hindsight HMM | "
        "its T, b, stay | map ceiling |",
        "|---|---|---|---|---:|---:|---|---:|---|---:|",
    ]
    for r in rows:
        best = r["hindsight"]
        mode = "transductive" if r["features"] == "all" else "train"
        ceiling = r.get("map_ceiling")  # None: no map; absent: recorded before maps
        lines.append(
            f"| {mode} | {r['normalization']} | {r['column']} | {r['test_run']} | "
            f"{pct(r['streams'].get('per_frame'))} | {pct(r['streams'].get('filtered'))} | "
            f"{'localized' if r.get('localized') else 'rooms'} | "
            f"{pct(best['accuracy'])} | {best['temperature']:g}, {best['prior_exponent']:g}, "
            f"{best['stay']:g} | {'—' if not ceiling else pct(ceiling['accuracy'])} |"
        )
    lines += [
        "",
        "*Hindsight HMM*: a plain HMM filter (a uniform stay, no time gaps or odometry) whose "
        "T, b and stay probability are chosen on a grid with the test run's own labels "
        "(`streamplace/evaluate/hindsight.py`): the ceiling of that plain family on the run, "
        "not a method. The default filter, with learned transitions and its observation model, "
        "can pass it; a *localized* one (Monte Carlo localization on the training map) is not "
        "of that family. *Map ceiling*: the room of the training map's nearest pose at the "
        "test run's own map poses (read for this column only): what reading the room off the "
        "map gives where the position is known exactly, the localized filter's ceiling; below "
        "100% the map lacks places the run went.",
    ]
    return lines


def _how_made(found: Findings) -> list[str]:
    """What was trained and reused, the time it took, the cache and the code."""
    work = found.work
    made: dict[str, float] = {
        r["model_sha256"]: float(r["model_seconds"])
        for r in found.records
        if r.get("model_source") == "cache" and r.get("model_seconds") is not None
    }
    earlier = (
        f" (the {len(made)} reused model(s) had taken {sum(made.values()):.0f} s to train)"
        if made
        else ""
    )
    ran = (
        f"{found.where}, one torch thread a unit"
        if found.where
        else f"with {found.config.jobs} job(s) of one torch thread each"
    )
    return [
        "",
        "## How this report was made",
        "",
        f"- {work.describe()}{earlier}.",
        f"- This call: training took {work.training_seconds:.0f} s and testing "
        f"{work.testing_seconds:.0f} s of worker time, {found.seconds:.0f} s of wall time "
        f"until the report, {ran}.",
        "- Intermediate results are cached by content hash in `cache/` (models, shared DBNs, "
        "per-test-run figures): a rerun reuses them.",
        f"- Code: {', '.join(f'{k} {v}' for k, v in code_versions().items())}.",
    ]
