"""Contact sheet: one PNG of evenly spaced frames of a COLD-layout sequence folder, for a
person to look at what the twin rendered (or at a real COLD sequence).

Each thumbnail is labelled with its frame index, room label and pose. Several folders may be
given (e.g. the cloudy, night and sunny renders of one path): each becomes a block of rows,
with the same frame indices, so conditions can be compared side by side.

    PYTHONPATH=. python3 tools/contact_sheet.py OUT/twin3/seq2_cloudy1 -o sheet.png
    PYTHONPATH=. python3 tools/contact_sheet.py A/seq1_cloudy1 A/seq1_night1 \\
        --count 12 --columns 6 --width 240 -o compare.png

With ``--match-poses``, the folders after the first show, for each frame picked from the
first, their own frame nearest to it in pose (position, and heading within 45 degrees):
one building seen from two sequences of a lab part then shows the same places side by side.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click
import cv2
import numpy as np
from numpy.typing import NDArray

from streamplace.cli.options import output_option
from streamplace.cold import ColdFrame, open_sequence
from streamplace.errors import DatasetError, StreamplaceError
from streamplace.jpeg import decode_rgb


def nearest_poses(frames: list[ColdFrame], targets: list[ColdFrame]) -> list[int]:
    """For each target, the index of the frame nearest to it in position among those whose
    heading differs by less than 45 degrees (any heading when none does)."""
    xy = np.array([[f.pose.x, f.pose.y] for f in frames])
    yaw = np.array([f.pose.yaw for f in frames])
    out: list[int] = []
    for t in targets:
        d = np.hypot(xy[:, 0] - t.pose.x, xy[:, 1] - t.pose.y)
        turn = np.abs(np.angle(np.exp(1j * (yaw - t.pose.yaw))))
        d = np.where(turn < np.pi / 4, d, d + 1e6)
        out.append(int(np.argmin(d)))
    return out


def thumbnails(
    folder: Path, count: int, width: int, match: list[ColdFrame] | None = None
) -> tuple[str, list[NDArray[np.uint8]], list[ColdFrame]]:
    """``count`` evenly spaced frames of the sequence in ``folder`` (or the frames nearest
    in pose to ``match``), as labelled BGR tiles, and the frames picked."""
    seq = open_sequence(folder)
    frames = list(seq.frames())
    if not frames:
        raise DatasetError(f"{seq.places_path}: places.lst lists no frames")
    if match is None:
        picks = np.linspace(0, len(frames) - 1, min(count, len(frames))).round().astype(int)
    else:
        picks = np.array(nearest_poses(frames, match))
    height = width * 3 // 4
    tiles: list[NDArray[np.uint8]] = []
    for k in picks:
        frame = frames[int(k)]
        # strictly, as pack reads it: a damaged JPEG is one line naming it, not grey blocks
        rgb = decode_rgb(frame.read_jpeg(), frame.image_path)
        bgr = np.ascontiguousarray(rgb[:, :, ::-1])
        tile = np.asarray(
            cv2.resize(bgr, (width, height), interpolation=cv2.INTER_AREA), dtype=np.uint8
        )
        caption = f"#{frame.index} {frame.label.text}"
        pose = f"x{frame.pose.x:.1f} y{frame.pose.y:.1f} a{frame.pose.yaw:.2f}"
        for text, y in ((caption, 16), (pose, height - 6)):
            (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.42, 1)
            cv2.rectangle(tile, (2, y - th - 3), (6 + tw, y + 3), (0, 0, 0), -1)
            cv2.putText(
                tile, text, (4, y), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 255, 255), 1, cv2.LINE_AA
            )
        tiles.append(tile)
    title = f"{seq.info.lab}/{seq.info.name} ({len(frames)} frames)"
    return title, tiles, [frames[int(k)] for k in picks]


def sheet(blocks: list[tuple[str, list[NDArray[np.uint8]]]], columns: int) -> NDArray[np.uint8]:
    """Stack each block's tiles in rows of ``columns``, under a title bar."""
    th, tw = blocks[0][1][0].shape[:2]
    rows: list[NDArray[np.uint8]] = []
    for title, tiles in blocks:
        bar = np.full((22, tw * columns, 3), 40, np.uint8)
        cv2.putText(bar, title, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
        rows.append(bar)
        for start in range(0, len(tiles), columns):
            row = tiles[start : start + columns]
            row += [np.zeros((th, tw, 3), np.uint8)] * (columns - len(row))
            rows.append(np.hstack(row))
    return np.vstack(rows)


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@click.argument("folders", nargs=-1, required=True, type=click.Path(path_type=Path))
@output_option(type=click.Path(path_type=Path), required=True, help="The PNG to write.")
@click.option("--count", type=int, default=24, show_default=True, help="Frames per folder.")
@click.option("--columns", type=int, default=6, show_default=True, help="Thumbnails per row.")
@click.option("--width", type=int, default=256, show_default=True, help="Thumbnail width, pixels.")
@click.option("--match-poses", is_flag=True, help="Later folders: their frames nearest in pose.")
def main(
    folders: tuple[Path, ...], output: Path, count: int, columns: int, width: int, match_poses: bool
) -> None:
    sys.exit(run(list(folders), output, count, columns, width, match_poses=match_poses))


def run(
    folders: list[Path],
    output: Path,
    count: int,
    columns: int,
    width: int,
    *,
    match_poses: bool = False,
) -> int:
    """Write the sheet of ``folders`` to ``output``: 0, or one line on stderr and the
    error's exit code."""
    try:
        blocks: list[tuple[str, list[NDArray[np.uint8]]]] = []
        first: list[ColdFrame] | None = None
        for folder in folders:
            title, tiles, picked = thumbnails(folder, count, width, first)
            blocks.append((title, tiles))
            if match_poses and first is None:
                first = picked
        image = sheet(blocks, columns)
        if not cv2.imwrite(str(output), image):
            raise DatasetError(f"{output}: could not write the PNG")
    except StreamplaceError as exc:
        print(f"contact_sheet: {exc}", file=sys.stderr)
        return exc.exit_code
    print(f"{output}: {sum(len(t) for _, t in blocks)} frames from {len(blocks)} folder(s)")
    return 0


if __name__ == "__main__":
    main()
