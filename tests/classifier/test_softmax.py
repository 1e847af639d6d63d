"""Softmax regression with weight decay (thesis eq. 2.27-2.30)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from streamplace.classifier.configs import SoftmaxConfig
from streamplace.classifier.softmax import fit_softmax


def clusters(n: int, d: int, r: int, seed: int, spread: float = 0.35):
    rng = np.random.default_rng(seed)
    centers = rng.random((r, d))
    y = rng.integers(0, r, n)
    x = (centers[y] + rng.normal(0.0, spread, (n, d))).astype(np.float32)
    return x, y


@pytest.mark.slow
def test_learns_separable_classes_and_generalizes():
    x, y = clusters(1200, 32, 5, seed=1)
    model = fit_softmax(x[:800], y[:800], 5)
    p = model.posterior(torch.from_numpy(x[800:])).numpy()
    assert p.shape == (400, 5)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-12)
    assert (p.argmax(axis=1) == y[800:]).mean() > 0.95


def test_optimum_has_zero_gradient_of_eq_2_27():
    """At the returned θ the analytic gradient (eq. 2.29 plus the decay term) vanishes."""
    x, y = clusters(600, 16, 4, seed=2, spread=0.8)  # overlapping: a non-trivial optimum
    lam = 1e-2
    model = fit_softmax(x, y, 4, SoftmaxConfig(weight_decay=lam))
    w = model.weights.double().numpy()
    b = model.bias.double().numpy()
    xd = x.astype(np.float64)
    logits = xd @ w + b
    p = np.exp(logits - logits.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    onehot = np.eye(4)[y]
    grad_w = -xd.T @ (onehot - p) / len(y) + lam * w
    grad_b = -(onehot - p).mean(axis=0) + lam * b
    assert np.abs(grad_w).max() < 1e-4
    assert np.abs(grad_b).max() < 1e-4
    # and it is not the trivial start
    assert np.abs(w).max() > 0.1


@pytest.mark.slow
def test_weight_decay_shrinks_the_weights():
    x, y = clusters(500, 16, 3, seed=3)
    small = fit_softmax(x, y, 3, SoftmaxConfig(weight_decay=1e-4))
    large = fit_softmax(x, y, 3, SoftmaxConfig(weight_decay=1e-1))
    assert float(large.weights.norm()) < 0.5 * float(small.weights.norm())


@pytest.mark.slow
def test_deterministic_bits():
    x, y = clusters(500, 16, 3, seed=4, spread=0.7)
    a = fit_softmax(x, y, 3)
    b = fit_softmax(x, y, 3)
    assert torch.equal(a.weights, b.weights)
    assert torch.equal(a.bias, b.bias)


@pytest.mark.slow
def test_frame_alone_equals_frame_in_batch():
    x, y = clusters(300, 16, 3, seed=5)
    model = fit_softmax(x, y, 3)
    batch = model.posterior(torch.from_numpy(x)).numpy()
    for i in (0, 17, 299):
        alone = model.posterior(torch.from_numpy(x[i : i + 1])).numpy()
        np.testing.assert_allclose(alone[0], batch[i], atol=1e-12)


@pytest.mark.slow
def test_class_without_examples_stays_finite_and_unlikely():
    x, y = clusters(300, 8, 3, seed=6)
    model = fit_softmax(x, y, 4)  # class 3 never appears
    p = model.posterior(torch.from_numpy(x)).numpy()
    assert np.isfinite(model.weights.numpy()).all()
    assert p[:, 3].max() < 0.05


@pytest.mark.parametrize(
    ("labels", "n_classes"),
    [(np.array([0, 1, 5]), 3), (np.array([-1, 0, 1]), 3), (np.array([0, 1]), 2)],
)
def test_bad_labels_are_refused(labels, n_classes):
    x = np.zeros((3, 4), dtype=np.float32)
    with pytest.raises(ValueError, match="labels"):
        fit_softmax(x, labels, n_classes)


def test_negative_weight_decay_is_refused():
    with pytest.raises(ValueError, match="weight_decay"):
        SoftmaxConfig(weight_decay=-1.0)
