"""``streamplace view``: the Rerun timeline of a replay, from its results log."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import click

from streamplace.atomic import guard_outputs
from streamplace.cli.options import output_option
from streamplace.console import guarded, say


def run_view(
    inputs: Sequence[Path],
    *,
    rrd: Path | None = None,
    spawn: bool = False,
    connect: str | None = None,
    force: bool = False,
) -> int:
    """The ``view`` command as a function: 0 on success, else the error's exit code."""
    from streamplace.viewer import RerunOutputs, view

    def body() -> int:
        guard_outputs({"-o": rrd}, inputs)
        report = view(
            inputs,
            RerunOutputs(rrd=rrd, spawn=spawn, connect=connect, force=force),
            on_warning=lambda text: say(f"warning: {text}"),
        )
        click.echo(f"{report.frames} frames from {', '.join(map(str, report.logs))}", err=True)
        if rrd is not None:
            click.echo(f"wrote {rrd}", err=True)
        return 0

    return guarded(body)


@click.command("view")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@output_option(
    "--rrd",
    name="rrd",
    type=click.Path(path_type=Path),
    help="Write the Rerun timeline to this file.",
)
@click.option("--spawn", is_flag=True, help="Open a Rerun viewer and send the timeline to it.")
@click.option(
    "--connect",
    metavar="URL",
    help="Send the timeline to a running Rerun viewer (e.g. rerun+http://127.0.0.1:9876/proxy).",
)
@click.option(
    "--force",
    is_flag=True,
    help="Overwrite an existing .rrd file (never an input, a link or a device).",
)
def view_command(
    inputs: tuple[Path, ...], rrd: Path | None, spawn: bool, connect: str | None, force: bool
) -> None:
    """Build the Rerun timeline of a replay from RESULTS.mcap (replay -o), without
    running the model again. Its input logs are found where the replay read them, or
    beside the results; or give them first: view LOG.mcap... RESULTS.mcap."""
    sys.exit(run_view(inputs, rrd=rrd, spawn=spawn, connect=connect, force=force))
