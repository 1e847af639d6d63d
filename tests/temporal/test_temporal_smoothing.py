"""Filter, forward-backward and Viterbi against brute-force enumeration of room sequences."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from profiles import examples
from temporal_strategies import (
    hmm_case,
    is_distribution,
    marginals,
    path_probabilities,
    prefixes_possible,
    stochastic,
)

from streamplace.errors import UsageError
from streamplace.temporal import (
    BayesFilter,
    Transitions,
    forward_backward,
    forward_filter,
    uniform_stay,
    viterbi,
)

SETTINGS = settings(max_examples=examples(80), deadline=None)


@SETTINGS
@given(hmm_case())
@pytest.mark.slow
def test_against_brute_force(case):
    liks, matrices, prior, observed = case
    assume(prefixes_possible(liks, matrices, prior, observed))
    n_frames, n_rooms = liks.shape
    table = path_probabilities(liks, matrices, prior, observed)
    exact = marginals(table, n_frames, n_rooms)

    filtered = forward_filter(liks, matrices, prior, observed)
    smoothed = forward_backward(liks, matrices, prior, observed)
    path = viterbi(liks, matrices, prior, observed)

    assert np.allclose(filtered[-1], exact[-1], atol=1e-12)
    assert np.allclose(smoothed, exact, atol=1e-12)
    assert np.allclose(smoothed[-1], filtered[-1], atol=1e-12)
    for t in range(n_frames):  # filtered marginal of every prefix
        prefix = path_probabilities(liks[: t + 1], matrices[:t], prior, observed[: t + 1])
        assert np.allclose(filtered[t], marginals(prefix, t + 1, n_rooms)[t], atol=1e-12)
    best = max(table.values())
    assert path.dtype == np.int64 and path.shape == (n_frames,)
    assert table[tuple(int(x) for x in path)] == pytest.approx(best, rel=1e-9)


@pytest.mark.slow
@SETTINGS
@given(hmm_case(max_rooms=5, max_frames=10))
def test_batch_results_are_distributions_even_when_impossible(case):
    liks, matrices, prior, observed = case
    n_rooms = prior.size
    filtered = forward_filter(liks, matrices, prior, observed)
    smoothed = forward_backward(liks, matrices, prior, observed)
    path = viterbi(liks, matrices, prior, observed)
    for row in (*filtered, *smoothed):
        assert is_distribution(row, n_rooms)
    assert np.all((path >= 0) & (path < n_rooms))
    assert np.allclose(smoothed[-1], filtered[-1], atol=1e-12)


@pytest.mark.slow
@SETTINGS
@given(hmm_case(max_rooms=5, max_frames=10), st.data())
def test_batch_filter_equals_streaming_filter(case, data):
    liks, _, prior, observed = case
    n_frames, n_rooms = liks.shape
    model = Transitions(data.draw(stochastic(n_rooms)), prior, step_metres=0.25)
    dts = data.draw(st.lists(st.floats(0.0, 300.0), min_size=n_frames, max_size=n_frames))
    moved = data.draw(st.lists(st.floats(0.0, 1.0), min_size=n_frames, max_size=n_frames))
    f = BayesFilter(model)
    streamed = [f.step(liks[t] if observed[t] else None, dts[t], moved[t]) for t in range(n_frames)]
    batch = forward_filter(liks, model.stack(dts[1:], moved[1:]), prior, observed)
    assert np.allclose(np.array(streamed), batch, atol=1e-15)


def test_rejected_frames_equal_uniform_likelihoods():
    rng = np.random.default_rng(5)
    liks = rng.random((8, 3))
    observed = np.array([True, False, True, True, False, False, True, True])
    uniform = liks.copy()
    uniform[~observed] = 1.0
    t = uniform_stay(3, 0.9)
    nan_rows = liks.copy()
    nan_rows[~observed] = np.nan  # ignored rows may hold anything
    a = forward_backward(nan_rows, t.matrix, t.prior, observed)
    b = forward_backward(uniform, t.matrix, t.prior)
    assert np.array_equal(a, b)
    assert np.array_equal(
        viterbi(nan_rows, t.matrix, t.prior, observed), viterbi(uniform, t.matrix, t.prior)
    )


def test_smoothing_fixes_an_isolated_error():
    t = uniform_stay(3, 0.98)
    liks = np.tile([0.9, 0.05, 0.05], (9, 1))
    liks[4] = [0.05, 0.9, 0.05]  # one confident wrong frame
    assert np.array_equal(np.argmax(forward_backward(liks, t.matrix, t.prior), axis=1), [0] * 9)
    assert np.array_equal(viterbi(liks, t.matrix, t.prior), [0] * 9)


def test_viterbi_ties_go_to_the_lowest_index():
    t = uniform_stay(3, 0.5)
    assert np.array_equal(viterbi(np.ones((4, 3)), t.matrix, t.prior), [0, 0, 0, 0])


def test_long_sequence_does_not_underflow():
    rng = np.random.default_rng(1)
    liks = rng.random((5000, 4)) * 1e-3
    t = uniform_stay(4, 0.95)
    smoothed = forward_backward(liks, t.matrix, t.prior)
    assert np.all(np.isfinite(smoothed)) and np.allclose(smoothed.sum(axis=1), 1.0)
    assert viterbi(liks, t.matrix, t.prior).shape == (5000,)


def test_empty_sequence():
    t = uniform_stay(2, 0.9)
    assert forward_backward(np.zeros((0, 2)), t.matrix, t.prior).shape == (0, 2)
    assert viterbi(np.zeros((0, 2)), t.matrix, t.prior).shape == (0,)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: forward_backward(np.ones((3, 2)), np.eye(3), [0.5, 0.5]), "matrices"),
        (
            lambda: forward_backward(np.ones((3, 2)), np.stack([np.eye(2)] * 3), [0.5, 0.5]),
            r"\(2, 2, 2\)",
        ),
        (lambda: forward_backward(np.ones((3, 3)), np.eye(2), [0.5, 0.5]), "likelihoods"),
        (lambda: viterbi(np.ones((3, 2)), np.eye(2), [0.5, 0.5], observed=[1, 0, 1]), "boolean"),
        (lambda: forward_filter(-np.ones((3, 2)), np.eye(2), [0.5, 0.5]), ">= 0"),
        (lambda: forward_filter(np.ones((3, 2)), [[0.5, 0.6], [0, 1]], [0.5, 0.5]), "row 0"),
    ],
)
def test_bad_parameters_raise_usage_error(make, message):
    with pytest.raises(UsageError, match=message) as info:
        make()
    assert "\n" not in str(info.value)
