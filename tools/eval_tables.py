"""The thesis's Tables 5.1-5.2 on MCAP logs: per-frame accuracy across runs and conditions.

Protocol (Hasasneh 2012 §5.2.2 and §5.5, after Ullah et al. 2008): within one lab (and one
lab part, as COLD's parts have different rooms), train on one run of one illumination
condition, then classify every frame of every *other* run of that lab part, under all
conditions. A cell is the mean over those test runs of the per-frame accuracy. Rows, for
the softmax and each baseline on the same DBN codes:

- ``<classifier>``: accuracy of the arg-max decision on all frames ("No thr.");
- ``<classifier> 0.55 thr.``: accuracy on the frames whose largest posterior is >= 0.55;
- ``<classifier> accepted``: the share of frames so kept (the acceptance rate).

One table per normalization (local normalization: Table 5.2; ZCA whitening: Table 5.1).
The training run of a condition is its lowest-numbered sequence (e.g. ``seq1_cloudy1``).

``--features all`` (the default) follows the thesis: the DBN is trained once, without
labels, on the images of every given run (§4.4 trained it on 137,069 COLD tiny images),
and only the classifiers see labels, those of the training run. ``--features train``
trains the DBN on the training run alone, so nothing of the test runs is seen at all.

    python tools/eval_tables.py LOGS_OR_FOLDERS... [--epochs 300,100] [--json out.json]
"""

from __future__ import annotations

import json
import sys
import time
from collections import defaultdict
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import click
import numpy as np

from streamplace.classifier.baselines import BASELINES, BaselineConfig, fit_baseline
from streamplace.classifier.dbn import DBNConfig, parse_sizes, train_dbn
from streamplace.classifier.features import NORMALIZATIONS
from streamplace.classifier.model import fit_head, fit_place_model
from streamplace.classifier.scoring import REJECT_THRESHOLD, score_frames
from streamplace.classifier.trainingset import expand_logs, read_training_set
from streamplace.cli.process import setup_torch
from streamplace.cold import SEQUENCE_RE
from streamplace.errors import StreamplaceError
from streamplace.logs import SEQUENCE_METADATA, read_metadata


@dataclass
class Run:
    """The labelled frames of one sequence (one robot run)."""

    key: str  #: "<lab>/<sequence>"
    lab: str
    part: str
    condition: str
    number: int
    index: int  #: K of <cond>K
    pixels: np.ndarray
    rooms: list[str]

    @property
    def environment(self) -> str:
        return f"{self.lab}-{self.part}" if self.part else self.lab

    @property
    def order(self) -> tuple[int, int]:
        return (self.number, self.index)


@dataclass(frozen=True)
class Score:
    """One classifier on one test run."""

    normalization: str
    environment: str
    train_run: str
    train_condition: str
    classifier: str
    test_run: str
    test_condition: str
    frames: int
    accuracy: float  #: arg-max decision on all frames
    accuracy_accepted: float  #: on the frames kept by the rejection (nan if none)
    accepted: float  #: share of frames kept


def _parts(paths: list[Path]) -> dict[str, str]:
    """The lab part of each sequence key, from the logs' metadata."""
    parts: dict[str, str] = {}
    for path in paths:
        for name, doc in read_metadata(path):
            if name == SEQUENCE_METADATA:
                parts[f"{doc.get('lab', '')}/{doc.get('sequence', '')}"] = doc.get("part", "")
    return parts


def load_runs(paths: list[Path], every: int) -> list[Run]:
    logs = expand_logs(paths)
    parts = _parts(logs)
    grouped: dict[str, tuple[list[np.ndarray], list[str]]] = defaultdict(lambda: ([], []))
    for log in logs:
        data = read_training_set([log], progress=True)
        for i in range(0, len(data.rooms), every):
            rows, rooms = grouped[data.sequences[i]]
            rows.append(data.pixels[i])
            rooms.append(data.rooms[i])
    runs = []
    for key, (rows, rooms) in grouped.items():
        lab, _, name = key.partition("/")
        m = SEQUENCE_RE.match(name)
        if m is None:
            click.echo(f"skipping {key}: not a COLD sequence name seq<N>_<cond><K>", err=True)
            continue
        runs.append(
            Run(
                key,
                lab,
                parts.get(key, ""),
                m["cond"],
                int(m["num"]),
                int(m["k"]),
                np.stack(rows),
                rooms,
            )
        )
    return sorted(runs, key=lambda r: (r.environment, r.order, r.condition))


