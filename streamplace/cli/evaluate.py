"""``streamplace evaluate``: the thesis's protocol over logs, into a report folder."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from streamplace.classifier import MAX_SEED
from streamplace.cli.options import FieldDefault, joined, output_option
from streamplace.cli.process import setup_torch
from streamplace.console import guarded
from streamplace.errors import UsageError

if TYPE_CHECKING:
    from streamplace.evaluate import EvaluateReport, Event


def _names(text: str, what: str) -> tuple[str, ...]:
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    if not names:
        raise UsageError(f"--{what}: give at least one, comma-separated")
    return names


def _sizes(text: str, what: str) -> tuple[int, ...]:
    from streamplace.classifier.dbn import parse_sizes

    try:
        return parse_sizes(text, what)
    except ValueError as exc:
        raise UsageError(f"--{what}: {exc}") from None


def format_summary(report: EvaluateReport) -> str:
    """The tables as Markdown, then what was reused and where the report is."""
    from streamplace.evaluate.markdown import block_title, markdown_table

    lines: list[str] = []
    for features, normalization in report.table.blocks():
        lines += [f"### {block_title(features, normalization)}", ""]
        lines += markdown_table(report.table, features, normalization)
        lines.append("")
    lines.append(f"{report.work.describe()}; {report.seconds:.0f} s")
    lines.append(f"wrote {report.report_dir / 'report.md'} ({len(report.files)} files)")
    return "\n".join(lines)


def _default(field: str, shown: Callable[[Any], Any] | None = None) -> FieldDefault:
    """``EvaluateConfig``'s default of ``field``, as the command line writes it."""
    return FieldDefault("streamplace.evaluate.config", "EvaluateConfig", field, shown)


def run_evaluate(
    logs: Sequence[Path],
    report_dir: Path,
    *,
    epochs: str | None = None,
    layers: str | None = None,
    normalizations: str | None = None,
    features: str | None = None,
    baselines: str | None = None,
    threshold: float | None = None,
    lag: float | None = None,
    seed: int | None = None,
    jobs: int | None = None,
    timeline: str | None = None,
    plots: bool = True,
    models: Sequence[str] = (),
    conditions: str | None = None,
    progress: bool | None = None,
    fine_tune: bool = True,
    augment: str | None = None,
    force: bool = False,
    scheduler: str | None = None,
) -> int:
    """The ``evaluate`` command as a function: 0 on success, else the error's exit code.
    A setting left at None takes :class:`~streamplace.evaluate.EvaluateConfig`'s default.
    ``force`` writes into a folder that holds files evaluate did not write (never
    replacing them). ``scheduler``: the address of a Dask scheduler whose workers run the
    units (:mod:`streamplace.cluster`)."""
    from tqdm import tqdm

    from streamplace.classifier.augment import parse_parts
    from streamplace.classifier.configs import AugmentConfig
    from streamplace.evaluate import EvaluateConfig, TrainedModel, evaluate

    def body() -> int:
        if not logs:
            raise UsageError("give at least one log to evaluate")
        chosen = None
        if baselines is not None:
            none = baselines.strip() in ("", "none")
            chosen = () if none else _names(baselines, "baselines")
        given = []
        for item in models:
            log, sep, model = item.partition("=")
            if not sep or not log or not model:
                raise UsageError(f"--model {item}: give TRAIN_LOG=MODEL_FILE")
            given.append(TrainedModel(Path(log), Path(model)))
        if not fine_tune and augment is not None:
            raise UsageError("--augment needs fine-tuning (not --no-fine-tune)")
        try:
            parts = AugmentConfig().parts if augment is None else parse_parts(augment)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        settings: dict[str, Any] = {
            "threshold": threshold,
            "lag": lag,
            "seed": seed,
            "jobs": jobs,
            "timeline": timeline,
            "conditions": _names(conditions, "conditions") if conditions else None,
        }
        if epochs is not None:
            settings["epochs"] = _sizes(epochs, "epochs")
        if layers is not None:
            settings["layers"] = _sizes(layers, "layers")
        if normalizations is not None:
            settings["normalizations"] = _names(normalizations, "normalizations")
        if features is not None:
            settings["features"] = _names(features, "features")
        if chosen is not None:
            settings["baselines"] = chosen
        config = EvaluateConfig(
            fine_tune=EvaluateConfig().fine_tune if fine_tune else None,
            augment=AugmentConfig(parts=parts),
            plots=plots,
            **{k: v for k, v in settings.items() if v is not None},
        )
        show = sys.stderr.isatty() if progress is None else progress

        def said(event: Event) -> None:
            line = f"warning: {event.text}" if event.kind == "warning" else event.text
            if show:
                tqdm.write(line, file=sys.stderr)
            else:
                click.echo(line, err=True)

        try:
            report = evaluate(
                logs,
                Path(report_dir),
                config,
                trained=given,
                progress=show,
                on_event=said,
                force=force,
                cluster=scheduler,
            )
        except KeyboardInterrupt:
            left = f" (the cluster at {scheduler} keeps running)" if scheduler else ""
            click.echo(
                f"streamplace: interrupted; what was finished is kept in "
                f"{Path(report_dir) / 'cache'}: run the same command again to resume{left}",
                err=True,
            )
            return 130
        click.echo(format_summary(report))
        return 0

    return guarded(body)


