"""The hindsight ceilings (streamplace.evaluate.hindsight): the best plain HMM on a drive,
chosen with its own labels; and the map's, the room of the training map at the drive's own
map poses."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from streamplace.classifier.modelfile import load_model
from streamplace.cold import PlaceLabel, Pose
from streamplace.evaluate.hindsight import (
    HINDSIGHT_PRIOR_EXPONENTS,
    HINDSIGHT_STAYS,
    HINDSIGHT_TEMPERATURES,
    hindsight_hmm,
    map_ceiling,
)
from streamplace.logs import iter_frames

RECORDINGS = Path(__file__).resolve().parents[2] / "recordings"


def posteriors(rooms: list[int], sure: float = 0.7) -> list[list[float] | None]:
    out: list[list[float] | None] = []
    for r in rooms:
        p = [(1.0 - sure) / 2] * 3
        p[r] = sure
        out.append(p)
    return out


def test_isolated_errors_are_filtered_out_with_a_sticky_stay() -> None:
    truth = [0] * 20 + [1] * 20
    seen = list(truth)
    for k in (5, 12, 27, 33):  # one wrong frame now and then
        seen[k] = 2
    best = hindsight_hmm(posteriors(seen), truth, [1 / 3] * 3)
    assert best is not None
    # per frame: 36 of 40; filtered, every frame but at most the one the room changes at
    assert best["accuracy"] >= 39 / 40
    assert best["stay"] >= 0.8
    assert (
        best["temperature"] in HINDSIGHT_TEMPERATURES
        and best["prior_exponent"] in HINDSIGHT_PRIOR_EXPONENTS
    )


def test_a_room_the_model_does_not_know_counts_wrong_and_unlabelled_frames_not_at_all() -> None:
    seen = [0] * 10
    truth: list[int | None] = [0] * 5 + [-1] * 3 + [None] * 2
    best = hindsight_hmm(posteriors(seen), truth, [1 / 3] * 3)
    assert best is not None and best["accuracy"] == 5 / 8


def test_nothing_to_score_is_none() -> None:
    assert hindsight_hmm(posteriors([0, 1]), [None, None], [0.5, 0.25, 0.25]) is None
    assert hindsight_hmm([None, None], [0, 1], [0.5, 0.25, 0.25]) is None


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.integers(0, 2), min_size=1, max_size=30),
    st.lists(st.integers(0, 2), min_size=1, max_size=30),
    st.floats(0.4, 0.99),
)
def test_the_ceiling_is_an_accuracy_of_the_grid(
    seen: list[int], truth: list[int], sure: float
) -> None:
    n = min(len(seen), len(truth))
    best = hindsight_hmm(posteriors(seen[:n], sure), truth[:n], [0.5, 0.3, 0.2])
    assert best is not None
    assert 0.0 <= best["accuracy"] <= 1.0
    assert best["stay"] in HINDSIGHT_STAYS
    # a multiple of 1/n: the share of the labelled frames right
    assert np.isclose(best["accuracy"] * n, round(best["accuracy"] * n))


def test_the_map_ceiling_reads_the_room_at_the_drive_s_own_map_poses() -> None:
    model = load_model(RECORDINGS / "model.safetensors")
    frames = list(iter_frames(RECORDINGS / "twin3-gap.mcap"))  # a drive of the map's lab
    ceiling = map_ceiling(frames, model)
    assert ceiling is not None
    assert ceiling["frames"] == sum(f.label is not None for f in frames) == len(frames)
    assert ceiling["maps"] == ["twin3"] and ceiling["accuracy"] == 1.0
    # a room the model does not know counts wrong; an unlabelled frame not at all
    first = frames[0]
    assert first.label is not None
    unknown = dataclasses.replace(first, label=PlaceLabel.parse("KT-A"))
    unlabelled = dataclasses.replace(frames[1], label=None)
    mixed = map_ceiling([unknown, unlabelled, *frames[2:]], model)
    assert mixed is not None and mixed["frames"] == len(frames) - 1
    assert mixed["accuracy"] == (len(frames) - 2) / (len(frames) - 1)


def test_no_map_pose_or_no_map_of_the_lab_is_no_map_ceiling() -> None:
    model = load_model(RECORDINGS / "model.safetensors")
    frames = list(iter_frames(RECORDINGS / "twin3-gap.mcap"))[:5]
    # a recording without map poses: the pose is the odometry's, or (0, 0, 0)
    as_odometry = [
        dataclasses.replace(f, pose=Pose(1.0, 2.0, 0.5), odom=Pose(1.0, 2.0, 0.5)) for f in frames
    ]
    at_origin = [dataclasses.replace(f, pose=Pose(0.0, 0.0, 0.0)) for f in frames]
    elsewhere = [dataclasses.replace(f, sequence="otherlab/seq1_cloudy2") for f in frames]
    for drive in (as_odometry, at_origin, elsewhere):
        assert map_ceiling(drive, model) is None
