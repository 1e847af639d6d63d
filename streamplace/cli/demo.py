"""``streamplace demo``: the main job end to end on the embedded default."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from streamplace.cli.options import FieldDefault
from streamplace.cli.process import setup_torch
from streamplace.cli.request import invoke
from streamplace.console import guarded


@dataclass(frozen=True)
class DemoRequest:
    """``streamplace demo``: the embedded default (:class:`~streamplace.demo.DemoConfig`:
    a twin lab of COLD's protocol, trained and replayed as in Hasasneh 2012 ch. 5) run in
    ``workdir``."""

    #: where the demo writes its data, logs and reports: a new or empty folder, or one an
    #: earlier demo made
    workdir: Path = Path("streamplace-demo")
    #: use a folder the demo did not make (no file the demo did not write is replaced)
    force: bool = False


def run_demo_command(request: DemoRequest) -> int:
    """The ``demo`` command as a function: 0 on success, else the error's exit code."""
    from streamplace.demo import run_demo

    return guarded(lambda: run_demo(request.workdir, force=request.force), demo_command)


@click.command("demo")
@click.option(
    "--workdir",
    type=click.Path(path_type=Path),
    default=FieldDefault.of(DemoRequest, "workdir"),
    show_default=True,
    help="Where the demo writes its data, logs and reports: a new or empty folder, or one "
    "an earlier demo made.",
)
@click.option(
    "--force",
    is_flag=True,
    help="Use a folder the demo did not make; no file the demo did not write is replaced.",
)
def demo_command(**options: Any) -> None:
    """Run the main job end to end on the embedded default."""
    setup_torch()
    invoke(run_demo_command, DemoRequest, options)
