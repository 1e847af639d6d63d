"""The replay's figures, from frame results fed to a Summary (streamplace.replay.summary)."""

from __future__ import annotations

import numpy as np
import pytest

from streamplace.cold import Pose
from streamplace.replay import FrameResult, ReplayInfo, Summary

ROOMS = ("CR", "PA", "TL")
STEP_NS = 200_000_000  # 0.2 s between frames


def feed(truth: str, filtered: str, drives: str | None = None) -> dict[str, object]:
    """A Summary fed one frame per character: rooms by initial, '.' for no label."""
    summary = Summary()
    summary.start(
        ReplayInfo(logs=("x.mcap",), rooms=ROOMS, model_sha256="", settings={}, frames=None)
    )
    index = {room[0]: i for i, room in enumerate(ROOMS)}
    drives = drives or "a" * len(truth)
    for k, (t, f, drive) in enumerate(zip(truth, filtered, drives, strict=True)):
        summary.frame(
            FrameResult(
                frame=k,
                log=0,
                log_index=k,
                log_time_ns=k * STEP_NS,
                sequence=drive,
                new_drive=k == 0 or drives[k - 1] != drive,
                gap_s=0.2,
                jpeg=b"",
                tiny=None,
                pose=Pose(0.0, 0.0, 0.0),
                moved_m=None,
                posterior=np.full(3, 1 / 3),
                accepted=True,
                decision=index[t] if t != "." else 0,
                accepted_decision=0,
                belief=np.full(3, 1 / 3),
                filtered=index[f],
                truth=None if t == "." else index[t],
                truth_label=None if t == "." else ROOMS[index[t]],
                skipped=None,
            )
        )
    figures = summary.figures()
    delays = figures["delay_at_room_changes"]
    assert isinstance(delays, dict)
    return delays["filtered"]  # type: ignore[no-any-return]


def test_delay_is_the_time_from_a_true_change_to_the_stream_following_it() -> None:
    # two changes: C->P followed 3 frames late (0.6 s), P->T followed at once
    got = feed("CCCCPPPPPPTTTT", "CCCCCCCPPPTTTT")
    assert got == {"changes": 2, "missed": 0, "median_s": pytest.approx(0.3)}


def test_a_change_never_followed_before_the_truth_moves_on_is_missed() -> None:
    got = feed("CCCPPPCCC", "CCCCCCCCC")
    assert got == {"changes": 2, "missed": 1, "median_s": pytest.approx(0.0)}
    assert feed("CCCC", "PPPP") == {"changes": 0, "missed": 0, "median_s": None}


def test_changes_are_counted_within_drives_and_labelled_frames_only() -> None:
    # a new drive starting in another room is not a room change; nor is a label gap
    assert feed("CCPP", "CCPP", drives="aabb")["changes"] == 0
    assert feed("CC..CC", "CCCCCC")["changes"] == 0
    # the stream follows only after the label gap: the change is missed
    assert feed("CCPP..PP", "CCCCCCPP")["missed"] == 1