def evaluate(
    runs: list[Run],
    base: DBNConfig,
    normalizations: list[str],
    classifiers: list[str],
    threshold: float,
    baseline_config: BaselineConfig,
    features: str,
) -> list[Score]:
    scores: list[Score] = []
    shared = {}
    if features == "all":
        everything = np.concatenate([r.pixels for r in runs])
        for normalization in normalizations:
            started = time.perf_counter()
            config = replace(base, normalization=normalization)  # type: ignore[arg-type]
            shared[normalization], _ = train_dbn(everything, config, progress=True)
            click.echo(
                f"DBN ({normalization}) on all {len(everything)} frames: "
                f"{time.perf_counter() - started:.0f} s",
                err=True,
            )
    environments = sorted({r.environment for r in runs})
    for env in environments:
        env_runs = [r for r in runs if r.environment == env]
        for condition in sorted({r.condition for r in env_runs}):
            train = min((r for r in env_runs if r.condition == condition), key=lambda r: r.order)
            tests = [r for r in env_runs if r is not train]
            if not tests:
                click.echo(f"{env}: only {train.key}; nothing to test on", err=True)
                continue
            for normalization in normalizations:
                config = replace(base, normalization=normalization)  # type: ignore[arg-type]
                started = time.perf_counter()
                if features == "all":
                    model = fit_head(shared[normalization], train.pixels, train.rooms)
                else:
                    model, _ = fit_place_model(train.pixels, train.rooms, config, progress=True)
                index = {label: i for i, label in enumerate(model.labels)}
                y_train = np.array([index[r] for r in train.rooms])
                codes_train = model.codes(train.pixels)
                fitted = {
                    name: fit_baseline(
                        name, codes_train, y_train, len(model.labels), baseline_config
                    )
                    for name in classifiers
                    if name != "softmax"
                }
                for test in tests:
                    truth = np.array([index.get(r, -1) for r in test.rooms])
                    codes = model.codes(test.pixels)
                    for name in classifiers:
                        if name == "softmax":
                            posterior = model.posterior_of_codes(codes)
                        else:
                            posterior = fitted[name].posterior(codes)
                        acc, kept, acc_kept = score_frames(posterior, truth, threshold)
                        scores.append(
                            Score(
                                normalization,
                                env,
                                train.key,
                                condition,
                                name,
                                test.key,
                                test.condition,
                                len(truth),
                                acc,
                                acc_kept,
                                kept,
                            )
                        )
                click.echo(
                    f"{env} train {train.key} ({normalization}): {len(train.rooms)} frames, "
                    f"{len(tests)} test runs, {time.perf_counter() - started:.0f} s",
                    err=True,
                )
    return scores


def _path(run: str) -> str:
    """``lab/seq3_night1`` -> ``lab/seq3``: runs of one sequence number share a path."""
    return run.split("_", 1)[0]


def _pct(values: list[float]) -> str:
    finite = [v for v in values if v == v]
    return f"{100 * float(np.mean(finite)):.2f}%" if finite else "-"


