"""``streamplace replay``: logs through the classifier and the Bayes filter, frame by frame.

The command's three layers (:mod:`.request`): click parses the options into a
:class:`ReplayRequest`, whose one rule between options is its own (``--stay`` asks for
``--transitions stay``); :func:`run_replay_command` builds the library's settings from it
(:class:`~streamplace.replay.ReplayConfig`, :class:`~streamplace.replay.Clip`, where it
writes: :class:`~streamplace.replay.ReplayOutputs`, which guards them), calls
:func:`streamplace.replay.replay` and prints. The rules of the library are the library's:
a setting out of range (``ReplayConfig``), ``--rate`` with ``--jobs``
(:class:`~streamplace.replay.Parallel`), ``--rooms-out`` but for one log with ``--smooth``
and every output guard (:mod:`streamplace.replay.outputs`)."""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
from click.core import ParameterSource

from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.cli.options import (
    RECORDING_OPTIONS,
    FieldDefault,
    output_option,
    recording_config,
    recording_options,
)
from streamplace.cli.process import setup_torch
from streamplace.cli.request import invoke
from streamplace.console import guarded
from streamplace.errors import UsageError
from streamplace.logs import IMAGE_TOPIC

if TYPE_CHECKING:
    from tqdm import tqdm

    from streamplace.bags.importer import ImportConfig
    from streamplace.replay import (
        Clip,
        FrameResult,
        LaggedResult,
        ReplayConfig,
        ReplayInfo,
        ReplayOutputs,
        SmoothedResult,
    )
    from streamplace.replay.config import TransitionKind


def _default(field: str) -> FieldDefault:
    """``ReplayConfig``'s default of ``field``."""
    return FieldDefault("streamplace.replay", "ReplayConfig", field)


#: The options whose default is ``ReplayConfig``'s: None in the request when not given.
_LIBRARY_DEFAULTS = ("threshold", "transitions", "stay", "odometry", "lag", "batch")


class TransitionChoice(click.Choice):  # type: ignore[type-arg]  # generic only from click 8.2
    """``--transitions``: one of the kinds a replay takes, read from their one home
    (:data:`streamplace.replay.config.TRANSITIONS`) when first needed, so that the command
    line imports no replay to start."""

    def __init__(self) -> None:
        self.case_sensitive = True

    @property
    def choices(self) -> tuple[str, ...]:
        from streamplace.replay.config import TRANSITIONS

        return TRANSITIONS

    @choices.setter
    def choices(self, value: object) -> None:
        raise AttributeError("the transition kinds are replay.config.TRANSITIONS")


_STREAMS = (
    ("per_frame", "per frame"),
    ("accepted", "with rejection"),
    ("filtered", "filtered"),
    ("lagged", "fixed lag"),
    ("smoothed", "smoothed"),
    ("viterbi", "viterbi"),
)


def format_figures(figures: dict[str, Any]) -> str:
    """The summary as a small table: accuracy, room changes and the delay at true room
    changes (median seconds, and the changes never followed) per decision stream."""
    acc = figures.get("accuracy", {})
    changes = figures.get("room_changes_per_100_frames", {})
    delays = figures.get("delay_at_room_changes", {})
    lines = [f"{figures['frames']} frames, {figures['skipped']} skipped"]
    if "acceptance" in figures:
        lines[0] += f", {figures['acceptance']:.1%} accepted at the threshold"
    lines.append(f"  {'decisions':<16} {'accuracy':>9} {'changes/100':>12} {'delay (missed)':>15}")
    for key, name in (*_STREAMS, ("truth", "truth")):
        if key not in changes:
            continue
        a = acc.get(key)
        shown = f"{a:.1%}" if isinstance(a, float) else "-"
        c = changes[key]
        row = f"  {name:<16} {shown:>9} {'-' if c is None else f'{c:.1f}':>12}"
        delay = delays.get(key)
        if delay is not None and delay["changes"]:
            median = delay["median_s"]
            text = "-" if median is None else f"{median:.1f} s"
            row += f" {text + ' (' + str(delay['missed']) + ')':>15}"
        lines.append(row)
    return "\n".join(lines)


