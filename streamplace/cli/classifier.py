"""``streamplace train`` and ``streamplace filters``: fit a place model, draw its filters."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from streamplace.atomic import guard_outputs
from streamplace.classifier import MAX_EPOCHS
from streamplace.classifier.configs import (
    MAX_FINE_TUNE_EPOCHS,
    MAX_LAYER_UNITS,
    MIN_HELD_FRAMES,
    PARTS,
    AugmentConfig,
    DBNConfig,
    FineTuneConfig,
    TrainConfig,
)
from streamplace.classifier.features import NORMALIZATIONS, Normalization
from streamplace.cli.options import (
    FieldDefault,
    FilePath,
    RecordingFields,
    recording_config,
    recording_options,
    seed_option,
)
from streamplace.cli.process import setup_torch
from streamplace.cli.request import Counts, Parts, invoke, renamed
from streamplace.console import guarded
from streamplace.errors import ConfigError
from streamplace.temporal.observation import MODELS

if TYPE_CHECKING:
    from streamplace.classifier.training import TrainReport
    from streamplace.classifier.trainingset import TrainingSet

#: The fields of the configs :meth:`TrainRequest.config` builds that the request sets
#: under another name (FineTuneConfig's ``max_epochs``, AugmentConfig's ``parts``).
_CONFIG_FIELDS = {"max_epochs": "fine_tune_epochs", "parts": "augment"}


@dataclass(frozen=True)
class TrainRequest(RecordingFields):
    """``streamplace train``: a place model (Hasasneh 2012 §5.2: DBN codes and a softmax,
    fine-tuned by default) trained on the labelled frames of ``logs``, written to
    ``output``. Each default is the library config's (:class:`DBNConfig`,
    :class:`TrainConfig`), which also checks every value; the recording fields read the
    inputs that are a robot's own recordings."""

    logs: tuple[Path, ...]  #: streamplace logs, folders of them, or robot recordings
    output: Path  #: the model file to write
    normalization: Normalization = DBNConfig.normalization  #: ``local`` or ``zca``
    layers: tuple[int, ...] = DBNConfig.layers  #: hidden layer sizes, bottom up
    epochs: tuple[int, ...] = DBNConfig.epochs  #: CD epochs per layer
    seed: int = DBNConfig.seed  #: the seed of all training
    merge_labs: bool = False  #: merge rooms of one name across labs
    fine_tune: bool = True  #: fine-tune the whole stack (False: the thesis's frozen codes)
    #: the variation of the frames while fine-tuning (None: :class:`AugmentConfig`'s)
    augment: tuple[str, ...] | None = None
    #: fine-tuning epochs at most (None: :class:`FineTuneConfig`'s)
    fine_tune_epochs: int | None = None
    observation: str = TrainConfig.observation  #: the filter's observation model to fit
    refit: bool = TrainConfig.refit  #: fit again on every frame after calibrating
    force: bool = False  #: replace an existing ``output`` (never an input, a link or a device)
    quiet: bool = False  #: no progress bars, whatever ``progress`` says
    progress: bool | None = None  #: progress bars (None: when stderr is a terminal)

    def __post_init__(self) -> None:
        given = [f for f in ("augment", "fine_tune_epochs") if getattr(self, f) is not None]
        if not self.fine_tune and given:
            named = " and ".join("{" + f + "}" for f in given)
            need = "needs" if len(given) == 1 else "need"
            raise ConfigError(f"{named} {need} fine-tuning ({{fine_tune}})", *given, "fine_tune")

    def config(self) -> TrainConfig:
        """What the training is asked for; the configs refuse a value out of range, named
        as this request's field that set it."""
        try:
            tune = FineTuneConfig(seed=self.seed)
            if self.fine_tune_epochs is not None:
                tune = FineTuneConfig(max_epochs=self.fine_tune_epochs, seed=self.seed)
            augment = AugmentConfig() if self.augment is None else AugmentConfig(parts=self.augment)
        except ConfigError as exc:
            raise renamed(exc, _CONFIG_FIELDS) from exc
        dbn = DBNConfig(
            layers=self.layers,
            epochs=self.epochs,
            normalization=self.normalization,
            seed=self.seed,
        )
        return TrainConfig(
            dbn=dbn,
            fine_tune=tune if self.fine_tune else None,
            augment=augment,
            refit=self.refit,
            observation=self.observation,
        )

    @property
    def shows_progress(self) -> bool:
        return not self.quiet and (sys.stderr.isatty() if self.progress is None else self.progress)


