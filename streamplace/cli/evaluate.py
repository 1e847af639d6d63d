"""``streamplace evaluate``: the thesis's protocol over logs, into a report folder."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from streamplace.classifier import MAX_EPOCHS
from streamplace.classifier.configs import MAX_LAYER_UNITS, AugmentConfig
from streamplace.cli.options import FieldDefault, output_option, seed_option
from streamplace.cli.process import setup_torch
from streamplace.cli.request import Counts, Names, Parts, invoke, renamed
from streamplace.console import guarded
from streamplace.errors import ConfigError

if TYPE_CHECKING:
    from collections.abc import Callable

    from streamplace.evaluate import EvaluateConfig, EvaluateReport, Event

#: The request's fields that are :class:`~streamplace.evaluate.EvaluateConfig`'s, by the
#: same name.
_SETTINGS = (
    "epochs",
    "layers",
    "normalizations",
    "features",
    "baselines",
    "threshold",
    "lag",
    "seed",
    "jobs",
    "timeline",
    "plots",
    "conditions",
)


@dataclass(frozen=True)
class EvaluateRequest:
    """``streamplace evaluate``: the thesis protocol (Hasasneh 2012 §5.2) over ``logs``,
    reported into ``report_dir``. A protocol setting left at None is
    :class:`~streamplace.evaluate.EvaluateConfig`'s default, its one home (the command line
    gives each, read from there); the config checks them all."""

    logs: tuple[Path, ...]  #: the logs, COLD runs of one or more labs
    report_dir: Path  #: the report folder (made if missing; its cache/ makes a rerun resume)
    epochs: tuple[int, ...] | None = None  #: CD epochs per layer
    layers: tuple[int, ...] | None = None  #: hidden layer sizes, bottom up
    normalizations: tuple[str, ...] | None = None  #: ``local``, ``zca``, or both
    features: tuple[str, ...] | None = None  #: ``train``, ``all``, or both
    baselines: tuple[str, ...] | None = None  #: the baselines; () for none
    fine_tune: bool = True  #: fine-tune each model's stack (False: the thesis's frozen codes)
    augment: tuple[str, ...] | None = None  #: the variation while fine-tuning (None: default)
    threshold: float | None = None  #: the rejection threshold
    lag: float | None = None  #: the fixed lag, seconds
    seed: int | None = None  #: the seed of all training
    jobs: int | None = None  #: worker processes of this machine
    scheduler: str | None = None  #: a Dask scheduler's address, whose workers run the units
    timeline: str | None = None  #: the test run drawn as Fig. 5.8, ``<lab>/<sequence>``
    plots: bool = True  #: draw the PNG figures (False: tables only)
    #: (training log, model file) pairs: models of ``streamplace train`` used for the
    #: column trained on that log
    models: tuple[tuple[Path, Path], ...] = ()
    conditions: tuple[str, ...] | None = None  #: only the columns of these conditions
    progress: bool | None = None  #: a progress bar (None: when stderr is a terminal)
    force: bool = False  #: write into a folder holding files evaluate did not write

    def __post_init__(self) -> None:
        if not self.fine_tune and self.augment is not None:
            raise ConfigError("{augment} needs fine-tuning ({fine_tune})", "augment", "fine_tune")

    def config(self) -> EvaluateConfig:
        """The evaluation's config: the settings given, the others its defaults."""
        from streamplace.evaluate import EvaluateConfig

        given = {k: v for k in _SETTINGS if (v := getattr(self, k)) is not None}
        if not self.fine_tune:
            given["fine_tune"] = None
        if self.augment is not None:
            try:
                given["augment"] = AugmentConfig(parts=self.augment)
            except ConfigError as exc:  # AugmentConfig's parts are the request's augment
                raise renamed(exc, {"parts": "augment"}) from exc
        return EvaluateConfig(**given)

    @property
    def shows_progress(self) -> bool:
        return sys.stderr.isatty() if self.progress is None else self.progress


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


