"""Pack COLD sequence folders (real or twin) into one MCAP log."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from streamplace.cold import TWIN_MARKER, ColdFrame, ColdSequence, open_sequence
from streamplace.errors import DatasetError, UsageError
from streamplace.logs import FrameRecord, SequenceMeta, create_log

#: A sequence folder rendered by the twin carries this file (see streamplace.twin.sequence).


@dataclass(frozen=True)
class Clip:
    """Which part of each sequence to pack. Times are seconds from the sequence's first frame."""

    start: float | None = None  #: first second to keep (inclusive); None = from the start
    end: float | None = None  #: last second to keep (exclusive); None = to the end
    max_frames: int | None = None  #: at most this many frames per sequence; None = all

    def __post_init__(self) -> None:
        if self.start is not None and self.start < 0:
            raise UsageError(f"--start {self.start} is negative")
        if self.start is not None and self.end is not None and self.end <= self.start:
            raise UsageError(f"--end {self.end} is not after --start {self.start}")
        if self.max_frames is not None and self.max_frames < 1:
            raise UsageError(f"--max-frames {self.max_frames} must be at least 1")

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


def check_jpeg(data: bytes, source: Path) -> None:
    """Raise :class:`DatasetError` unless ``data`` is a complete, decodable JPEG.

    Three checks, cheapest first: the EOI marker ends the file, the marker segments up to the
    scan are well formed (a frame header and a scan header, each segment's length inside the
    file), and the entropy-coded data decodes at 1/8 scale (a fraction of a full decode's cost).
    libjpeg decodes a damaged header with only a warning, hence the marker walk.
    """
    if not data.startswith(b"\xff\xd8"):
        raise DatasetError(f"{source}: not a JPEG file (no SOI marker)")
    if not data.rstrip(b"\x00").endswith(b"\xff\xd9"):
        raise DatasetError(f"{source}: truncated JPEG (no EOI marker)")
    problem = _marker_problem(data)
    if problem is not None:
        raise DatasetError(f"{source}: corrupt JPEG ({problem})")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_REDUCED_GRAYSCALE_8)
    if image is None:
        raise DatasetError(f"{source}: unreadable JPEG (the decoder rejects it)")


#: Start-of-frame markers (SOF0-SOF15 but DHT, JPG and DAC, which share the range).
_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def _marker_problem(data: bytes) -> str | None:
    """What is wrong with the segments between SOI and the first scan, or None."""
    at, seen_frame = 2, False
    while True:
        if at + 4 > len(data):
            return "the file ends inside its headers"
        if data[at] != 0xFF:
            return f"no marker at byte {at}"
        marker = data[at + 1]
        if marker == 0xFF:  # fill byte
            at += 1
            continue
        if 0xD0 <= marker <= 0xD7 or marker in (0x01, 0xD8, 0xD9):
            return f"marker 0x{marker:02X} before the scan at byte {at}"
        length = int.from_bytes(data[at + 2 : at + 4], "big")
        if length < 2 or at + 2 + length > len(data):
            return f"segment 0x{marker:02X} at byte {at} has a bad length {length}"
        if marker in _SOF:
            seen_frame = True
        if marker == 0xDA:  # start of scan: the headers are complete
            return None if seen_frame else "a scan with no frame header"
        at += 2 + length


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
    clip: Clip = Clip(),  # frozen, so one shared default is safe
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
    totals = [sum(1 for _ in clip.select(s.frames())) for s in sequences]
    skipped = 0
    with (
        create_log(output, force=force) as writer,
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
                    yield FrameRecord(
                        frame.stamp_ns, jpeg, frame.pose, frame.label, frame.image_name
                    )

            odometry = ((o.stamp_ns, o.pose) for o in seq.odometry()) if seq.has_odometry() else ()
            writer.add_sequence(sequence_meta(seq), records(), odometry)
        frames = writer.frame_count
        if frames == 0:  # raised inside the block, so no file appears and none is replaced
            raise DatasetError(
                f"{seq_dirs[0]}: no frames to pack"
                + (f" ({skipped} images missing)" if skipped else " in the selected range")
            )
    return PackReport(output, frames, len(sequences), skipped, output.stat().st_size)


def _disable(progress: bool | None) -> bool | None:
    """tqdm's ``disable``: None shows the bar only on a terminal."""
    return None if progress is None else not progress
