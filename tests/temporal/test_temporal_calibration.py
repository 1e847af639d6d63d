"""Tempering, likelihoods from posteriors, and fitting the temperature."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from profiles import examples
from temporal_strategies import vector, wild

from streamplace.errors import UsageError
from streamplace.temporal import fit_temperature, likelihood, temper

SETTINGS = settings(max_examples=examples(60), deadline=None)


def softmax(z):
    e = np.exp(z - z.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def test_temper_is_temperature_scaling_of_logits():
    rng = np.random.default_rng(0)
    logits = rng.normal(size=(20, 5)) * 4
    for t in (0.3, 1.0, 2.0, 7.5):
        assert np.allclose(temper(softmax(logits), t), softmax(logits / t), atol=1e-12)
    p = np.array([0.7, 0.2, 0.1])
    assert np.allclose(temper(p, 2.0), np.sqrt(p) / np.sqrt(p).sum())


def test_temper_zeros():
    assert np.array_equal(temper(np.array([0.0, 1.0, 0.0]), 3.0), [0.0, 1.0, 0.0])
    assert np.allclose(temper(np.array([0.0, 0.0, 0.0]), 0.5), 1 / 3)
    rows = temper(np.array([[0.0, 0.0], [0.2, 0.0]]), 2.0)
    assert np.array_equal(rows, [[0.5, 0.5], [1.0, 0.0]])


@SETTINGS
@given(st.integers(1, 6).flatmap(lambda r: vector(r, wild)), st.floats(0.05, 20.0))
def test_temper_and_likelihood_are_finite(p, t):
    q = temper(p, t)
    assert np.all(np.isfinite(q)) and np.all(q >= 0) and abs(q.sum() - 1) < 1e-12
    if p.sum() > 0:
        assert np.all(q[p == 0] == 0.0)  # a zero stays zero (positives may underflow)
    else:
        assert np.allclose(q, 1.0 / p.size)
    prior = np.arange(1, p.size + 1, dtype=float)
    lik = likelihood(p, prior / prior.sum(), t)
    assert np.all(np.isfinite(lik)) and np.all(lik >= 0) and lik.max() == 1.0


def test_likelihood_divides_by_the_prior():
    prior = np.array([0.5, 0.25, 0.25])
    post = np.array([[0.5, 0.25, 0.25], [0.2, 0.4, 0.4], [0.0, 0.0, 0.0]])
    lik = likelihood(post, prior, 1.0)
    assert np.allclose(lik[0], 1.0)  # the posterior equals the prior: no evidence
    assert np.allclose(lik[1], [0.2 / 0.5 / 1.6, 1.0, 1.0])
    assert np.allclose(lik[2], [0.5, 1.0, 1.0])  # uniform posterior -> 1 / prior
    expected = np.sqrt(post[1]) / prior  # the posterior is tempered, then divided
    assert np.allclose(likelihood(post[1], prior, 2.0), expected / expected.max())


def test_the_prior_exponent_says_how_much_prior_is_divided_out():
    prior = np.array([0.5, 0.25, 0.25])
    post = np.array([0.2, 0.4, 0.4])
    assert np.array_equal(likelihood(post, prior, 2.0, 1.0), likelihood(post, prior, 2.0))
    for b in (0.0, 0.25, 0.5):
        expected = np.sqrt(post) / prior**b
        assert np.allclose(likelihood(post, prior, 2.0, b), expected / expected.max())
    # b = 0: the tempered posterior itself; a uniform posterior is then no evidence at all
    assert np.allclose(likelihood(np.full(3, 1 / 3), prior, 8.0, 0.0), 1.0)
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(UsageError, match="prior_exponent must be in"):
            likelihood(post, prior, 1.0, bad)


@pytest.mark.parametrize("t_true", [0.5, 2.0, 4.0])
def test_fit_temperature_recovers_a_known_temperature(t_true):
    rng = np.random.default_rng(12)
    n, r = 6000, 6
    logits = rng.normal(size=(n, r)) * 3.0
    truth_p = softmax(logits / t_true)
    truth = (rng.random(n)[:, None] > np.cumsum(truth_p, axis=1)).sum(axis=1)
    truth[:50] = -1  # unknown frames are ignored
    fitted = fit_temperature(softmax(logits), truth)
    assert abs(np.log(fitted / t_true)) < 0.08, fitted
    # deterministic
    assert fit_temperature(softmax(logits), truth) == fitted


def test_fit_temperature_is_the_nll_minimum():
    rng = np.random.default_rng(3)
    logits = rng.normal(size=(500, 4)) * 5.0
    truth = rng.integers(0, 4, 500)
    post = softmax(logits)
    fitted = fit_temperature(post, truth)

    def nll(t):
        return -np.mean(np.log(temper(post, t)[np.arange(500), truth]))

    assert nll(fitted) <= min(nll(t) for t in np.geomspace(0.05, 20, 400)) + 1e-9
    # random labels on confident posteriors: a hot temperature
    assert fitted > 3.0


def test_fit_temperature_respects_bounds():
    post = np.array([[0.9, 0.1], [0.8, 0.2]])
    truth = np.array([0, 0])
    assert fit_temperature(post, truth, bounds=(0.5, 2.0)) == pytest.approx(0.5)
    assert fit_temperature(np.array([[0.9, 0.1]]), np.array([1]), bounds=(0.5, 2.0)) == 2.0


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: temper(np.array([0.5, 0.5]), 0.0), "temperature"),
        (lambda: temper(np.array([0.5, -0.5]), 1.0), ">= 0"),
        (lambda: temper(np.array([0.5, np.nan]), 1.0), "finite"),
        (lambda: likelihood(np.array([0.5, 0.5]), np.array([1.0, 0.0]), 1.0), "prior must be > 0"),
        (lambda: likelihood(np.array([0.5, 0.5]), np.array([1.0]), 1.0), "shape"),
        (lambda: fit_temperature(np.ones((3, 2)) / 2, np.array([0, 1])), "truth must have shape"),
        (lambda: fit_temperature(np.ones((2, 2)) / 2, np.array([0, 2])), "outside"),
        (lambda: fit_temperature(np.ones((2, 2)) / 2, np.array([-1, -1])), "at least one"),
        (lambda: fit_temperature(np.ones((2, 2)) / 2, np.array([0, 1]), bounds=(2, 1)), "bounds"),
    ],
)
def test_bad_parameters_raise_usage_error(make, message):
    with pytest.raises(UsageError, match=message) as info:
        make()
    assert "\n" not in str(info.value)
