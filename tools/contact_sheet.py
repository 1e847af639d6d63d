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

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from streamplace.cold import ColdFrame, open_sequence
from streamplace.errors import DatasetError, StreamplaceError


def nearest_poses(frames: list[ColdFrame], targets: list[ColdFrame]) -> list[int]:
    """For each target, the index of the frame nearest to it in position among those whose
    heading differs by less than 45 degrees (any heading when none does)."""
    xy = np.array([[f.pose.x, f.pose.y] for f in frames])
    yaw = np.array([f.pose.yaw for f in frames])
    out = []
    for t in targets:
        d = np.hypot(xy[:, 0] - t.pose.x, xy[:, 1] - t.pose.y)
        turn = np.abs(np.angle(np.exp(1j * (yaw - t.pose.yaw))))
        d = np.where(turn < np.pi / 4, d, d + 1e6)
        out.append(int(np.argmin(d)))
    return out


def thumbnails(
    folder: Path, count: int, width: int, match: list[ColdFrame] | None = None
) -> tuple[str, list[np.ndarray], list[ColdFrame]]:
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
    tiles = []
    for k in picks:
        frame = frames[int(k)]
        img = cv2.imdecode(np.frombuffer(frame.read_jpeg(), np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise DatasetError(f"{frame.image_path}: not a decodable JPEG")
        tile = cv2.resize(img, (width, height), interpolation=cv2.INTER_AREA)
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


def sheet(blocks: list[tuple[str, list[np.ndarray]]], columns: int) -> np.ndarray:
    """Stack each block's tiles in rows of ``columns``, under a title bar."""
    th, tw = blocks[0][1][0].shape[:2]
    rows = []
    for title, tiles in blocks:
        bar = np.full((22, tw * columns, 3), 40, np.uint8)
        cv2.putText(bar, title, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
        rows.append(bar)
        for start in range(0, len(tiles), columns):
            row = tiles[start : start + columns]
            row += [np.zeros((th, tw, 3), np.uint8)] * (columns - len(row))
            rows.append(np.hstack(row))
    return np.vstack(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="COLD sequence folders")
    parser.add_argument("-o", "--output", type=Path, required=True, help="PNG to write")
    parser.add_argument("--count", type=int, default=24, help="frames per folder")
    parser.add_argument("--columns", type=int, default=6, help="thumbnails per row")
    parser.add_argument("--width", type=int, default=256, help="thumbnail width, pixels")
    parser.add_argument(
        "--match-poses", action="store_true", help="later folders: frames nearest in pose"
    )
    args = parser.parse_args(argv)
    try:
        blocks: list[tuple[str, list[np.ndarray]]] = []
        first: list[ColdFrame] | None = None
        for folder in args.folders:
            title, tiles, picked = thumbnails(folder, args.count, args.width, first)
            blocks.append((title, tiles))
            if args.match_poses and first is None:
                first = picked
        image = sheet(blocks, args.columns)
        if not cv2.imwrite(str(args.output), image):
            raise DatasetError(f"{args.output}: could not write the PNG")
    except StreamplaceError as exc:
        print(f"contact_sheet: {exc}", file=sys.stderr)
        return exc.exit_code
    print(f"{args.output}: {sum(len(t) for _, t in blocks)} frames from {len(blocks)} folder(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