@click.command("evaluate")
@click.argument("logs", nargs=-1, type=click.Path(path_type=Path))
@output_option(
    name="report_dir",
    required=True,
    type=click.Path(path_type=Path),
    help="The report folder (made if missing; its cache/ makes a rerun resume).",
)
@click.option(
    "--epochs",
    type=str,
    default=_default("epochs", joined),
    show_default=True,
    help="CD epochs per layer (thesis).",
)
@click.option(
    "--layers",
    type=str,
    default=_default("layers", joined),
    show_default=True,
    help="Hidden layer sizes.",
)
@click.option(
    "--normalizations",
    type=str,
    default=_default("normalizations", joined),
    show_default=True,
    help="local (Table 5.2), zca (Table 5.1), or both.",
)
@click.option(
    "--features",
    type=str,
    default=_default("features", joined),
    show_default=True,
    help="train: DBN features from the training run only; all: from every run of the lab "
    "(transductive); train,all: both, and the report says what it changes.",
)
@click.option(
    "--baselines",
    type=str,
    default=_default("baselines", joined),
    show_default=True,
    help="Baselines on the same codes and on the tiny images (pixels-*), or none.",
)
@click.option(
    "--fine-tune/--no-fine-tune",
    default=True,
    show_default=True,
    help="Fine-tune each model's stack (--no-fine-tune: the thesis's frozen codes + softmax; "
    "its row is reported either way).",
)
@click.option(
    "--augment",
    type=str,
    default=FieldDefault("streamplace.classifier.configs", "AugmentConfig", "parts", joined),
    show_default=True,
    metavar="PARTS",
    help="Variation of the frames while fine-tuning, as for train",
)
@click.option(
    "--threshold",
    type=float,
    default=_default("threshold"),
    show_default=True,
    help="Rejection threshold.",
)
@click.option(
    "--lag", type=float, default=_default("lag"), show_default=True, help="Fixed lag, seconds."
)
@click.option(
    "--seed",
    type=click.IntRange(0, MAX_SEED),
    default=_default("seed"),
    show_default=True,
    help="Seed of all training.",
)
@click.option(
    "--jobs",
    type=int,
    default=_default("jobs"),
    show_default=True,
    help="Worker processes (one torch thread each); the figures do not depend on it.",
)
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    help="Run the units on the workers of the Dask scheduler at ADDRESS "
    "(tcp://HOST:PORT; needs streamplace[cluster]), instead of --jobs.",
)
@click.option("--timeline", help="The test run drawn as Fig. 5.8, e.g. twin3/seq1_night2.")
@click.option("--no-plots", is_flag=True, help="Tables only, no PNG figures.")
@click.option(
    "--model",
    "models",
    multiple=True,
    metavar="TRAIN_LOG=MODEL",
    help="Use this model (from `streamplace train`) for the column trained on TRAIN_LOG.",
)
@click.option("--conditions", help="Only the columns of these training conditions, e.g. cloudy.")
@click.option("--progress/--no-progress", default=None, help="Progress bar (default: on a TTY).")
@click.option(
    "--force",
    is_flag=True,
    help="Write into a folder that holds files evaluate did not write (never replacing them).",
)
@click.pass_context
def evaluate_command(
    ctx: click.Context,
    logs: tuple[Path, ...],
    report_dir: Path,
    epochs: str,
    layers: str,
    normalizations: str,
    features: str,
    baselines: str,
    threshold: float,
    lag: float,
    seed: int,
    jobs: int,
    scheduler: str | None,
    timeline: str | None,
    no_plots: bool,
    models: tuple[str, ...],
    conditions: str | None,
    progress: bool | None,
    fine_tune: bool,
    augment: str,
    force: bool,
) -> None:
    """Train on the first run of each lab and condition, test on the others (thesis
    §5.2); write report.md, results.csv, results.json and figures into REPORT_DIR."""
    setup_torch()
    given = ctx.get_parameter_source("augment") is not click.core.ParameterSource.DEFAULT
    sys.exit(
        run_evaluate(
            logs,
            report_dir,
            epochs=epochs,
            layers=layers,
            normalizations=normalizations,
            features=features,
            baselines=baselines,
            threshold=threshold,
            lag=lag,
            seed=seed,
            jobs=jobs,
            timeline=timeline,
            plots=not no_plots,
            models=models,
            conditions=conditions,
            progress=progress,
            fine_tune=fine_tune,
            augment=augment if given else None,  # only a given --augment needs fine-tuning
            force=force,
            scheduler=scheduler,
        )
    )
