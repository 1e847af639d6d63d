"""Transition models: the per-step matrix, the motion- and time-aware intervals, learning."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from profiles import examples
from temporal_strategies import dist, stochastic

from streamplace.errors import UsageError
from streamplace.temporal import (
    BayesFilter,
    Transitions,
    intervals_seconds,
    learned_transitions,
    predict,
    uniform_stay,
)

SETTINGS = settings(max_examples=examples(60), deadline=None)


@st.composite
def transitions(draw, step_metres=None):
    n_rooms = draw(st.integers(1, 6))
    return Transitions(draw(stochastic(n_rooms)), draw(dist(n_rooms)), step_metres=step_metres)


def test_uniform_stay_matrix():
    t = uniform_stay(4, 0.94)
    assert np.allclose(np.diag(t.matrix), 0.94)
    assert np.allclose(t.matrix[0, 1:], 0.02)
    assert np.allclose(t.matrix.sum(axis=1), 1.0)
    assert np.allclose(t.prior, 0.25)
    assert t.step_seconds == 0.204 and t.relax_seconds == 30.0 and t.step_metres is None
    assert np.array_equal(uniform_stay(1, 0.5).matrix, [[1.0]])


def test_arrays_are_read_only_copies():
    matrix = np.eye(2)
    t = Transitions(matrix, np.array([0.5, 0.5]))
    matrix[0, 0] = 7.0
    assert t.matrix[0, 0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        t.matrix[0, 0] = 0.0


@SETTINGS
@given(transitions(step_metres=0.1), st.floats(0.0, 1e4), st.floats(0.0, 10.0))
def test_at_is_row_stochastic(t, dt, moved):
    for m in (None, moved):
        matrix = t.at(dt, m)
        assert matrix.shape == (t.n_rooms, t.n_rooms)
        assert np.all(matrix >= 0.0)
        assert np.allclose(matrix.sum(axis=1), 1.0, atol=1e-12)


@SETTINGS
@given(transitions(), st.data())
def test_after_ten_minute_gap_prediction_is_the_prior(t, data):
    belief = data.draw(dist(t.n_rooms))
    assert np.allclose(predict(belief, t.at(600.0)), t.prior, atol=1e-6, rtol=0)
    assert np.allclose(predict(belief, t.at(600.0, 0.0)), t.prior, atol=1e-6, rtol=0)


def test_gap_relaxes_gradually():
    t = uniform_stay(3, 0.99, prior=[0.6, 0.3, 0.1])
    belief = np.array([0.0, 0.0, 1.0])
    assert np.array_equal(t.at(0.204), t.matrix)  # a nominal step uses T as is
    assert np.array_equal(t.at(0.1), t.matrix)
    w = np.exp(-(30.204 - 0.204) / 30.0)
    expected = w * t.matrix.T @ belief + (1 - w) * t.prior
    assert np.allclose(predict(belief, t.at(30.204)), expected, atol=1e-14)
    assert abs(t.relax_weight(30.204) - np.exp(-1.0)) < 1e-12
    # with tau = inf there is no relaxation at all
    frozen = Transitions(t.matrix, t.prior, relax_seconds=np.inf)
    assert np.array_equal(frozen.at(1e6), t.matrix)


@SETTINGS
@given(transitions(step_metres=0.2))
def test_not_moving_keeps_the_room(t):
    assert np.array_equal(t.at(0.204, 0.0), np.eye(t.n_rooms))
    assert np.allclose(t.at(0.204, 0.2), t.matrix, atol=1e-15)
    assert np.allclose(t.at(0.204, 5.0), t.matrix, atol=1e-15)  # capped at one step
    half = t.at(0.204, 0.1)
    assert np.allclose(half, 0.5 * np.eye(t.n_rooms) + 0.5 * t.matrix, atol=1e-15)


def test_moved_is_ignored_without_step_metres():
    t = uniform_stay(3, 0.9)
    assert np.array_equal(t.at(0.204, 0.0), t.matrix)


def test_stack_matches_at():
    t = uniform_stay(3, 0.9, step_metres=0.1)
    dts = [0.2, 5.0, 100.0]
    moved = [0.05, np.nan, 0.0]
    stack = t.stack(dts, moved)
    assert stack.shape == (3, 3, 3)
    assert np.array_equal(stack[0], t.at(0.2, 0.05))
    assert np.array_equal(stack[1], t.at(5.0))
    assert np.array_equal(stack[2], t.at(100.0, 0.0))


def test_learned_counts_stay_within_sequences():
    # room 0 -> 1 in sequence a, room 2 -> 3 in b; b starting right after a ended in 1 must
    # not count as 1 -> 2.
    a = np.array([0, 0, 0, 1, 1, 1], dtype=np.int64)
    b = np.array([2, 2, 3, 3, -1, 0], dtype=np.int64)
    t = learned_transitions([a, b], 4, pseudo_count=0.0, floor=1e-4, prior_pseudo_count=0.0)
    assert np.allclose(t.matrix.sum(axis=1), 1.0)
    assert abs(t.matrix[1, 2] - 1e-4) < 1e-12  # across the boundary: only the floor
    assert abs(t.matrix[3, 0] - 1e-4) < 1e-12  # across an unknown label: only the floor
    scale = 1 - 4 * 1e-4
    assert abs(t.matrix[0, 1] - (scale * 1 / 3 + 1e-4)) < 1e-12
    assert abs(t.matrix[0, 0] - (scale * 2 / 3 + 1e-4)) < 1e-12
    assert abs(t.matrix[1, 1] - (scale + 1e-4)) < 1e-12  # room 1 never left: stays
    # frequencies: 0 x4, 1 x3, 2 x2, 3 x2 (the -1 is not counted)
    assert np.allclose(t.prior, np.array([4, 3, 2, 2]) / 11)


@settings(max_examples=examples(40), deadline=None)
@given(
    st.lists(st.lists(st.integers(-1, 4), max_size=30), min_size=1, max_size=4),
    st.floats(0.0, 5.0),
)
def test_learned_rows_stochastic_and_non_adjacent_small(sequences, pseudo):
    arrays = [np.array(s, dtype=np.int64) for s in sequences]
    t = learned_transitions(arrays, 5, pseudo_count=pseudo, floor=1e-4)
    assert np.allclose(t.matrix.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(t.matrix >= 1e-4 - 1e-15)
    adjacent = np.eye(5, dtype=bool)
    for s in arrays:
        for i, j in itertools.pairwise(s):
            if i >= 0 and j >= 0:
                adjacent[i, j] = True
    assert np.all(t.matrix[~adjacent] <= 1e-4 + 1e-15)
    assert np.all(t.prior > 0) and abs(t.prior.sum() - 1) < 1e-12


def test_learned_step_seconds_from_times():
    labels = [np.zeros(4, dtype=np.int64), np.zeros(3, dtype=np.int64)]
    ns = np.array([0, 204_000_000, 408_000_000, 5_000_000_000], dtype=np.int64)
    secs = np.array([10.0, 10.2, 10.4])
    t = learned_transitions(labels, 2, times=[ns, secs])
    assert abs(t.step_seconds - 0.204) < 1e-9
    assert learned_transitions(labels, 2).step_seconds == 0.204
    assert np.allclose(intervals_seconds(ns), [0.204, 0.204, 4.592])


def test_the_filter_uses_the_interval_model():
    t = uniform_stay(3, 0.9, prior=[0.5, 0.25, 0.25], step_metres=0.1)
    f = BayesFilter(t)
    f.step(np.array([0.0, 1.0, 0.0]), dt=0.0)
    assert np.array_equal(f.step(None, 0.204, moved=0.0), [0.0, 1.0, 0.0])
    assert np.allclose(f.step(None, 3600.0), t.prior, atol=1e-6)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: uniform_stay(3, 0.0), "stay must be in"),
        (lambda: uniform_stay(3, 1.5), "stay must be in"),
        (lambda: uniform_stay(0, 0.9), "n_rooms"),
        (lambda: uniform_stay(2, 0.9, prior=[0.2, 0.2]), "prior must sum to 1"),
        (lambda: uniform_stay(2, 0.9, prior=[1.0]), "shape"),
        (lambda: Transitions(np.array([[0.5, 0.4], [0, 1]]), np.array([0.5, 0.5])), "row 0"),
        (lambda: Transitions(np.ones((2, 3)) / 3, np.array([0.5, 0.5])), "shape"),
        (lambda: Transitions(np.eye(2), np.array([0.5, 0.5]), step_seconds=0), "step_seconds"),
        (lambda: Transitions(np.eye(2), np.array([0.5, 0.5]), relax_seconds=-1), "relax"),
        (lambda: Transitions(np.eye(2), np.array([0.5, np.nan])), "finite"),
        (lambda: Transitions(np.eye(2), np.array([0.5, 0.5]), step_metres=0.0), "step_metres"),
        (lambda: uniform_stay(2, 0.9).at(-1.0), "dt_seconds"),
        (lambda: uniform_stay(2, 0.9, step_metres=1.0).at(1.0, -0.5), "moved_metres"),
        (lambda: learned_transitions([np.array([0, 3])], 3), "outside -1..2"),
        (lambda: learned_transitions([np.array([0.0, 1.0])], 3), "integer"),
        (lambda: learned_transitions([np.array([0, 1])], 3, floor=0.0), "floor"),
        (lambda: learned_transitions([np.array([0, 1])], 3, floor=0.5), "floor"),
        (lambda: learned_transitions([np.array([0])], 3, times=[[0.0]], step_seconds=1), "both"),
    ],
)
def test_bad_parameters_raise_usage_error(make, message):
    with pytest.raises(UsageError, match=message) as info:
        make()
    assert "\n" not in str(info.value)
