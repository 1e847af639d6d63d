"""``streamplace demo``: the main job end to end on the embedded default."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from streamplace.cli.process import setup_torch
from streamplace.console import guarded
from streamplace.errors import UsageError


@click.command("demo")
@click.option(
    "--workdir",
    type=click.Path(path_type=Path),
    default=Path("streamplace-demo"),
    show_default=True,
    help="Where the demo writes its data, logs and reports.",
)
def demo_command(workdir: Path) -> None:
    """Run the main job end to end on the embedded default."""
    from streamplace.demo import run_demo

    setup_torch()

    def body() -> int:
        try:
            workdir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"{workdir}: cannot make the work folder: {exc.strerror}") from None
        return run_demo(workdir)

    sys.exit(guarded(body))