@dataclass(frozen=True)
class ReplayRequest:
    """``streamplace replay``: ``logs`` frame by frame through ``model``. The fields are
    the command's parameters; None is the library's default (``ReplayConfig``'s)."""

    logs: tuple[Path, ...]  #: logs pack wrote, or a robot's own recordings
    model: Path  #: a model file of ``streamplace train``
    threshold: float | None = None  #: accept a frame whose largest posterior reaches this
    transitions: TransitionKind | None = None  #: learned by train, or a uniform stay
    stay: float | None = None  #: per-frame stay probability (given: ``transitions`` "stay")
    temperature: float | None = None  #: None: the model's calibrated one
    prior_exponent: float | None = None  #: None: the model's calibrated one
    observation: str = "model"  #: the one train fitted ("model"), or the plain HMM ("hmm")
    lag: float | None = None  #: seconds of later frames each fixed-lag answer waits for
    smooth: bool = False  #: forward-backward and Viterbi at the end of each drive
    odometry: bool | None = None  #: a robot that has not moved does not change room
    #: localize on the model's map of the drive's lab (where it has one, and the log odometry)
    localize: bool = True
    particles: int | None = None  #: the localization's particles (None: its default)
    islands: int | None = None  #: the localization's independent filters (None: its default)
    rate: float | None = None  #: 1.0: recorded speed; None: as fast as possible
    start: float | None = None  #: seconds from each log's first frame
    end: float | None = None  #: seconds from each log's first frame
    max_frames: int | None = None  #: at most this many frames in all
    image_topic: str | None = None  #: a log's camera topic, or a recording's image topic
    labels: Path | None = None  #: a recording's ROOMS.csv
    pose_topic: str | None = None
    odom_topic: str | None = None
    label_topic: str | None = None
    time: str | None = None  #: a recording's frame time: "log" or "header"
    lab: str | None = None
    sequence: str | None = None
    batch: int | None = None  #: frames per DBN batch
    out: Path | None = None  #: the results MCAP log
    rrd: Path | None = None  #: the Rerun recording as a file
    spawn: bool = False  #: ... streamed to a viewer started here
    connect: str | None = None  #: ... streamed to a running viewer
    rooms_out: Path | None = None  #: the drive's Viterbi rooms as ROOMS.csv intervals
    jobs: int | None = None  #: local worker processes (None: ``Parallel``'s, serial)
    scheduler: str | None = None  #: the Dask scheduler whose workers replay the logs
    as_json: bool = False  #: the summary as JSON
    force: bool = False  #: replace existing outputs (never an input, a link or a device)
    progress: bool | None = None  #: a progress bar (None: on a TTY)

    def __post_init__(self) -> None:
        if self.stay is not None and self.transitions != "stay":
            raise UsageError(
                "{stay} has no effect without {transitions} stay", "stay", "transitions"
            )
        for name in ("particles", "islands"):
            if getattr(self, name) is not None and not self.localize:
                raise UsageError(f"{{{name}}} has no effect with --no-localize", name)

    def config(self) -> ReplayConfig:
        """The library's settings of this replay (it refuses those out of range)."""
        from streamplace.replay import ReplayConfig
        from streamplace.temporal.localization import LocalizationConfig
        from streamplace.temporal.observation import HMM

        given = {
            name: getattr(self, name)
            for name in _LIBRARY_DEFAULTS
            if getattr(self, name) is not None
        }
        return ReplayConfig(
            **given,
            temperature=self.temperature,
            prior_exponent=self.prior_exponent,
            smooth=self.smooth,
            rate=self.rate,
            image_topic=self.image_topic or IMAGE_TOPIC,
            observation=HMM() if self.observation == "hmm" else None,  # None: the model's
            localization=LocalizationConfig(**self._localization()) if self.localize else None,
            recording=self._recording(),
        )

    def _localization(self) -> dict[str, int]:
        given = {"particles": self.particles, "islands": self.islands}
        return {name: value for name, value in given.items() if value is not None}

    def _recording(self) -> ImportConfig:
        """How the robot's own recordings among the logs are read: the recording options
        given, refused when no log is a recording (:func:`~.options.recording_config`)."""
        from streamplace.bags.importer import ImportConfig

        given = {k: getattr(self, k) for k in RECORDING_OPTIONS if getattr(self, k) is not None}
        read_as = recording_config(self.logs, given, "replay") if given else ImportConfig()
        return replace(read_as, image_topic=self.image_topic)

    def outputs(self) -> ReplayOutputs:
        """Where this replay writes; the Rerun opener (and so rerun-sdk, slow to import)
        only when a Rerun output is asked for."""
        from streamplace.replay import ReplayOutputs

        outputs = ReplayOutputs(
            out=self.out,
            rrd=self.rrd,
            spawn=self.spawn,
            connect=self.connect,
            rooms_out=self.rooms_out,
            force=self.force,
        )
        if not outputs.rerun:
            return outputs
        from streamplace.viewer import open_rerun

        return replace(outputs, open_rerun=open_rerun)


