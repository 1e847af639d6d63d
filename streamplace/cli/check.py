"""``streamplace check``: a regression clip replayed against its golden expectations."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from streamplace.atomic import guard_outputs
from streamplace.cli.process import setup_torch
from streamplace.console import guarded

#: At most this many changed frames are listed; the rest are counted.
_SHOWN = 40


def run_check(
    clip: Path,
    model: Path,
    golden: Path,
    *,
    update: bool = False,
    overrides: dict[str, object] | None = None,
) -> int:
    """0 when the replay matches the golden (or ``update`` rewrote it), 1 when it does not."""
    from streamplace.evaluate.check import check, write_golden

    def body() -> int:
        if update:  # the golden is read and rewritten; the clip and the model only read
            guard_outputs({"--golden": golden}, [clip, model])
            report = write_golden(clip, model, golden, overrides)
            if report.changes:
                click.echo(f"updated {golden}: {len(report.changes)} change(s)")
                for change in report.changes[:_SHOWN]:
                    click.echo(f"  {change.line()}")
                _more(len(report.changes))
            else:
                click.echo(f"wrote {golden} ({report.frames} frames; nothing changed)")
            return 0
        report = check(clip, model, golden, overrides)
        if report.ok:
            click.echo(f"{clip}: matches {golden} ({report.frames} frames)")
            return 0
        click.echo(f"{clip}: differs from {golden} in {len(report.changes)} place(s):", err=True)
        for change in report.changes[:_SHOWN]:
            click.echo(f"  {change.line()}", err=True)
        _more(len(report.changes))
        return 1

    return guarded(body)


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
@click.option(
    "--transitions", type=click.Choice(["learned", "stay"]), help="Override the transitions."
)
@click.option("--threshold", type=float, help="Override the golden's rejection threshold.")
def check_command(
    clip: Path,
    model: Path,
    golden: Path,
    update: bool,
    stay: float | None,
    transitions: str | None,
    threshold: float | None,
) -> None:
    """Replay CLIP through MODEL and compare with its GOLDEN expectations."""
    setup_torch()
    given = {"stay": stay, "transitions": transitions, "threshold": threshold}
    overrides: dict[str, object] = {k: v for k, v in given.items() if v is not None}
    sys.exit(run_check(clip, model, golden, update=update, overrides=overrides))
