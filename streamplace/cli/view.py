"""``streamplace view``: the Rerun timeline of a replay, from its results log."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from streamplace.atomic import guard_outputs
from streamplace.cli.options import output_option
from streamplace.cli.request import invoke
from streamplace.console import guarded, say


@dataclass(frozen=True)
class ViewRequest:
    """``streamplace view``: the Rerun timeline of a replay's results log, written to
    ``rrd``, sent to a spawned viewer, or to a running one at ``connect``."""

    inputs: tuple[Path, ...]  #: the results log, after its input logs if given
    rrd: Path | None = None  #: the .rrd file to write
    spawn: bool = False  #: open a Rerun viewer and send the timeline to it
    connect: str | None = None  #: a running Rerun viewer's address
    force: bool = False  #: replace an existing ``rrd`` (never an input, a link or a device)


def run_view(request: ViewRequest) -> int:
    """The ``view`` command as a function: 0 on success, else the error's exit code."""
    from streamplace.viewer import RerunOutputs, view

    rrd = request.rrd

    def body() -> int:
        guard_outputs({"rrd": rrd}, request.inputs)
        report = view(
            request.inputs,
            RerunOutputs(
                rrd=rrd, spawn=request.spawn, connect=request.connect, force=request.force
            ),
            on_warning=lambda text: say(f"warning: {text}"),
        )
        click.echo(f"{report.frames} frames from {', '.join(map(str, report.logs))}", err=True)
        if rrd is not None:
            click.echo(f"wrote {rrd}", err=True)
        return 0

    return guarded(body, view_command)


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
def view_command(**options: Any) -> None:
    """Build the Rerun timeline of a replay from RESULTS.mcap (replay -o), without
    running the model again. Its input logs are found where the replay read them, or
    beside the results; or give them first: view LOG.mcap... RESULTS.mcap."""
    invoke(run_view, ViewRequest, options)