class _Progress:
    """The progress bar, a sink: shown from the replay's start, its total the frames the
    logs state unless a time clip makes that unknown (it then counts without one); each
    warning is said above it."""

    def __init__(self, show: bool, clip: Clip) -> None:
        self.show = show
        self.clip = clip
        self.bar: tqdm[Any] | None = None

    def __enter__(self) -> _Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()

    def warn(self, text: str) -> None:
        if self.bar is not None:
            self.bar.clear()
        click.echo(f"streamplace: warning: {text}", err=True)

    def start(self, info: ReplayInfo) -> None:
        from tqdm import tqdm

        total = info.frames
        if self.clip.start is not None or self.clip.end is not None:
            total = None
        elif total is not None and self.clip.max_frames is not None:
            total = min(total, self.clip.max_frames)
        self.bar = tqdm(
            total=total, desc="replay", unit="frame", disable=not self.show, file=sys.stderr
        )

    def frame(self, result: FrameResult) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def lagged(self, result: LaggedResult) -> None:
        pass

    def smoothed(self, result: SmoothedResult) -> None:
        pass

    def finish(self, summary: dict[str, object]) -> None:
        pass


def run_replay_command(request: ReplayRequest) -> int:
    """The ``replay`` command as a function: replay as ``request`` asks, print the
    summary (a table, or JSON) and each file written; 0, or the exit code of the error it
    reports. Every output is checked before the first frame (:mod:`streamplace.replay.outputs`);
    with ``jobs`` or ``scheduler`` every output is the serial replay's."""
    from streamplace.replay import Clip, Parallel
    from streamplace.replay.pipeline import ReplayRun, replay

    def body() -> int:
        config = request.config()
        clip = Clip(request.start, request.end, request.max_frames)
        show = sys.stderr.isatty() if request.progress is None else request.progress
        with _Progress(show, clip) as progress:
            run = ReplayRun(
                parallel=Parallel(scheduler=request.scheduler)
                if request.jobs is None
                else Parallel(request.jobs, request.scheduler),
                images=False,  # only Rerun shows the frames' images
                on_warning=progress.warn,
            )
            outputs = request.outputs()
            report = replay(
                request.logs, request.model, [progress], config, clip, outputs=outputs, run=run
            )
        figures = report.figures
        click.echo(
            json.dumps(figures, indent=2, sort_keys=True)
            if request.as_json
            else format_figures(figures)
        )
        for written in (request.out, request.rrd, request.rooms_out):
            if written is not None:
                click.echo(f"wrote {written}", err=True)
        return 0

    return guarded(body, replay_command)


