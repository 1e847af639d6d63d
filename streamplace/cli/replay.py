"""``streamplace replay``: logs through the classifier and the Bayes filter, frame by frame."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from streamplace.atomic import guard_outputs
from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.cli.options import (
    RECORDING_OPTIONS,
    FieldDefault,
    output_option,
    recording_config,
    recording_options,
)
from streamplace.cli.process import setup_torch
from streamplace.console import guarded
from streamplace.errors import UsageError
from streamplace.logs import IMAGE_TOPIC

if TYPE_CHECKING:
    from tqdm import tqdm

    from streamplace.replay import Clip, FrameResult, LaggedResult, ReplayInfo, SmoothedResult


def _default(field: str) -> FieldDefault:
    """``ReplayConfig``'s default of ``field``."""
    return FieldDefault("streamplace.replay", "ReplayConfig", field)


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


def _rooms_out(path: Path, inputs: Sequence[Any], config: Any, force: bool) -> Any:
    """The ``--rooms-out`` sink (:func:`_check_rooms_out` checked it takes the inputs)."""
    from streamplace.atomic import check_output
    from streamplace.bags.importer import IMPORT_METADATA
    from streamplace.logs import SEQUENCE_METADATA
    from streamplace.replay import RecordingInput
    from streamplace.replay.roomsout import RoomsOut

    source = inputs[0]
    check_output(path, force=force, inputs=[source.path])
    if isinstance(source, RecordingInput):  # ROOMS.csv counts from its first message
        first: int | None = source.recording.start_ns
        part = source.recording.part
    else:
        records = source.metadata
        start = dict(records).get(IMPORT_METADATA, {}).get("start_ns", "")
        parts = {doc.get("part", "") for name, doc in records if name == SEQUENCE_METADATA}
        part = parts.pop() if len(parts) == 1 else ""
        first = int(start) if start.isdigit() else None
    return RoomsOut(path, force=force, start_ns=first, part=part)


def _check_rooms_out(path: Path, logs: Sequence[Path], config: Any) -> None:
    """``--rooms-out`` takes one input (one drive), with ``--smooth``."""
    if len(logs) != 1:
        raise UsageError(f"--rooms-out {path}: takes one log (one drive), not {len(logs)}")
    if not config.smooth:
        raise UsageError(f"--rooms-out {path}: writes the Viterbi rooms: give --smooth too")


def _open_inputs(logs: Sequence[Path], image_topic: str | None, given: dict[str, Any]) -> list[Any]:
    """The replay's inputs, opened (:func:`~streamplace.replay.open_input`): each recording
    read as ``given`` (the recording options given) and ``image_topic`` say. The recording
    options are refused when no input is a recording, and ``--labels`` (one drive's rooms)
    with more than one."""
    from dataclasses import replace

    from streamplace.replay import check_distinct, open_input

    check_distinct(logs)
    config = replace(recording_config(logs, given, "replay"), image_topic=image_topic)
    return [open_input(Path(p), config) for p in logs]


class _BarTotal:
    """A sink that gives the progress bar its total: the frames the logs state, unless a
    time clip makes that unknown (the bar then counts without one)."""

    def __init__(self, bar: tqdm[Any], clip: Clip) -> None:
        self.bar = bar
        self.clip = clip

    def start(self, info: ReplayInfo) -> None:
        if info.frames is None or self.clip.start is not None or self.clip.end is not None:
            return
        total = info.frames
        if self.clip.max_frames is not None:
            total = min(total, self.clip.max_frames)
        self.bar.total = total
        self.bar.refresh()

    def frame(self, result: FrameResult) -> None:
        pass

    def lagged(self, result: LaggedResult) -> None:
        pass

    def smoothed(self, result: SmoothedResult) -> None:
        pass

    def finish(self, summary: dict[str, object]) -> None:
        pass


