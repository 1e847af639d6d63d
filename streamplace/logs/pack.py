"""Pack COLD sequence folders (real or twin) into one MCAP log.

Every input is checked before a byte is written where it can be (the folders, places.lst,
odom.tdf), and as it is read otherwise (each JPEG); on any error the output is left as it
was. No input is the output: not places.lst, odom.tdf or the twin marker (by path, through
links or as a hard link), nor the JPEG of any frame places.lst lists, in the clip or not
(by file identity: one stat per frame, and only when the output exists). What a sequence
folder must hold is :mod:`streamplace.cold`'s contract, what a frame must be
:mod:`streamplace.jpeg`'s (a complete JPEG, at least the 32x24 tiny image). A sequence
folder given twice, or two folders of one lab and sequence name, are refused: their frames
would be one sequence's twice over.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from streamplace.atomic import refuse_input_files, refuse_inputs, refuse_link, same_file
from streamplace.cold import TWIN_MARKER, ColdFrame, ColdSequence, open_sequence
from streamplace.errors import DatasetError, UsageError, where
from streamplace.jpeg import check_frame_size, check_jpeg
from streamplace.logs import FrameRecord, SequenceMeta, create_log

#: A sequence folder rendered by the twin carries this file (see streamplace.twin.sequence).


@dataclass(frozen=True)
class SequenceClip:
    """Which part of each sequence to pack, the same for every sequence (unlike a replay's
    :class:`streamplace.replay.Clip`, whose frame budget is for all its inputs together).
    Times are seconds from the sequence's first frame."""

    start: float | None = None  #: first second to keep (inclusive); None = from the start
    end: float | None = None  #: last second to keep (exclusive); None = to the end
    max_frames: int | None = None  #: at most this many frames per sequence; None = all

    def __post_init__(self) -> None:
        for name, value in (("start", self.start), ("end", self.end)):
            if value is not None and not math.isfinite(value):
                raise UsageError(f"{{{name}}} {value} is not a finite number of seconds", name)
        if self.start is not None and self.start < 0:
            raise UsageError(f"{{start}} {self.start} is negative", "start")
        if self.start is not None and self.end is not None and self.end <= self.start:
            raise UsageError(
                f"{{end}} {self.end} is not after {{start}} {self.start}", "end", "start"
            )
        if self.max_frames is not None and self.max_frames < 1:
            raise UsageError(f"{{max_frames}} {self.max_frames} must be at least 1", "max_frames")

    def select(self, frames: Iterator[ColdFrame]) -> Iterator[ColdFrame]:
        first_ns: int | None = None
        kept = 0
        for frame in frames:
            if first_ns is None:
                first_ns = frame.stamp_ns
            t = (frame.stamp_ns - first_ns) / 1e9
            if self.start is not None and t < self.start:
                continue
            if self.end is not None and t >= self.end:
                return
            if self.max_frames is not None and kept >= self.max_frames:
                return
            kept += 1
            yield frame


@dataclass(frozen=True)
class PackReport:
    output: Path
    frames: int
    sequences: int
    skipped_missing: int
    bytes: int


def sequence_meta(seq: ColdSequence) -> SequenceMeta:
    info = seq.info
    twin = (info.path / TWIN_MARKER).is_file()
    return SequenceMeta(
        dataset="COLD twin" if twin else "COLD",
        lab=info.lab,
        sequence=info.name,
        condition=info.condition,
        part=info.part,
        source=str(info.path),
    )