def run_train(request: TrainRequest) -> int:
    """Train the model ``request`` asks for and say what was trained; 0, or the exit code
    of the :class:`~streamplace.errors.StreamplaceError` it reports."""
    from streamplace.classifier.training import train_model
    from streamplace.classifier.trainingset import ReadOptions

    def body() -> int:
        given = request.recording()
        guard_outputs({"output": request.output}, [*request.logs, request.labels])
        read_as = recording_config(request.logs, given, "train on")
        report = train_model(
            request.logs,
            request.output,
            request.config(),
            force=request.force,
            progress=request.shows_progress,
            on_read=_said_read,
            reading=ReadOptions(merge_labs=request.merge_labs, recording=read_as),
        )
        _say_trained(report)
        return 0

    return guarded(body, train_command)


def _said_read(data: TrainingSet, paths: Sequence[Path]) -> None:
    rooms = sorted(set(data.rooms))
    click.echo(
        f"read {len(data.rooms)} labelled frames of {len(rooms)} rooms "
        f"({', '.join(rooms)}) from {len(paths)} log(s); "
        f"skipped {data.skipped} without a label",
        err=True,
    )


def _say_trained(report: TrainReport) -> None:
    """What was written, the head's training, and the filter's calibration."""
    final = ", ".join(f"layer {i + 1}: {e:.4g}" for i, e in enumerate(report.final_errors))
    click.echo(f"wrote {report.output} (final reconstruction error {final})")
    if report.training is not None:
        info = report.training
        tuned = info.fine_tune
        what = (
            "frozen DBN codes + softmax (thesis)"
            if tuned is None
            else f"fine-tuned {tuned.max_epochs} epochs ({_stopping(report)}), weight "
            f"decay {tuned.weight_decay:g}, variation {','.join(info.augment.parts) or 'none'}"
        )
        how = "refit on every frame" if info.refit else "fitted on the non-held-out frames"
        click.echo(f"head: {what}; softmax weight decay {info.softmax_decay:g}; {how}")
    if report.calibration is not None:
        cal = report.calibration
        click.echo(
            f"calibrated the filter on {cal.held_out} held-out frames: the plain HMM's "
            f"(replay --observation hmm) temperature {cal.temperature:.3g}, prior exponent "
            f"{cal.prior_exponent:.3g}; frame interval {cal.step_seconds:.3g} s"
        )
        if cal.observation is not None:
            fit = cal.observation
            shown = ", ".join(f"{k} {v:.3g}" for k, v in fit.parameters if v is not None)
            click.echo(
                f"observation model {fit.name}: {shown or 'no parameters'}; temperature "
                f"{fit.temperature:.3g}, prior exponent {fit.prior_exponent:.3g}"
            )
    click.echo(report.maps_line())


def _stopping(report: TrainReport) -> str:
    """What chose the fine-tuning's epoch count, and how many epochs ran in all."""
    judged = {run.stopped_by for run in report.fine_tuning} - {"fixed"}
    how = (
        "early stopping on the held-out frames"
        if "held-out" in judged
        else "early stopping on the training frames, none held out"
        if judged
        else "a fixed count"
    )
    return f"{how}; {report.fine_tune_epochs_run} epochs run in all"


@dataclass(frozen=True)
class FiltersRequest:
    """``streamplace filters``: the first layer's filters of ``model`` drawn into ``output``."""

    model: Path  #: a model file of ``streamplace train``
    output: Path  #: the PNG to write
    scale: int = 2  #: pixels per filter weight
    force: bool = False  #: replace an existing ``output`` (never an input, a link or a device)


def run_filters(request: FiltersRequest) -> int:
    """Draw the filters ``request`` asks for; 0, or the exit code of the error it reports."""
    from streamplace.classifier.features import TINY_HEIGHT, TINY_WIDTH
    from streamplace.classifier.training import draw_filters

    def body() -> int:
        guard_outputs({"output": request.output}, [request.model])
        report = draw_filters(
            request.model, request.output, scale=request.scale, force=request.force
        )
        click.echo(
            f"wrote {report.output} ({report.filters} filters of {TINY_HEIGHT}x{TINY_WIDTH})"
        )
        return 0

    return guarded(body, filters_command)


def _default(field: str) -> FieldDefault:
    """``TrainRequest``'s default of ``field``."""
    return FieldDefault.of(TrainRequest, field)


