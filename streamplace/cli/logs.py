"""``streamplace pack`` and ``streamplace info``: COLD folders into MCAP logs, and their summary."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import click

from streamplace.cli.options import FilePath, recording_options
from streamplace.console import guarded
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


def run_pack(
    seq_dirs: Sequence[Path],
    output: Path,
    *,
    start: float | None = None,
    end: float | None = None,
    max_frames: int | None = None,
    skip_missing: bool = False,
    force: bool = False,
    progress: bool | None = None,
    recording: dict[str, Any] | None = None,
) -> int:
    """``pack``: COLD folders, or a robot's own recording (``recording``: the options of
    :class:`~streamplace.bags.importer.ImportConfig` given)."""

    def body() -> int:
        from streamplace.bags.source import is_recording
        from streamplace.logs.pack import Clip, pack

        given = {k: v for k, v in (recording or {}).items() if v is not None}
        if seq_dirs and is_recording(seq_dirs[0]):
            clip = (start, end, max_frames)
            return _pack_recording(seq_dirs, output, clip, force, progress, given)
        if given:
            flags = ", ".join("--" + k.replace("_", "-") for k in sorted(given))
            raise UsageError(f"{seq_dirs[0]}: a COLD folder; {flags} apply to a recording only")

        report = pack(
            seq_dirs,
            output,
            clip=Clip(start, end, max_frames),
            skip_missing=skip_missing,
            force=force,
            progress=progress,
        )
        click.echo(
            f"packed {report.frames} frames of {report.sequences} sequence(s) into "
            f"{report.output} ({report.bytes / 1e6:.1f} MB)"
        )
        if report.skipped_missing:
            click.echo(f"skipped {report.skipped_missing} missing image(s)", err=True)
        return 0

    return guarded(body)


def _pack_recording(
    paths: Sequence[Path],
    output: Path,
    clip: tuple[float | None, float | None, int | None],
    force: bool,
    progress: bool | None,
    given: dict[str, Any],
) -> int:
    from streamplace.bags.frames import join_notes
    from streamplace.bags.importer import ImportConfig, import_recording

    start, end, max_frames = clip
    config = ImportConfig(start=start, end=end, max_frames=max_frames, **given)
    show = sys.stderr.isatty() if progress is None else progress
    report = import_recording(paths, output, config, force=force, progress=show)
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
def pack_command(
    seq_dirs: tuple[Path, ...],
    output: Path,
    start: float | None,
    end: float | None,
    max_frames: int | None,
    skip_missing: bool,
    force: bool,
    **recording: Any,
) -> None:
    """Pack COLD sequence folders SEQ_DIRS (in order) into one MCAP log, or a robot's own
    recording: a rosbag2 folder or .mcap/.db3, ROS 1 .bag files, or a Foxglove MCAP
    (--start/--end then count from its first message)."""
    sys.exit(
        run_pack(
            seq_dirs,
            output,
            start=start,
            end=end,
            max_frames=max_frames,
            skip_missing=skip_missing,
            force=force,
            recording=recording,
        )
    )


def run_info(log: Path, *, as_json: bool = False, recover: bool = False) -> int:
    def body() -> int:
        from streamplace.bags.source import is_recording
        from streamplace.logs.info import format_summary, summarize

        if is_recording(log):
            from streamplace.bags.inspect import format_recording, inspect_recording

            found = inspect_recording([log])
            click.echo(found.to_json() if as_json else format_recording(found))
            return 0

        summary = summarize(log, recover=recover)
        click.echo(summary.to_json() if as_json else format_summary(summary))
        return 0

    return guarded(body)


@click.command("info")
@click.argument("log", type=FilePath())
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
@click.option("--recover", is_flag=True, help="Read what a truncated or damaged log still holds.")
def info_command(log: Path, as_json: bool, recover: bool) -> None:
    """Summarize an MCAP log: topics, counts, duration, rate, gaps, labels, metadata; or a
    robot's recording: every topic's type, count, rate and time span, and the topics
    streamplace would read."""
    sys.exit(run_info(log, as_json=as_json, recover=recover))
