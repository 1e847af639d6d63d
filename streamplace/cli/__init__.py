"""The ``streamplace`` command.

Each subcommand is a thin click wrapper around a plain ``run_*`` function that returns an
exit code and is tested directly. Errors of the :class:`StreamplaceError` family become one
line on stderr (``streamplace: <file>: <what is wrong>``) and a non-zero exit, never a
traceback.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import click

from streamplace import __version__
from streamplace.console import guarded
from streamplace.errors import UsageError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="streamplace")
def main() -> None:
    """Robot semantic place recognition on logged image streams (COLD, MCAP, Rerun)."""


# ----------------------------------------------------------------------------- pack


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
    from streamplace.logs.pack import Clip, pack

    def body() -> int:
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


@main.command("pack")
@click.argument("seq_dirs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "-o", "--output", required=True, type=click.Path(path_type=Path), help="The MCAP log to write."
)
@click.option("--start", type=float, help="Seconds from each sequence's first frame to start at.")
@click.option("--end", type=float, help="Seconds from each sequence's first frame to stop at.")
@click.option("--max-frames", type=int, help="At most this many frames per sequence.")
@click.option(
    "--skip-missing",
    is_flag=True,
    help="Skip images that places.lst lists but std_cam lacks, and report how many.",
)
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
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


# ----------------------------------------------------------------------------- info


def run_info(log: Path, *, as_json: bool = False, recover: bool = False) -> int:
    from streamplace.logs.info import format_summary, summarize

    def body() -> int:
        summary = summarize(log, recover=recover)
        click.echo(summary.to_json() if as_json else format_summary(summary))
        return 0

    return guarded(body)


@main.command("info")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
@click.option("--recover", is_flag=True, help="Read what a truncated or damaged log still holds.")
def info_command(log: Path, as_json: bool, recover: bool) -> None:
    """Summarize an MCAP log: topics, counts, duration, rate, gaps, labels, metadata."""
    sys.exit(run_info(log, as_json=as_json, recover=recover))


# --- commands from other modules are registered below, one line each ---


@main.command("demo")
@click.option(
    "--workdir",
    type=click.Path(path_type=Path),
    default=Path("streamplace-demo"),
    show_default=True,
    help="Where the demo writes its data, logs and reports.",
)
def demo_command(workdir: Path) -> None:
    """Run the main job end to end on the embedded default."""
    import torch

    from streamplace.demo import run_demo

    torch.set_flush_denormal(True)  # process-wide, once: subnormals slow CD (streamplace.classifier.train)

    def body() -> int:
        try:
            workdir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"{workdir}: cannot make the work folder: {exc.strerror}") from None
        return run_demo(workdir)

    sys.exit(guarded(body))


def _register() -> None:
    from streamplace.classifier.train import filters_command, train_command
    from streamplace.twin.job import render_command

    main.add_command(render_command)
    main.add_command(train_command)
    main.add_command(filters_command)


_register()