def run_replay_command(
    logs: Sequence[Path],
    model: Path,
    *,
    out: Path | None = None,
    as_json: bool = False,
    force: bool = False,
    progress: bool | None = None,
    rrd: Path | None = None,
    spawn: bool = False,
    connect: str | None = None,
    rooms_out: Path | None = None,
    recording: dict[str, Any] | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    **settings: Any,
) -> int:
    """The ``replay`` command as a function: 0 on success, else the error's exit code.

    ``recording``: the recording options given (:data:`~.options.RECORDING_OPTIONS`), for
    the inputs that are a robot's own recordings. ``rrd``, ``spawn`` and ``connect`` send
    the replay to Rerun (a file, a viewer it opens, a running viewer); each is checked
    before the first frame. ``jobs`` and ``scheduler``: the logs replayed in parallel, by
    local worker processes or the workers of a Dask cluster (:mod:`streamplace.replay.parallel`);
    every output is the serial replay's."""
    from contextlib import nullcontext

    from tqdm import tqdm

    from streamplace.replay import Clip, Parallel, ReplayConfig, Sink, run_replay

    def body() -> int:
        parallel = Parallel(jobs, scheduler)
        given = {k: v for k, v in (recording or {}).items() if v is not None}
        labels = [given["labels"]] if "labels" in given else []
        outputs = {"-o": out, "--rrd": rrd, "--rooms-out": rooms_out}
        guard_outputs(outputs, [*logs, model, *labels])
        image_topic = settings.pop("image_topic", None)
        clip = Clip(
            settings.pop("start", None), settings.pop("end", None), settings.pop("max_frames", None)
        )
        if settings.get("observation") == "hmm":
            from streamplace.temporal.observation import HMM

            settings["observation"] = HMM()
        elif settings.get("observation") in ("model", None):
            settings["observation"] = None
        config = ReplayConfig(**settings, image_topic=image_topic or IMAGE_TOPIC)
        parallel.check(config)
        if rooms_out is not None:
            _check_rooms_out(rooms_out, logs, config)
        inputs = _open_inputs(logs, image_topic, given)
        show = sys.stderr.isatty() if progress is None else progress
        bar = tqdm(desc="replay", unit="frame", disable=not show, file=sys.stderr)

        def warn(text: str) -> None:
            bar.clear()
            click.echo(f"streamplace: warning: {text}", err=True)

        sinks: list[Sink] = []
        viewer: Any = nullcontext()
        rerun = rrd is not None or spawn or connect is not None
        if rerun:
            from streamplace.viewer import RerunOutputs, RerunSink

            where = RerunOutputs(
                rrd=rrd, spawn=spawn, connect=connect, force=force, inputs=(*logs, model, *labels)
            )
            viewer = RerunSink(where, on_warning=warn)
            sinks.append(viewer)
        sinks.append(_BarTotal(bar, clip))
        if rooms_out is not None:
            sinks.append(_rooms_out(rooms_out, inputs, config, force))

        with viewer, bar:
            _, figures = run_replay(
                inputs,
                model,
                config,
                clip,
                out=out,
                force=force,
                sinks=sinks,
                on_frame=lambda _: bar.update(1),
                on_warning=warn,
                parallel=parallel,
                images=rerun,  # only Rerun shows the frames' images
            )
        click.echo(
            json.dumps(figures, indent=2, sort_keys=True) if as_json else format_figures(figures)
        )
        if out is not None:
            click.echo(f"wrote {out}", err=True)
        if rrd is not None:
            click.echo(f"wrote {rrd}", err=True)
        if rooms_out is not None:
            click.echo(f"wrote {rooms_out}", err=True)
        return 0

    return guarded(body)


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
    type=click.Choice(["learned", "stay"]),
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
    default="model",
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
    "--odometry/--no-odometry",
    default=True,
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
    default=1,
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
def replay_command(
    logs: tuple[Path, ...],
    model: Path,
    out: Path | None,
    as_json: bool,
    force: bool,
    progress: bool | None,
    rrd: Path | None,
    spawn: bool,
    connect: str | None,
    rooms_out: Path | None,
    **settings: Any,
) -> None:
    """Replay LOGS frame by frame through MODEL, the rejection and the Bayes filter.

    Each of LOGS is a log that pack wrote or a robot's own recording, read directly: a
    rosbag2 folder or .mcap/.db3, a ROS 1 .bag, or a Foxglove MCAP (its frames are those
    pack would write from it, labelled by --labels or --label-topic)."""
    recording = {k: settings.pop(k) for k in RECORDING_OPTIONS}
    given = click.get_current_context().get_parameter_source("stay")
    if given is click.core.ParameterSource.COMMANDLINE and settings.get("transitions") != "stay":
        click.echo("streamplace: --stay has no effect without --transitions stay", err=True)
        sys.exit(2)
    setup_torch()
    sys.exit(
        run_replay_command(
            logs,
            model,
            out=out,
            as_json=as_json,
            force=force,
            progress=progress,
            rrd=rrd,
            spawn=spawn,
            connect=connect,
            rooms_out=rooms_out,
            recording=recording,
            **settings,
        )
    )
