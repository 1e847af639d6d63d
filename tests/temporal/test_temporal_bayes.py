"""The forward filter: always a distribution, uniform evidence is no evidence, eq. 2.7."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from profiles import examples
from temporal_strategies import dist, is_distribution, stochastic, vector, wild

from streamplace.errors import UsageError
from streamplace.temporal import BayesFilter, Transitions, predict, uniform_stay, update

SETTINGS = settings(max_examples=examples(60), deadline=None)
rooms = st.integers(1, 6)


@SETTINGS
@given(rooms.flatmap(lambda r: st.tuples(dist(r), stochastic(r), vector(r, wild))))
def test_predict_update_give_a_distribution(case):
    belief, matrix, lik = case
    before = (belief.copy(), matrix.copy(), lik.copy())
    predicted = predict(belief, matrix)
    posterior = update(predicted, lik)
    assert is_distribution(predicted, belief.size)
    assert is_distribution(posterior, belief.size)
    for a, b in zip(before, (belief, matrix, lik), strict=True):
        assert np.array_equal(a, b)  # inputs untouched


@SETTINGS
@given(rooms.flatmap(lambda r: st.tuples(dist(r), stochastic(r))), st.floats(1e-300, 1e300))
def test_uniform_likelihood_leaves_the_prediction(case, level):
    belief, matrix = case
    predicted = predict(belief, matrix)
    assert np.allclose(update(predicted, np.full(belief.size, level)), predicted, atol=1e-15)


def test_update_is_bayes_rule_and_scale_free():
    prior = np.array([0.5, 0.3, 0.2])
    lik = np.array([0.1, 0.6, 0.3])
    expected = prior * lik / (prior * lik).sum()
    assert np.allclose(update(prior, lik), expected, atol=1e-15)
    assert np.allclose(update(prior, lik * 1e-250), expected, atol=1e-15)
    assert np.allclose(update(prior, lik * 1e250), expected, atol=1e-15)


def test_contradicting_evidence_returns_the_prior():
    prior = np.array([1.0, 0.0, 0.0])
    assert np.array_equal(update(prior, np.array([0.0, 1.0, 1.0])), prior)
    assert np.array_equal(update(prior, np.zeros(3)), prior)


def test_predict_is_transpose_product():
    matrix = np.array([[0.9, 0.1, 0.0], [0.0, 0.5, 0.5], [0.2, 0.0, 0.8]])
    belief = np.array([0.2, 0.3, 0.5])
    assert np.allclose(predict(belief, matrix), matrix.T @ belief, atol=1e-15)


@SETTINGS
@given(
    rooms.flatmap(
        lambda r: st.tuples(
            stochastic(r),
            dist(r),
            st.lists(st.one_of(st.none(), vector(r, wild)), min_size=1, max_size=12),
        )
    ),
    st.lists(st.floats(0.0, 1e4), min_size=12, max_size=12),
)
def test_filter_always_holds_a_distribution(case, dts):
    matrix, prior, liks = case
    f = BayesFilter(Transitions(matrix, prior, step_metres=0.3))
    assert is_distribution(f.belief, prior.size)
    for lik, dt in zip(liks, dts, strict=False):
        belief = f.step(lik, dt, moved=dt / 100)
        assert is_distribution(belief, prior.size)
        assert np.array_equal(belief, f.belief)


def test_first_step_predicts_the_prior_then_eq_2_7():
    t = uniform_stay(3, 0.8, prior=[0.2, 0.3, 0.5])
    f = BayesFilter(t)
    lik0 = np.array([0.6, 0.3, 0.1])
    b0 = f.step(lik0, dt=0.204)  # the first step ignores dt: prediction = prior
    assert np.allclose(b0, t.prior * lik0 / (t.prior * lik0).sum(), atol=1e-15)
    lik1 = np.array([0.1, 0.1, 0.8])
    b1 = f.step(lik1, dt=0.204)
    expected = lik1 * (t.matrix.T @ b0)
    assert np.allclose(b1, expected / expected.sum(), atol=1e-15)
    assert np.allclose(f.step(None, 0.204), t.matrix.T @ b1, atol=1e-15)  # rejected frame
    f.reset()
    assert np.array_equal(f.belief, t.prior)
    assert np.allclose(f.step(lik0, dt=5.0), b0, atol=1e-15)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: predict(np.array([0.5, 0.5]), np.eye(3)), "shape"),
        (lambda: predict(np.array([0.5, 0.6]), np.eye(2)), "sum to 1"),
        (lambda: update(np.array([0.5, 0.5]), np.array([1.0, -1.0])), ">= 0"),
        (lambda: update(np.array([0.5, 0.5]), np.array([1.0, np.inf])), "finite"),
        (lambda: update(np.array([0.5, 0.5]), np.ones(3)), "shape"),
        (lambda: BayesFilter(uniform_stay(2, 0.9)).step(np.ones(3), 0.2), "shape"),
        (lambda: BayesFilter("T"), "Transitions"),
    ],
)
def test_bad_parameters_raise_usage_error(make, message):
    with pytest.raises(UsageError, match=message) as info:
        make()
    assert "\n" not in str(info.value)
