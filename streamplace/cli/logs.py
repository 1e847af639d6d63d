"""``streamplace pack`` and ``streamplace info``: COLD folders into MCAP logs, and their summary."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from streamplace.cli.options import FilePath, RecordingFields, fields, recording_options
from streamplace.cli.request import invoke
from streamplace.console import flag, guarded
from streamplace.errors import UsageError


class _Seconds(click.ParamType):  # type: ignore[type-arg]  # generic only from click 8.2
    """Seconds of a clip: a finite number, not negative (nan and inf are option errors)."""

    name = "seconds"

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> float:
        try:
            seconds = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number of seconds", param, ctx)
        if not math.isfinite(seconds) or seconds < 0:
            self.fail(f"{value} is not a finite, non-negative number of seconds", param, ctx)
        return seconds


_SECONDS = _Seconds()
#: The largest count an option takes: beyond it, a number is a typo, not a request.
_MAX_COUNT = 2**31 - 1


@dataclass(frozen=True)
class PackRequest(RecordingFields):
    """``streamplace pack``: COLD sequence folders ``seq_dirs`` (COLD's layout, Ullah et al.
    2007), or a robot's own recording read by the recording fields, into the MCAP log
    ``output``; the clip is each sequence's (a recording's: from its first message)."""

    seq_dirs: tuple[Path, ...]  #: COLD sequence folders, in order, or a recording
    output: Path  #: the MCAP log to write
    start: float | None = None  #: seconds from the first frame to start at (None: there)
    end: float | None = None  #: seconds from the first frame to stop at (None: the last)
    max_frames: int | None = None  #: at most this many frames per sequence (None: all)
    skip_missing: bool = False  #: skip images places.lst lists but std_cam lacks
    force: bool = False  #: replace an existing ``output`` (never an input, a link or a device)
    progress: bool | None = None  #: a progress bar (None: when stderr is a terminal)


def run_pack(request: PackRequest) -> int:
    """``pack``: 0, or the exit code of the error it reports."""

    def body() -> int:
        from streamplace.bags.kinds import is_recording
        from streamplace.logs.pack import SequenceClip, pack

        given = request.recording()
        if request.seq_dirs and is_recording(request.seq_dirs[0]):
            return _pack_recording(request, given)
        if given:
            raise UsageError(
                f"{request.seq_dirs[0]}: a COLD folder; {fields(given)} apply to a recording only",
                *sorted(given),
            )

        report = pack(
            request.seq_dirs,
            request.output,
            clip=SequenceClip(request.start, request.end, request.max_frames),
            skip_missing=request.skip_missing,
            force=request.force,
            progress=request.progress,
        )
        click.echo(
            f"packed {report.frames} frames of {report.sequences} sequence(s) into "
            f"{report.output} ({report.bytes / 1e6:.1f} MB)"
        )
        if report.skipped_missing:
            click.echo(f"skipped {report.skipped_missing} missing image(s)", err=True)
        return 0

    return guarded(body, pack_command)


def _pack_recording(request: PackRequest, given: dict[str, Any]) -> int:
    from streamplace.bags.frames import join_notes
    from streamplace.bags.importer import ImportConfig, import_recording

    config = ImportConfig(
        start=request.start, end=request.end, max_frames=request.max_frames, **given
    )
    show = sys.stderr.isatty() if request.progress is None else request.progress
    report = import_recording(
        request.seq_dirs, request.output, config, force=request.force, progress=show
    )
    t = report.topics
    named = (("images", t.image), ("pose", t.pose), ("odometry", t.odom), ("labels", t.label))
    used = ", ".join(f"{what} {topic}" for what, topic in named if topic is not None)
    click.echo(
        f"packed {report.frames} frames ({report.labelled} labelled; {used}) into "
        f"{report.output} ({report.bytes / 1e6:.1f} MB)"
    )
    notes = join_notes(report.counts)
    for line in notes:
        click.echo(f"streamplace: {line}", err=True)
    return 0


@click.command("pack")
@click.argument("seq_dirs", nargs=-1, required=True, type=FilePath())
@click.option("-o", "--output", required=True, type=FilePath(), help="The MCAP log to write.")
@click.option(
    "--start",
    type=_SECONDS,
    help="Seconds from each sequence's first frame to start at.",
)
@click.option("--end", type=_SECONDS, help="Seconds from each sequence's first frame to stop at.")
@click.option(
    "--max-frames",
    type=click.IntRange(min=1, max=_MAX_COUNT),
    help="At most this many frames per sequence.",
)
@click.option(
    "--skip-missing",
    is_flag=True,
    help="Skip images that places.lst lists but std_cam lacks, and report how many.",
)
@click.option(
    "--force",
    is_flag=True,
    help="Overwrite an existing output file (never an input, a link or a device).",
)
@click.option("--image-topic", help="A recording's camera topic (default: its only image topic).")
@recording_options
def pack_command(**options: Any) -> None:
    """Pack COLD sequence folders SEQ_DIRS (in order) into one MCAP log, or a robot's own
    recording: a rosbag2 folder or .mcap/.db3, ROS 1 .bag files, or a Foxglove MCAP
    (--start/--end then count from its first message)."""
    invoke(run_pack, PackRequest, options)


@dataclass(frozen=True)
class InfoRequest:
    """``streamplace info``: the summary of one MCAP log, or of a robot's recording."""

    log: Path  #: a streamplace log, or a robot's recording
    as_json: bool = False  #: machine-readable JSON instead of text
    recover: bool = False  #: read what a truncated or damaged log still holds


def run_info(request: InfoRequest) -> int:
    """``info``: the summary printed; 0, or the exit code of the error it reports."""

    def body() -> int:
        from streamplace.bags.kinds import is_recording
        from streamplace.logs.info import format_summary, summarize

        if is_recording(request.log):
            from streamplace.bags.inspect import format_recording, inspect_recording

            # The fields the summary names (the image topic to give, the label options) are
            # written as pack's flags: pack is the command that reads a recording with them
            # (it imports what info says it would read); replay and train share the recording
            # options, but replay's --image-topic is also a streamplace log's camera topic.
            def named(field: str) -> str:
                return flag(field, pack_command)

            found = inspect_recording([request.log])
            click.echo(found.to_json(named) if request.as_json else format_recording(found, named))
            return 0

        summary = summarize(request.log, recover=request.recover)
        click.echo(summary.to_json() if request.as_json else format_summary(summary))
        return 0

    return guarded(body, info_command)


@click.command("info")
@click.argument("log", type=FilePath())
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
@click.option("--recover", is_flag=True, help="Read what a truncated or damaged log still holds.")
def info_command(**options: Any) -> None:
    """Summarize an MCAP log: topics, counts, duration, rate, gaps, labels, metadata; or a
    robot's recording: every topic's type, count, rate and time span, and the topics
    streamplace would read."""
    invoke(run_info, InfoRequest, options)
