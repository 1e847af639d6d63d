"""``streamplace train`` and ``streamplace filters``: fit a place model, draw its filters."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from streamplace.atomic import guard_outputs
from streamplace.classifier import MAX_EPOCHS, MAX_SEED
from streamplace.classifier.configs import PARTS, AugmentConfig, FineTuneConfig
from streamplace.classifier.features import NORMALIZATIONS
from streamplace.cli.options import FilePath, recording_config, recording_options
from streamplace.cli.process import setup_torch
from streamplace.cli.request import Counts, invoke
from streamplace.console import guarded
from streamplace.errors import UsageError
from streamplace.temporal.observation import DEFAULT_OBSERVATION

if TYPE_CHECKING:
    from streamplace.classifier.training import TrainReport
    from streamplace.classifier.trainingset import TrainingSet

#: The largest seed (torch and numpy take 64 bits; layer i trains with seed + i).


#: Fewer labelled frames than this hold none out (calibrate.MIN_FRAMES, which imports
#: torch; a test keeps the two equal).
_MIN_HELD_FRAMES = 100

#: The command-line defaults, spelled from DBNConfig's own (thesis §5.2.2: 768-256-128,
#: 300 and 100 epochs).
_DEFAULT_LAYERS = "256,128"
_DEFAULT_EPOCHS = "300,100"


def _sizes(text: str | Sequence[int], what: str) -> tuple[int, ...]:
    from streamplace.classifier.dbn import parse_sizes

    if isinstance(text, str):
        try:
            return parse_sizes(text, what)
        except ValueError as exc:
            raise UsageError(f"--{what}: {exc}") from None
    return tuple(int(v) for v in text)


def run_train(
    logs: Sequence[Path],
    output: Path,
    *,
    normalization: str = "local",
    layers: str | Sequence[int] = _DEFAULT_LAYERS,
    epochs: str | Sequence[int] = _DEFAULT_EPOCHS,
    seed: int = 0,
    force: bool = False,
    progress: bool = True,
    merge_labs: bool = False,
    fine_tune: bool = True,
    augment: str | None = None,
    fine_tune_epochs: int | None = None,
    refit: bool = True,
    observation: str = DEFAULT_OBSERVATION,
    recording: dict[str, Any] | None = None,
) -> int:
    """Train a place model on the labelled frames of ``logs`` and write it to ``output``.
    ``recording``: the recording options given (:data:`~.options.RECORDING_OPTIONS` and
    ``image_topic``), for the inputs that are a robot's own recordings.

    Returns the exit code: 0, or the code of the :class:`StreamplaceError` it reports.
    """
    from streamplace.classifier.augment import parse_parts
    from streamplace.classifier.configs import DBNConfig, TrainConfig, check_stack
    from streamplace.classifier.training import train_model
    from streamplace.classifier.trainingset import ReadOptions

    def body() -> int:
        given = {k: v for k, v in (recording or {}).items() if v is not None}
        guard_outputs({"-o": output}, [*logs, *([given["labels"]] if "labels" in given else [])])
        read_as = recording_config(logs, given, "train on")
        if normalization not in NORMALIZATIONS:
            raise UsageError(f"--normalization must be one of {', '.join(NORMALIZATIONS)}")
        sizes = _sizes(layers, "layers")
        counts = _sizes(epochs, "epochs")
        if len(counts) != len(sizes):
            raise UsageError(
                f"--epochs gives {len(counts)} count(s) for {len(sizes)} layer(s); give one each"
            )
        try:
            check_stack(sizes)
        except ValueError as exc:
            raise UsageError(f"--layers {','.join(map(str, sizes))}: {exc}") from None
        dbn = DBNConfig(layers=sizes, epochs=counts, normalization=normalization, seed=seed)
        try:
            parts = AugmentConfig().parts if augment is None else parse_parts(augment)
            tune = FineTuneConfig(seed=seed)
            if fine_tune_epochs is not None:
                tune = FineTuneConfig(max_epochs=fine_tune_epochs, seed=seed)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        if not fine_tune and (augment is not None or fine_tune_epochs is not None):
            raise UsageError(
                "--augment and --fine-tune-epochs need fine-tuning (not --no-fine-tune)"
            )
        config = TrainConfig(
            dbn=dbn,
            fine_tune=tune if fine_tune else None,
            augment=AugmentConfig(parts=parts),
            refit=refit,
            observation=observation,
        )

        def said(data: TrainingSet, paths: Sequence[Path]) -> None:
            rooms = sorted(set(data.rooms))
            click.echo(
                f"read {len(data.rooms)} labelled frames of {len(rooms)} rooms "
                f"({', '.join(rooms)}) from {len(paths)} log(s); "
                f"skipped {data.skipped} without a label",
                err=True,
            )

        report = train_model(
            logs,
            Path(output),
            config,
            force=force,
            progress=progress,
            on_read=said,
            reading=ReadOptions(merge_labs=merge_labs, recording=read_as),
        )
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
                f"calibrated the filter on {cal.held_out} held-out frames: temperature "
                f"{cal.temperature:.3g}, prior exponent {cal.prior_exponent:.3g}, "
                f"frame interval {cal.step_seconds:.3g} s"
            )
            if cal.observation is not None:
                fit = cal.observation
                shown = ", ".join(f"{k} {v:.3g}" for k, v in fit.parameters if v is not None)
                click.echo(
                    f"observation model {fit.name}: {shown or 'no parameters'}; temperature "
                    f"{fit.temperature:.3g}, prior exponent {fit.prior_exponent:.3g}"
                )
        return 0

    return guarded(body)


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

    return guarded(body)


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
    default="local",
    show_default=True,
    help="Local normalization, or local then ZCA whitening.",
)
@click.option(
    "--layers",
    type=Counts(16384),
    default=_DEFAULT_LAYERS,
    show_default=True,
    help="Hidden layer sizes, bottom up.",
)
@click.option(
    "--epochs",
    type=Counts(MAX_EPOCHS),
    default=_DEFAULT_EPOCHS,
    show_default=True,
    help="CD epochs per layer (the thesis used 300,100).",
)
@click.option(
    "--seed",
    type=click.IntRange(0, MAX_SEED),
    default=0,
    show_default=True,
    help="Seed of all training.",
)
@click.option(
    "--merge-labs",
    is_flag=True,
    help="Train on logs of several labs, merging rooms of the same name (CR of each lab).",
)
@click.option(
    "--fine-tune/--no-fine-tune",
    default=True,
    show_default=True,
    help="Fine-tune the whole stack after pretraining (--no-fine-tune: the thesis's frozen "
    "codes + softmax).",
)
@click.option(
    "--augment",
    default=None,
    metavar="PARTS",
    help="Variation of the frames while fine-tuning: none, all, or some of these, "
    f"comma-separated: {', '.join(PARTS)}  [default: {','.join(AugmentConfig().parts)}]",
)
@click.option(
    "--fine-tune-epochs",
    type=click.IntRange(1, 100_000),
    default=None,
    help=f"Fine-tuning epochs at most. Early stopping ends it sooner: after "
    f"{FineTuneConfig().patience} epochs without a lower cross-entropy on the held-out frames "
    f"(on the training frames themselves when the logs are too small to hold any out: fewer "
    f"than {_MIN_HELD_FRAMES} labelled frames). The progress bar counts to the epoch by which "
    f"it stops unless it improves  [default: {FineTuneConfig().max_epochs}]",
)
@click.option(
    "--observation",
    type=click.Choice(["hmm", "switching", "discounted", "dwell"]),
    default=DEFAULT_OBSERVATION,
    show_default=True,
    help="The filter's observation model to fit on the held-out frames and store as the "
    "replay's default (the HMM's T and b are fitted always, for replay --observation hmm).",
)
@click.option(
    "--refit/--no-refit",
    default=True,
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
def train_command(
    logs: tuple[Path, ...],
    output: Path,
    normalization: str,
    layers: str | tuple[int, ...],
    epochs: str | tuple[int, ...],
    seed: int,
    force: bool,
    threads: int | None,
    quiet: bool,
    progress: bool | None,
    merge_labs: bool,
    fine_tune: bool,
    augment: str | None,
    fine_tune_epochs: int | None,
    refit: bool,
    observation: str,
    **recording: Any,
) -> None:
    """Train the DBN and softmax place model on LOGS (MCAP files or folders of them), or on
    a robot's own recording read directly (a rosbag2 folder or .mcap/.db3, a ROS 1 .bag, a
    Foxglove MCAP), labelled by --labels ROOMS.csv or --label-topic."""
    cpus = _usable_cpus()
    if threads is not None and threads > cpus:
        click.echo(
            f"streamplace: note: --threads {threads} is more than the {cpus} CPU(s) this "
            f"process may use; training runs slower than with --threads {cpus} (the count "
            "is kept: the model's bytes depend on it)",
            err=True,
        )
    setup_torch(threads)
    sys.exit(
        run_train(
            logs,
            output,
            normalization=normalization,
            layers=layers,
            epochs=epochs,
            seed=seed,
            force=force,
            progress=not quiet and (sys.stderr.isatty() if progress is None else progress),
            merge_labs=merge_labs,
            fine_tune=fine_tune,
            augment=augment,
            fine_tune_epochs=fine_tune_epochs,
            refit=refit,
            observation=observation,
            recording=recording,
        )
    )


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
    default=2,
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