def format_tables(scores: list[Score], classifiers: list[str], threshold: float) -> str:
    lines: list[str] = []
    for normalization in dict.fromkeys(s.normalization for s in scores):
        mine = [s for s in scores if s.normalization == normalization]
        columns = list(dict.fromkeys((s.environment, s.train_condition) for s in mine))
        title = (
            "local normalization (cf. Table 5.2)"
            if normalization == "local"
            else ("ZCA whitening (cf. Table 5.1)")
        )
        lines += [f"### {title}", ""]
        lines.append("| classifier | " + " | ".join(f"{e} {c}" for e, c in columns) + " | mean |")
        lines.append("|---|" + "---|" * (len(columns) + 1))
        for name in classifiers:
            for label, field in (
                (name, "accuracy"),
                (f"{name} {threshold:g} thr.", "accuracy_accepted"),
                (f"{name} accepted", "accepted"),
            ):
                cells = []
                for env, cond in columns:
                    vals = [
                        getattr(s, field)
                        for s in mine
                        if s.classifier == name
                        and s.environment == env
                        and s.train_condition == cond
                    ]
                    cells.append(_pct(vals))
                overall = [getattr(s, field) for s in mine if s.classifier == name]
                lines.append(f"| {label} | " + " | ".join(cells) + f" | {_pct(overall)} |")
        lines.append("")
        soft = [s for s in mine if s.classifier == "softmax"]
        same = [s.accuracy for s in soft if s.test_condition == s.train_condition]
        other = [s.accuracy for s in soft if s.test_condition != s.train_condition]
        path = [s.accuracy for s in soft if _path(s.test_run) == _path(s.train_run)]
        elsewhere = [s.accuracy for s in soft if _path(s.test_run) != _path(s.train_run)]
        lines.append(
            f"softmax by test run: same condition as training {_pct(same)}, other conditions "
            f"{_pct(other)}; same sequence number (path) {_pct(path)}, other sequences "
            f"{_pct(elsewhere)}"
        )
        lines.append("")
    by_norm = {
        n: [s.accuracy for s in scores if s.normalization == n and s.classifier == "softmax"]
        for n in dict.fromkeys(s.normalization for s in scores)
    }
    if all(by_norm.get(n) for n in ("local", "zca")):
        local, zca = float(np.mean(by_norm["local"])), float(np.mean(by_norm["zca"]))
        verdict = "beats" if local > zca else "does not beat"
        lines.append(
            f"Local normalization {verdict} ZCA whitening on softmax accuracy: "
            f"{100 * local:.2f}% vs {100 * zca:.2f}% (thesis: 81.4% vs 71.3%)."
        )
    return "\n".join(lines)


@click.command()
@click.argument("paths", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--layers", default="256,128", show_default=True)
@click.option("--epochs", default="300,100", show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option(
    "--normalization",
    "normalizations",
    multiple=True,
    type=click.Choice(list(NORMALIZATIONS)),
    help="Default: both.",
)
@click.option("--classifiers", default="softmax," + ",".join(BASELINES), show_default=True)
@click.option("--threshold", type=float, default=REJECT_THRESHOLD, show_default=True)
@click.option(
    "--every",
    type=int,
    default=1,
    show_default=True,
    help="Keep every n-th frame of each run (for a quick run).",
)
@click.option(
    "--features",
    type=click.Choice(["all", "train"]),
    default="all",
    show_default=True,
    help="Train the DBN on all runs' images (thesis) or on the training run only.",
)
@click.option("--threads", type=int, default=2, show_default=True)
@click.option("--json", "json_path", type=click.Path(path_type=Path), help="Also write scores.")
def main(
    paths: tuple[Path, ...],
    layers: str,
    epochs: str,
    seed: int,
    normalizations: tuple[str, ...],
    classifiers: str,
    threshold: float,
    every: int,
    features: str,
    threads: int,
    json_path: Path | None,
) -> None:
    """Train on one run per lab and condition, test on the others; print the tables."""
    setup_torch(threads)
    names = [c.strip() for c in classifiers.split(",") if c.strip()]
    unknown = [c for c in names if c != "softmax" and c not in BASELINES]
    if unknown:
        raise click.BadParameter(f"unknown classifiers {unknown}", param_hint="--classifiers")
    try:
        base = DBNConfig(
            layers=parse_sizes(layers, "layers"), epochs=parse_sizes(epochs, "epochs"), seed=seed
        )
        runs = load_runs(list(paths), max(1, every))
        click.echo(
            f"{len(runs)} runs: " + ", ".join(f"{r.key} ({len(r.rooms)})" for r in runs), err=True
        )
        started = time.perf_counter()
        scores = evaluate(
            runs,
            base,
            list(normalizations or NORMALIZATIONS),
            names,
            threshold,
            BaselineConfig(seed=seed),
            features,
        )
    except (StreamplaceError, ValueError) as exc:
        click.echo(f"eval_tables: {exc}", err=True)
        sys.exit(1)
    if not scores:
        click.echo("eval_tables: no lab has two runs; nothing to evaluate", err=True)
        sys.exit(1)
    click.echo(format_tables(scores, names, threshold))
    click.echo(
        f"\n({len(scores)} scores in {time.perf_counter() - started:.0f} s; "
        f"layers {layers}, epochs {epochs}, seed {seed}, every {every}, features {features})"
    )
    if json_path is not None:
        json_path.write_text(json.dumps([asdict(s) for s in scores], indent=1))


if __name__ == "__main__":
    main()