@click.command("replay")
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--model", required=True, type=click.Path(path_type=Path), help="The model file.")
@click.option(
    "--threshold",
    type=float,
    default=_default("threshold"),
    show_default=True,
    help=f"Accept a frame when its largest posterior reaches this (thesis: {REJECT_THRESHOLD}).",
)
@click.option(
    "--transitions",
    type=TransitionChoice(),
    default=_default("transitions"),
    show_default=True,
    help="Room transitions learned by train, or a uniform stay.",
)
@click.option(
    "--stay",
    type=float,
    default=_default("stay"),
    show_default=True,
    help="Probability of staying in the room per frame, for --transitions stay.",
)
@click.option(
    "--temperature",
    type=float,
    default=None,
    help="Likelihood temperature (default: the model's calibrated one).",
)
@click.option(
    "--prior-exponent",
    type=float,
    default=None,
    help="Divide the tempered posterior by the class prior to this power, 0 to 1 "
    "(default: the model's calibrated one).",
)
@click.option(
    "--observation",
    type=click.Choice(["model", "hmm"]),
    default=FieldDefault.of(ReplayRequest, "observation"),
    show_default=True,
    help="The filter's observation model: the one train fitted and stored in the model "
    "file, or the plain HMM (each frame independent evidence), with its own fitted T and b.",
)
@click.option(
    "--lag",
    type=float,
    default=_default("lag"),
    show_default=True,
    help="Fixed-lag smoother: seconds of later frames each decision waits for.",
)
@click.option("--smooth", is_flag=True, help="Also forward-backward smoothing and Viterbi.")
@click.option(
    "--localize/--no-localize",
    default=True,
    show_default=True,
    help="Where the model holds a map of the drive's lab (the training logs' map poses) and "
    "the log has wheel odometry, read the room off the map where Monte Carlo localization "
    "puts the robot; else, or with --no-localize, filter over rooms alone.",
)
@click.option("--particles", type=int, help="Particles per island (default: 3000).")
@click.option("--islands", type=int, help="The localization's independent filters (default: 3).")
@click.option(
    "--odometry/--no-odometry",
    default=_default("odometry"),
    show_default=True,
    help="A robot that has not moved (by /robot/odom) does not change room.",
)
@click.option(
    "--rate",
    type=float,
    default=None,
    help="Replay speed: 1.0 is recorded speed (default: as fast as possible).",
)
@click.option("--start", type=float, help="Seconds from each log's first frame to start at.")
@click.option("--end", type=float, help="Seconds from each log's first frame to stop at.")
@click.option("--max-frames", type=int, help="At most this many frames in all.")
@click.option(
    "--image-topic",
    type=str,
    default=None,
    help=f"Camera topic  [default: {IMAGE_TOPIC} in a log, a recording's only image topic]",
)
@recording_options
@click.option(
    "--batch", type=int, default=_default("batch"), show_default=True, help="Frames per DBN batch."
)
@output_option(
    "--out", name="out", type=click.Path(path_type=Path), help="Write a results MCAP log."
)
@click.option(
    "--rrd", type=click.Path(path_type=Path), help="Write the Rerun timeline to this .rrd file."
)
@click.option("--spawn", is_flag=True, help="Open a Rerun viewer and stream the replay to it.")
@click.option(
    "--connect",
    metavar="URL",
    help="Stream the replay to a running Rerun viewer (e.g. rerun+http://127.0.0.1:9876/proxy).",
)
@click.option(
    "--rooms-out",
    type=click.Path(path_type=Path),
    help="Write the drive's Viterbi rooms as ROOMS.csv intervals (with --smooth; one log), "
    "to correct and give to pack --labels.",
)
@click.option(
    "--jobs",
    type=int,
    default=FieldDefault("streamplace.replay", "Parallel", "jobs"),
    show_default=True,
    help="Replay the logs in this many worker processes (the outputs are the serial ones).",
)
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    help="Replay the logs on the workers of the Dask scheduler at ADDRESS (tcp://HOST:PORT; "
    "needs streamplace[cluster]), instead of --jobs.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option(
    "--force",
    is_flag=True,
    help="Overwrite existing output files (never an input, a link or a device).",
)
@click.option("--progress/--no-progress", default=None, help="Progress bar (default: on a TTY).")
def replay_command(**options: Any) -> None:
    """Replay LOGS frame by frame through MODEL, the rejection and the Bayes filter.

    Each of LOGS is a log that pack wrote or a robot's own recording, read directly: a
    rosbag2 folder or .mcap/.db3, a ROS 1 .bag, or a Foxglove MCAP (its frames are those
    pack would write from it, labelled by --labels or --label-topic)."""
    ctx = click.get_current_context()
    for name in (*_LIBRARY_DEFAULTS, "jobs"):  # not given: the library's (the help shows it)
        if ctx.get_parameter_source(name) is not ParameterSource.COMMANDLINE:
            options[name] = None
    setup_torch()
    invoke(run_replay_command, ReplayRequest, options)
