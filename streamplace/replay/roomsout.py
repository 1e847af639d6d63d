"""``replay --rooms-out ROOMS.csv``: the drive's Viterbi rooms (thesis eq. 2.7's filter,
smoothed offline; the most probable room sequence) as ``ROOMS.csv`` intervals
(:mod:`streamplace.bags.rooms`), for a person to correct and give back to
``pack --labels`` or ``train``: labelling a new drive need not start from nothing.

Times count from the recording's first message when the log was packed from a recording
(its ``streamplace.import`` record states it), else from the drive's first frame, so that
the file lines up with the recording ``pack --labels`` reads; rooms carry the sequence's
COLD part (``CR-A``), so that the drive packed again stays in its lab part. Of frames at
one time, the first counts. One drive per file: a replay
of several drives is refused before its first frame.
"""

from __future__ import annotations

from pathlib import Path

from streamplace.atomic import check_output
from streamplace.bags.intervals import RoomInterval
from streamplace.bags.rooms import segments, write_rooms
from streamplace.errors import UsageError
from streamplace.replay.frames import (
    DriveStart,
    FrameResult,
    LaggedResult,
    ReplayInfo,
    SmoothedResult,
)


class RoomsOut:
    """A sink writing the Viterbi rooms of the one drive replayed to ``path`` at the end;
    where the drive starts, and its COLD part, are the replay info's."""

    def __init__(self, path: Path, *, force: bool) -> None:
        self.path = Path(path)
        self.force = force
        check_output(self.path, force=force)
        self.rooms: tuple[str, ...] = ()
        #: the recording's first message (None: the first frame), and the COLD part of the
        #: drive's sequence, added to each room
        self.origin = DriveStart(None, "")
        self.drives: list[SmoothedResult] = []

    def start(self, info: ReplayInfo) -> None:
        self.rooms = info.rooms
        if info.starts:
            self.origin = info.starts[0]

    def frame(self, result: FrameResult) -> None:
        pass

    def lagged(self, result: LaggedResult) -> None:
        pass

    def smoothed(self, result: SmoothedResult) -> None:
        self.drives.append(result)
        if len(self.drives) > 1:
            raise UsageError(
                f"{self.path}: {{rooms_out}} takes one drive, and the replay holds more "
                f"({self.drives[0].sequence}, {result.sequence}): replay one at a time",
                "rooms_out",
            )

    def finish(self, summary: dict[str, object]) -> None:
        if not self.drives:
            return
        drive = self.drives[0]
        kept: list[tuple[int, int]] = []  # of frames at one time, the first
        for t, k in zip(drive.log_times_ns, drive.viterbi, strict=True):
            if not kept or int(t) > kept[-1][0]:
                kept.append((int(t), int(k)))
        times = [t for t, _ in kept]
        # never before the first frame: header stamps may precede the first log time
        first, part = self.origin
        origin = times[0] if first is None else min(first, times[0])
        seconds = [(t - origin) / 1e9 for t in times]
        suffix = f"-{part}" if part else ""
        rooms = [self.rooms[k] + suffix for _, k in kept]
        intervals: tuple[RoomInterval, ...] = segments(
            seconds, rooms, end_s=None if len(seconds) > 1 else seconds[0] + 1.0
        )
        write_rooms(self.path, intervals, force=self.force)