def run_evaluate(request: EvaluateRequest) -> int:
    """The ``evaluate`` command as a function: 0 on success, else the error's exit code
    (130 for Ctrl-C, saying what is kept for a rerun to resume)."""
    from streamplace.evaluate import TrainedModel, evaluate

    def body() -> int:
        config = request.config()
        show = request.shows_progress
        try:
            report = evaluate(
                request.logs,
                request.report_dir,
                config,
                trained=[TrainedModel(log, model) for log, model in request.models],
                progress=show,
                on_event=_said(show),
                force=request.force,
                cluster=request.scheduler,
            )
        except KeyboardInterrupt:
            left = f" (the cluster at {request.scheduler} keeps running)"
            click.echo(
                f"streamplace: interrupted; what was finished is kept in "
                f"{request.report_dir / 'cache'}: run the same command again to resume"
                f"{left if request.scheduler else ''}",
                err=True,
            )
            return 130
        click.echo(format_summary(report))
        return 0

    return guarded(body, evaluate_command)


def _said(show: bool) -> Callable[[Event], None]:
    """How an event of the evaluation is said: one line on stderr, above the progress bar
    when one is ``show``n."""
    from tqdm import tqdm

    def said(event: Event) -> None:
        line = f"warning: {event.text}" if event.kind == "warning" else event.text
        if show:
            tqdm.write(line, file=sys.stderr)
        else:
            click.echo(line, err=True)

    return said


class _TrainedModel(click.ParamType):  # type: ignore[type-arg]  # generic only from click 8.2
    """``TRAIN_LOG=MODEL_FILE``: a training log and the model trained on it."""

    name = "TRAIN_LOG=MODEL"

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> tuple[Path, Path]:
        if isinstance(value, tuple):
            return value
        log, sep, model = str(value).partition("=")
        if not sep or not log or not model:
            self.fail(f"{value}: give TRAIN_LOG=MODEL_FILE", param, ctx)
        return Path(log), Path(model)


def _default(field: str) -> FieldDefault:
    """``EvaluateConfig``'s default of ``field``, read when the command is parsed."""
    return FieldDefault("streamplace.evaluate.config", "EvaluateConfig", field)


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
    type=Counts(MAX_EPOCHS),
    default=_default("epochs"),
    show_default=True,
    help="CD epochs per layer (thesis).",
)
@click.option(
    "--layers",
    type=Counts(MAX_LAYER_UNITS),
    default=_default("layers"),
    show_default=True,
    help="Hidden layer sizes.",
)
@click.option(
    "--normalizations",
    type=Names(),
    default=_default("normalizations"),
    show_default=True,
    help="local (Table 5.2), zca (Table 5.1), or both.",
)
@click.option(
    "--features",
    type=Names(),
    default=_default("features"),
    show_default=True,
    help="train: DBN features from the training run only; all: from every run of the lab "
    "(transductive); train,all: both, and the report says what it changes.",
)
@click.option(
    "--baselines",
    type=Names(empty=True),
    default=_default("baselines"),
    show_default=True,
    help="Baselines on the same codes and on the tiny images (pixels-*), or none.",
)
@click.option(
    "--fine-tune/--no-fine-tune",
    default=EvaluateRequest.fine_tune,
    show_default=True,
    help="Fine-tune each model's stack (--no-fine-tune: the thesis's frozen codes + softmax; "
    "its row is reported either way).",
)
@click.option(
    "--augment",
    type=Parts(),
    default=None,
    help="Variation of the frames while fine-tuning, as for train  "
    f"[default: {','.join(AugmentConfig.parts)}]",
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
@seed_option(_default("seed"))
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
@click.option(
    "--no-plots",
    "plots",
    flag_value=False,
    default=EvaluateRequest.plots,
    help="Tables only, no PNG figures.",
)
@click.option(
    "--model",
    "models",
    multiple=True,
    type=_TrainedModel(),
    metavar="TRAIN_LOG=MODEL",
    help="Use this model (from `streamplace train`) for the column trained on TRAIN_LOG.",
)
@click.option(
    "--conditions",
    type=Names(),
    help="Only the columns of these training conditions, e.g. cloudy.",
)
@click.option("--progress/--no-progress", default=None, help="Progress bar (default: on a TTY).")
@click.option(
    "--force",
    is_flag=True,
    help="Write into a folder that holds files evaluate did not write (never replacing them).",
)
def evaluate_command(**options: Any) -> None:
    """Train on the first run of each lab and condition, test on the others (thesis
    §5.2); write report.md, results.csv, results.json and figures into REPORT_DIR."""
    setup_torch()
    invoke(run_evaluate, EvaluateRequest, options)
