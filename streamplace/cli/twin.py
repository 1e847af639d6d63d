"""``streamplace render``: a COLD twin sequence in the COLD layout (:mod:`streamplace.twin`)."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import click

from streamplace.cli.options import output_option
from streamplace.cold import CONDITIONS
from streamplace.console import guarded
from streamplace.twin.job import RendererFactory, render_sequences, twin_renderer

#: Option ranges: seeds in 32 bits, frame indices and counts below 2**31.
_MAX_SEED = 2**32 - 1
_MAX_FRAME = 2**31 - 1


def run_render(
    out: Path,
    *,
    places: Path | Sequence[Path] | None = None,
    procedural: int | None = None,
    condition: str = "cloudy",
    sequence: int | None = None,
    run: int | None = None,
    run_seed: int | None = None,
    force_merge: bool = False,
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

    if places is None:
        sources: tuple[Path, ...] = ()
    elif isinstance(places, Path):
        sources = (places,)
    else:
        sources = tuple(places)

    def body() -> int:
        done = render_sequences(
            out,
            places=sources,
            procedural=procedural,
            condition=condition,
            sequence=sequence,
            run=run,
            run_seed=run_seed,
            force_merge=force_merge,
            start=start,
            end=end,
            every=every,
            max_frames=max_frames,
            force=force,
            progress=progress,
            renderer=renderer,
        )
        for folder, count in done:
            click.echo(f"rendered {count} frames into {folder}")
        return 0

    return guarded(body)


@click.command("render")
@click.option(
    "--places",
    multiple=True,
    type=click.Path(path_type=Path),
    help="A real label file <lab>/seq<N>_<cond><K>/localization/places.lst, or a lab folder; "
    "repeat it for all files of one lab part: they make one building.",
)
@click.option(
    "--force-merge",
    is_flag=True,
    help="Build one building from label files whose poses of one room disagree by > 0.5 m.",
)
@click.option(
    "--procedural",
    type=click.IntRange(0, _MAX_SEED),
    metavar="SEED",
    help="Render procedural lab twin<SEED>.",
)
@click.option("--condition", type=click.Choice(CONDITIONS), required=True, help="Illumination.")
@output_option(
    "--out",
    name="out",
    required=True,
    type=click.Path(path_type=Path, file_okay=False),
    help="Root folder; the sequence goes to <output>/<lab>/seq<N>_<condition><K>.",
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
    help="Run K (COLD's <cond>K): another drive; for --places, K >= 2 drives along the real "
    "path. Default 1 (for --places: the K of the source).",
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
    places: tuple[Path, ...],
    force_merge: bool,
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
    """Render COLD twin sequences (from real places.lst files, one building per lab part, or
    a procedural lab) in the COLD layout."""
    sys.exit(
        run_render(
            out,
            places=places,
            procedural=procedural,
            condition=condition,
            sequence=sequence,
            run=run,
            run_seed=run_seed,
            force_merge=force_merge,
            start=start,
            end=end,
            every=every,
            max_frames=max_frames,
            force=force,
            progress=progress,
        )
    )