def pack(
    seq_dirs: Sequence[Path],
    output: Path,
    *,
    clip: SequenceClip = SequenceClip(),  # frozen, so one shared default is safe
    skip_missing: bool = False,
    force: bool = False,
    progress: bool | None = None,
) -> PackReport:
    """Pack the sequences in ``seq_dirs`` (in that order) into the MCAP log ``output``.

    Every frame's JPEG is checked before it is written; a missing image is an error unless
    ``skip_missing``. ``progress=None`` shows a bar only on a terminal.
    """
    if not seq_dirs:
        raise UsageError("no sequence folders given")
    sequences = [open_sequence(p) for p in seq_dirs]  # fail early, before any output
    _check_distinct(sequences)
    _check_not_inside(Path(output), sequences)
    inputs = [
        p
        for s in sequences
        for p in (s.info.path, s.places_path, s.odom_path, s.info.path / TWIN_MARKER)
    ]
    refuse_inputs(Path(output), inputs)  # before the frames and the odometry are read
    # every frame's JPEG, by (st_dev, st_ino): a hard link of one is refused too
    images = (frame.image_path for s in sequences for frame in s.frames())
    refuse_input_files(Path(output), images)
    refuse_link(Path(output))
    totals = [sum(1 for _ in clip.select(s.frames())) for s in sequences]
    for seq in sequences:
        if next(seq.frames(), None) is None:
            raise DatasetError(f"{seq.places_path}: lists no frames")
        if seq.has_odometry():
            for _ in seq.odometry():  # every line checked before any output
                pass
    skipped = 0
    with (
        create_log(output, force=force, inputs=inputs) as writer,
        tqdm(total=sum(totals), unit="frame", desc="pack", disable=_disable(progress)) as bar,
    ):
        for seq in sequences:

            def records(seq: ColdSequence = seq) -> Iterator[FrameRecord]:
                nonlocal skipped
                for frame in clip.select(seq.frames()):
                    bar.update(1)
                    if skip_missing and not frame.image_path.is_file():
                        skipped += 1
                        continue
                    jpeg = frame.read_jpeg()
                    check_jpeg(jpeg, frame.image_path)
                    check_frame_size(
                        jpeg, f"{frame.image_path} ({where(seq.places_path, frame.line)})"
                    )
                    yield FrameRecord(
                        frame.stamp_ns, jpeg, frame.pose, frame.label, frame.image_name
                    )

            odometry = ((o.stamp_ns, o.pose) for o in seq.odometry()) if seq.has_odometry() else ()
            meta = sequence_meta(seq)
            writer.add_sequence(meta, records(), odometry)
            outline = _floorplan(seq)
            if outline is not None:
                writer.add_floorplan(meta.key, outline)
        frames = writer.frame_count
        if frames == 0:  # raised inside the block, so no file appears and none is replaced
            raise DatasetError(
                f"{seq_dirs[0]}: no frames to pack"
                + (f" ({skipped} images missing)" if skipped else " in the selected range")
            )
    return PackReport(output, frames, len(sequences), skipped, output.stat().st_size)


def _floorplan(seq: ColdSequence) -> str | None:
    """The floor-plan outline a twin sequence's ``twin.json`` holds (JSON text), if any."""
    marker = seq.info.path / TWIN_MARKER
    if not marker.is_file():
        return None
    try:
        doc = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise DatasetError(f"{marker}: not a twin marker file ({type(exc).__name__})") from None
    plan = doc.get("floorplan") if isinstance(doc, dict) else None
    return json.dumps(plan, separators=(",", ":"), sort_keys=True) if plan is not None else None


def _check_distinct(sequences: Sequence[ColdSequence]) -> None:
    """Refuse a sequence folder given twice (by any path), and two folders that are one
    sequence by name (a copy): the log knows a sequence by its lab and name."""
    for k, seq in enumerate(sequences):
        for earlier in sequences[:k]:
            if same_file(seq.info.path, earlier.info.path):
                raise UsageError(
                    f"{seq.info.path}: the same sequence folder as {earlier.info.path}, given twice"
                )
            if (seq.info.lab, seq.info.name) == (earlier.info.lab, earlier.info.name):
                raise UsageError(
                    f"{seq.info.path}: sequence {seq.info.lab}/{seq.info.name} again (also "
                    f"{earlier.info.path}); a log holds each sequence once"
                )


def _check_not_inside(output: Path, sequences: Sequence[ColdSequence]) -> None:
    """Refuse an output among a sequence's images (which are inputs)."""
    for seq in sequences:
        if same_file(output.parent, seq.image_dir):
            raise UsageError(
                f"{output}: the output would be among the input images of {seq.info.path}; "
                "choose another"
            )


def _disable(progress: bool | None) -> bool | None:
    """tqdm's ``disable``: None shows the bar only on a terminal."""
    return None if progress is None else not progress
