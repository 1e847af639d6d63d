"""``streamplace render``: a COLD twin sequence in the COLD layout (:mod:`streamplace.twin`);
``streamplace export``: a sequence folder as a robot's ROS recording with its ``ROOMS.csv``
(:mod:`streamplace.bags.export`), so a twin drive takes the path of a robot's own recording.

Why ``export`` is a command of its own rather than ``render --format``: render's options
are the fields of :class:`~streamplace.twin.request.RenderRequest`, one each, and its job
writes COLD folders; a recording is another output of an existing folder (a render, or a
real COLD sequence), made in well under a second, so it needs no re-render.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import click

from streamplace.bags.export_checks import FORMATS
from streamplace.cli.options import FieldDefault, FilePath, output_option
from streamplace.cli.request import invoke
from streamplace.cold import CONDITIONS
from streamplace.console import guarded
from streamplace.twin.job import render_sequences, twin_renderer
from streamplace.twin.parallel import RendererFactory
from streamplace.twin.request import RenderRequest

if TYPE_CHECKING:
    from streamplace.bags.export_checks import ExportFormat

#: Option ranges: seeds in 32 bits, frame indices and counts below 2**31.
_MAX_SEED = 2**32 - 1
_MAX_FRAME = 2**31 - 1


def run_render(request: RenderRequest, *, renderer: RendererFactory = twin_renderer) -> int:
    """The ``render`` command as a function: 0 on success, else the error's exit code
    (with ``streamplace: <message>`` on stderr)."""

    def body() -> int:
        for folder, count in render_sequences(request, renderer):
            click.echo(f"rendered {count} frames into {folder}")
        return 0

    return guarded(body, render_command)


def _default(field: str) -> FieldDefault:
    """``RenderRequest``'s default of ``field``."""
    return FieldDefault("streamplace.twin.request", "RenderRequest", field)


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
    default=_default("force_merge"),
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
    default=_default("start"),
    show_default=True,
    help="Index of the first frame to render (--start/--end are seconds elsewhere).",
)
@click.option(
    "--stop-frame", "end", type=click.IntRange(0, _MAX_FRAME), help="Stop before this frame index."
)
@click.option(
    "--every",
    type=click.IntRange(1, _MAX_FRAME),
    default=_default("every"),
    show_default=True,
    help="Keep every K-th frame.",
)
@click.option("--max-frames", type=click.IntRange(1, _MAX_FRAME), help="At most this many frames.")
@click.option(
    "--force", is_flag=True, default=_default("force"), help="Replace an existing sequence folder."
)
@click.option(
    "--progress/--no-progress",
    default=_default("progress"),
    help="Progress bar (default: on a TTY).",
)
@click.option(
    "--jobs",
    type=click.IntRange(1, 1024),
    metavar="N",
    default=_default("jobs"),
    show_default=True,
    help="Render the sequences in N processes of this machine (the same files as one).",
)
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    help="Render them on the workers of the Dask scheduler at ADDRESS (tcp://HOST:PORT; "
    "needs streamplace[cluster]; -o must be shared storage, the same path on every node), "
    "instead of --jobs.",
)
def render_command(**options: Any) -> None:
    """Render COLD twin sequences (from real places.lst files, one building per lab part, or
    a procedural lab) in the COLD layout."""
    invoke(run_render, RenderRequest, options)


@dataclass(frozen=True)
class ExportRequest:
    """``streamplace export``: the COLD sequence folder ``seq_dir`` written as a robot's
    recording (:mod:`streamplace.bags.export`) at ``output``."""

    seq_dir: Path  #: a COLD sequence folder: a twin render, or a real sequence
    output: Path  #: the recording: a rosbag2 folder, or a ROS 1 file ending in .bag
    fmt: str = FORMATS[0]  #: one of :data:`FORMATS`
    force: bool = False  #: replace a recording export wrote before (never another file)


def run_export(request: ExportRequest) -> int:
    """The ``export`` command as a function: 0 on success, else the error's exit code
    (with ``streamplace: <message>`` on stderr)."""

    def body() -> int:
        from streamplace.bags.export import export_sequence

        fmt = cast("ExportFormat", request.fmt)
        report = export_sequence(request.seq_dir, request.output, fmt, force=request.force)
        click.echo(
            f"exported {report.frames} frames and {report.odometry} odometry readings of "
            f"{request.seq_dir} into {report.output} ({report.format}, "
            f"{report.bytes / 1e6:.1f} MB); labels: {report.rooms} ({report.intervals} "
            "intervals)"
        )
        return 0

    return guarded(body, export_command)


@click.command("export")
@click.argument("seq_dir", type=FilePath())
@output_option(
    required=True,
    type=FilePath(),
    help="The recording to write: a rosbag2 folder, or a ROS 1 file ending in .bag.",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(FORMATS),
    default=FieldDefault.of(ExportRequest, "fmt"),
    show_default=True,
    help="rosbag2: a folder with one .mcap; rosbag2-sqlite3: one .db3; rosbag1: a .bag file.",
)
@click.option(
    "--force",
    is_flag=True,
    help="Replace a recording export wrote before (never another file or folder).",
)
def export_command(**options: Any) -> None:
    """Write the COLD sequence folder SEQ_DIR (a twin render, or a real sequence) as a robot
    records a drive: camera frames (CompressedImage, the JPEGs unchanged), odometry and map
    poses, and the drive's labels as ROOMS.csv (inside a rosbag2 folder; <name>.rooms.csv
    beside a .bag), for pack --labels."""
    invoke(run_export, ExportRequest, options)
