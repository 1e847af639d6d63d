"""``streamplace check``: a regression clip replayed against its golden expectations."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from streamplace.atomic import guard_outputs
from streamplace.cli.process import setup_torch
from streamplace.cli.replay import TransitionChoice
from streamplace.cli.request import invoke
from streamplace.console import guarded

#: At most this many changed frames are listed; the rest are counted.
_SHOWN = 40


@dataclass(frozen=True)
class CheckRequest:
    """``streamplace check``: the replay of ``clip`` through ``model`` against the golden
    expectations ``golden``, or (``update``) the golden rewritten. A setting given
    overrides the golden's own (None: the golden's)."""

    clip: Path  #: the regression clip, a streamplace log
    model: Path  #: the model file
    golden: Path  #: the golden JSON file
    update: bool = False  #: rewrite the golden and say what changed
    stay: float | None = None  #: the stay probability of the transitions
    transitions: str | None = None  #: ``learned`` or ``stay``
    threshold: float | None = None  #: the rejection threshold

    def overrides(self) -> dict[str, object]:
        """The settings given, by name."""
        given = {"stay": self.stay, "transitions": self.transitions, "threshold": self.threshold}
        return {k: v for k, v in given.items() if v is not None}


def run_check(request: CheckRequest) -> int:
    """0 when the replay matches the golden (or ``update`` rewrote it), 1 when it does not,
    else the exit code of the error it reports."""
    from streamplace.evaluate.check import check, write_golden

    clip, golden = request.clip, request.golden

    def body() -> int:
        if request.update:  # the golden is read and rewritten; the clip and the model only read
            guard_outputs({"golden": golden}, [clip, request.model])
            written = write_golden(clip, request.model, golden, request.overrides())
            if written.changes:
                click.echo(f"updated {golden}: {len(written.changes)} change(s)")
                for change in written.changes[:_SHOWN]:
                    click.echo(f"  {change.line()}")
                _more(len(written.changes))
            else:
                click.echo(f"wrote {golden} ({written.frames} frames; nothing changed)")
            return 0
        report = check(clip, request.model, golden, request.overrides())
        if report.ok:
            click.echo(f"{clip}: matches {golden} ({report.frames} frames)")
            return 0
        click.echo(f"{clip}: differs from {golden} in {len(report.changes)} place(s):", err=True)
        for change in report.changes[:_SHOWN]:
            click.echo(f"  {change.line()}", err=True)
        _more(len(report.changes))
        return 1

    return guarded(body, check_command)


def _more(count: int) -> None:
    if count > _SHOWN:
        click.echo(f"  ... and {count - _SHOWN} more", err=True)


@click.command("check")
@click.argument("clip", type=click.Path(path_type=Path))
@click.option("--model", required=True, type=click.Path(path_type=Path), help="The model file.")
@click.option(
    "--golden", required=True, type=click.Path(path_type=Path), help="The golden JSON file."
)
@click.option("--update", is_flag=True, help="Rewrite the golden and say what changed.")
@click.option("--stay", type=float, help="Override the golden's stay probability.")
@click.option("--transitions", type=TransitionChoice(), help="Override the transitions.")
@click.option("--threshold", type=float, help="Override the golden's rejection threshold.")
def check_command(**options: Any) -> None:
    """Replay CLIP through MODEL and compare with its GOLDEN expectations."""
    setup_torch()
    invoke(run_check, CheckRequest, options)
