"""``streamplace render``: a COLD twin sequence in the COLD layout (:mod:`streamplace.twin`)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from streamplace.cold import CONDITIONS
from streamplace.console import guarded
from streamplace.twin.job import RendererFactory, render_sequence, twin_renderer

#: Option ranges: seeds in 32 bits, frame indices and counts below 2**31.
_MAX_SEED = 2**32 - 1
_MAX_FRAME = 2**31 - 1


def run_render(
    out: Path,
    *,
    places: Path | None = None,
    procedural: int | None = None,
    condition: str = "cloudy",
    sequence: int | None = None,
    run: int | None = None,
    run_seed: int | None = None,
    start: int = 0,
    end: int | None = None,
    every: int = 1,
    max_frames: int | None = None,
    force: bool = False,
    progress: bool | None = None,
    renderer: RendererFactory = twin_renderer,
) -> int:
    """The ``render`` command as a function: 0 on success, else the error's exit code
    (with ``streamplace: <message>`` on stderr)."""

    def body() -> int:
        folder, count = render_sequence(
            out,
            places=places,
            procedural=procedural,
            condition=condition,
            sequence=sequence,
            run=run,
            run_seed=run_seed,
            start=start,
            end=end,
            every=every,
            max_frames=max_frames,
            force=force,
            progress=progress,
            renderer=renderer,
        )
        click.echo(f"rendered {count} frames into {folder}")
        return 0

    return guarded(body)


@click.command("render")
@click.option(
    "--places",
    type=click.Path(path_type=Path, dir_okay=False),
    help="A real label file <lab>/seq<N>_<cond><K>/localization/places.lst to re-render.",
)
@click.option(
    "--procedural",
    type=click.IntRange(0, _MAX_SEED),
    metavar="SEED",
    help="Render procedural lab twin<SEED>.",
)
@click.option("--condition", type=click.Choice(CONDITIONS), required=True, help="Illumination.")
@click.option(
    "-o",
    "--out",
    required=True,
    type=click.Path(path_type=Path, file_okay=False),
    help="Root folder; the sequence goes to <out>/<lab>/seq<N>_<condition><K>.",
)
@click.option(
    "--sequence",
    type=click.IntRange(1, 999),
    metavar="N",
    help="Procedural sequence number (odd: standard path, even: extended). Default 1.",
)
@click.option(
    "--run",
    type=click.IntRange(1, 999),
    metavar="K",
    help="Procedural run K of the sequence (COLD's <cond>K): another drive. Default 1.",
)
@click.option(
    "--run-seed",
    type=click.IntRange(0, _MAX_SEED),
    help="Seed of the run-to-run changes (default: from lab, N and K).",
)
@click.option(
    "--first-frame",
    "start",
    type=click.IntRange(0, _MAX_FRAME),
    default=0,
    show_default=True,
    help="Index of the first frame to render (--start/--end are seconds elsewhere).",
)
@click.option(
    "--stop-frame", "end", type=click.IntRange(0, _MAX_FRAME), help="Stop before this frame index."
)
@click.option(
    "--every",
    type=click.IntRange(1, _MAX_FRAME),
    default=1,
    show_default=True,
    help="Keep every K-th frame.",
)
@click.option("--max-frames", type=click.IntRange(1, _MAX_FRAME), help="At most this many frames.")
@click.option("--force", is_flag=True, help="Replace an existing sequence folder.")
@click.option("--progress/--no-progress", default=None, help="Progress bar (default: on a TTY).")
def render_command(
    places: Path | None,
    procedural: int | None,
    condition: str,
    out: Path,
    sequence: int | None,
    run: int | None,
    run_seed: int | None,
    start: int,
    end: int | None,
    every: int,
    max_frames: int | None,
    force: bool,
    progress: bool | None,
) -> None:
    """Render a COLD twin sequence (from a real places.lst or a procedural lab) in the COLD
    layout."""
    sys.exit(
        run_render(
            out,
            places=places,
            procedural=procedural,
            condition=condition,
            sequence=sequence,
            run=run,
            run_seed=run_seed,
            start=start,
            end=end,
            every=every,
            max_frames=max_frames,
            force=force,
            progress=progress,
        )
    )
