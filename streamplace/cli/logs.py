"""``streamplace pack`` and ``streamplace info``: COLD folders into MCAP logs, and their summary."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path

import click

from streamplace.cli.options import FilePath
from streamplace.console import guarded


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
) -> int:
    def body() -> int:
        from streamplace.logs.pack import Clip, pack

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
def pack_command(
    seq_dirs: tuple[Path, ...],
    output: Path,
    start: float | None,
    end: float | None,
    max_frames: int | None,
    skip_missing: bool,
    force: bool,
) -> None:
    """Pack COLD sequence folders SEQ_DIRS (in order) into one MCAP log."""
    sys.exit(
        run_pack(
            seq_dirs,
            output,
            start=start,
            end=end,
            max_frames=max_frames,
            skip_missing=skip_missing,
            force=force,
        )
    )


def run_info(log: Path, *, as_json: bool = False, recover: bool = False) -> int:
    def body() -> int:
        from streamplace.logs.info import format_summary, summarize

        summary = summarize(log, recover=recover)
        click.echo(summary.to_json() if as_json else format_summary(summary))
        return 0

    return guarded(body)


@click.command("info")
@click.argument("log", type=FilePath())
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
@click.option("--recover", is_flag=True, help="Read what a truncated or damaged log still holds.")
def info_command(log: Path, as_json: bool, recover: bool) -> None:
    """Summarize an MCAP log: topics, counts, duration, rate, gaps, labels, metadata."""
    sys.exit(run_info(log, as_json=as_json, recover=recover))
