"""The text events of a replay, from frame results alone (no Rerun)."""

from __future__ import annotations

import numpy as np

from streamplace.cold import Pose
from streamplace.replay.frames import UNKNOWN, FrameResult
from streamplace.viewer.events import EventTracker

ROOMS = ("CR", "KT")


def result(
    i: int,
    *,
    top: float | None = 0.9,
    filtered: int = 0,
    truth: int | None = 0,
    gap: float = 0.2,
    new_drive: bool = False,
) -> FrameResult:
    post = None if top is None else np.array([top, 1 - top])
    accepted = top is not None and top >= 0.55
    return FrameResult(
        frame=i,
        log=0,
        log_index=i,
        log_time_ns=1_000 + i,
        sequence="lab/seq1_cloudy1",
        new_drive=new_drive or i == 0,
        gap_s=gap,
        jpeg=b"",
        tiny=None,
        pose=Pose(0.0, 0.0, 0.0),
        moved_m=None,
        posterior=post,
        accepted=accepted,
        decision=0 if post is not None else UNKNOWN,
        accepted_decision=0 if accepted else UNKNOWN,
        belief=np.array([0.5, 0.5]),
        filtered=filtered,
        truth=truth,
        truth_label=None,
        skipped=None if top is not None else "corrupt JPEG",
    )


def run(frames: list[FrameResult]) -> list[tuple[int, str, str]]:
    tracker = EventTracker(ROOMS, 0.55)
    out = [e for f in frames for e in tracker.frame(f)] + tracker.flush()
    return [(e.frame, e.level, e.text) for e in out]


def test_a_rejection_run_is_one_line_at_its_first_frame() -> None:
    events = run([result(0), result(1, top=0.52), result(2, top=0.5), result(3)])
    assert events[1] == (
        1,
        "WARN",
        "rejected frames 1-2 (2 frames): max posterior 0.50-0.52 < threshold 0.55",
    )
    assert len(events) == 2


def test_a_confidence_just_below_the_threshold_does_not_read_as_it() -> None:
    events = run([result(0), result(1, top=0.549), result(2)])
    assert events[1][2] == "rejected frame 1: max posterior 0.54 < threshold 0.55"
    events = run([result(0), result(1, top=0.5499999999999), result(2)])
    assert events[1][2] == "rejected frame 1: max posterior 0.54 < threshold 0.55"


def test_a_run_open_at_the_end_is_reported() -> None:
    events = run([result(0), result(1, top=0.51)])
    assert events[-1][:2] == (1, "WARN") and "rejected frame 1:" in events[-1][2]


def test_room_changes_say_whether_the_filter_is_wrong() -> None:
    events = run([result(0), result(1, filtered=1, truth=0), result(2, filtered=0, truth=0)])
    assert events[1] == (1, "WARN", "filtered room CR -> KT at frame 1; truth CR (wrong)")
    assert events[2] == (2, "INFO", "filtered room KT -> CR at frame 2; truth CR")


def test_skipped_frames_gaps_and_drives() -> None:
    events = run([result(0), result(1, top=None), result(2, gap=30.0), result(3, new_drive=True)])
    assert events == [
        (0, "INFO", "drive lab/seq1_cloudy1 starts"),
        (1, "ERROR", "frame 1 skipped: corrupt JPEG"),
        (2, "WARN", "gap in the log: 30.0 s without frames before frame 2"),
        (3, "INFO", "drive lab/seq1_cloudy1 starts"),
    ]


def test_a_new_drive_is_no_room_change() -> None:
    events = run([result(0), result(1, filtered=1, truth=1, new_drive=True)])
    assert not any("filtered room" in text for _, _, text in events)
