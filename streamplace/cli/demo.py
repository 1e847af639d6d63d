"""``streamplace demo``: the main job end to end on the embedded default."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from streamplace.cli.process import setup_torch
from streamplace.console import guarded


@click.command("demo")
@click.option(
    "--workdir",
    type=click.Path(path_type=Path),
    default=Path("streamplace-demo"),
    show_default=True,
    help="Where the demo writes its data, logs and reports: a new or empty folder, or one "
    "an earlier demo made.",
)
@click.option(
    "--force",
    is_flag=True,
    help="Use a folder the demo did not make; no file the demo did not write is replaced.",
)
def demo_command(workdir: Path, force: bool) -> None:
    """Run the main job end to end on the embedded default."""
    from streamplace.demo import run_demo

    setup_torch()

    def body() -> int:
        return run_demo(workdir, force=force)

    sys.exit(guarded(body))