@click.command("train")
@click.argument("logs", nargs=-1, required=True, type=FilePath())
@click.option(
    "-o",
    "--output",
    required=True,
    type=FilePath(),
    help="The model file to write (safetensors).",
)
@click.option(
    "--normalization",
    type=click.Choice(NORMALIZATIONS),
    default=_default("normalization"),
    show_default=True,
    help="Local normalization, or local then ZCA whitening.",
)
@click.option(
    "--layers",
    type=Counts(MAX_LAYER_UNITS),
    default=_default("layers"),
    show_default=True,
    help="Hidden layer sizes, bottom up.",
)
@click.option(
    "--epochs",
    type=Counts(MAX_EPOCHS),
    default=_default("epochs"),
    show_default=True,
    help="CD epochs per layer (the thesis used 300,100).",
)
@seed_option(_default("seed"))
@click.option(
    "--merge-labs",
    is_flag=True,
    help="Train on logs of several labs, merging rooms of the same name (CR of each lab).",
)
@click.option(
    "--fine-tune/--no-fine-tune",
    default=TrainRequest.fine_tune,
    show_default=True,
    help="Fine-tune the whole stack after pretraining (--no-fine-tune: the thesis's frozen "
    "codes + softmax).",
)
@click.option(
    "--augment",
    type=Parts(),
    default=None,
    help="Variation of the frames while fine-tuning: none, all, or some of these, "
    f"comma-separated: {', '.join(PARTS)}  [default: {','.join(AugmentConfig.parts)}]",
)
@click.option(
    "--fine-tune-epochs",
    type=click.IntRange(1, MAX_FINE_TUNE_EPOCHS),
    default=None,
    help=f"Fine-tuning epochs at most. Early stopping ends it sooner: after "
    f"{FineTuneConfig.patience} epochs without a lower cross-entropy on the held-out frames "
    f"(on the training frames themselves when the logs are too small to hold any out: fewer "
    f"than {MIN_HELD_FRAMES} labelled frames). The progress bar counts to the epoch by which "
    f"it stops unless it improves  [default: {FineTuneConfig.max_epochs}]",
)
@click.option(
    "--observation",
    type=click.Choice(tuple(MODELS)),
    default=_default("observation"),
    show_default=True,
    help="The filter's observation model to fit on the held-out frames and store as the "
    "replay's default (the HMM's T and b are fitted always, for replay --observation hmm).",
)
@click.option(
    "--refit/--no-refit",
    default=TrainRequest.refit,
    show_default=True,
    help="After choosing settings and calibrating on held-out frames, fit again on all.",
)
@click.option(
    "--force",
    is_flag=True,
    help="Overwrite an existing output file (never an input, a link or a device).",
)
@click.option(
    "--threads",
    type=click.IntRange(min=1, max=1024),
    default=None,
    help="Torch CPU threads (default: torch's).",
)
@click.option("--quiet", is_flag=True, help="No progress bars (as --no-progress).")
@click.option("--progress/--no-progress", default=None, help="Progress bars (default: on a TTY).")
@click.option("--image-topic", help="A recording's camera topic (default: its only image topic).")
@recording_options
def train_command(**options: Any) -> None:
    """Train the DBN and softmax place model on LOGS (MCAP files or folders of them), or on
    a robot's own recording read directly (a rosbag2 folder or .mcap/.db3, a ROS 1 .bag, a
    Foxglove MCAP), labelled by --labels ROOMS.csv or --label-topic."""
    threads: int | None = options.pop("threads")  # process set-up, no field of the request
    cpus = _usable_cpus()
    if threads is not None and threads > cpus:
        click.echo(
            f"streamplace: note: --threads {threads} is more than the {cpus} CPU(s) this "
            f"process may use; training runs slower than with --threads {cpus} (the count "
            "is kept: the model's bytes depend on it)",
            err=True,
        )
    setup_torch(threads)
    invoke(run_train, TrainRequest, options)


def _usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask, where the system has one)."""
    import os

    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


@click.command("filters")
@click.argument("model", type=FilePath())
@click.option("-o", "--output", required=True, type=FilePath(), help="The PNG to write.")
@click.option(
    "--scale",
    type=click.IntRange(1, 64),
    default=FieldDefault.of(FiltersRequest, "scale"),
    show_default=True,
    help="Pixels per filter weight.",
)
@click.option(
    "--force",
    is_flag=True,
    help="Overwrite an existing output file (never an input, a link or a device).",
)
def filters_command(**options: Any) -> None:
    """Draw the first RBM layer's filters of MODEL as a grid of 24x32 tiles."""
    invoke(run_filters, FiltersRequest, options)
