"""The hindsight ceiling (streamplace.evaluate.hindsight): the best plain HMM on a drive,
chosen with its own labels."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from streamplace.evaluate.hindsight import (
    HINDSIGHT_PRIOR_EXPONENTS,
    HINDSIGHT_STAYS,
    HINDSIGHT_TEMPERATURES,
    hindsight_hmm,
)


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
