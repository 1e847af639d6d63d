"""Baselines on the DBN codes: SVM (poly 2), kNN (L1), bagging, AdaBoost."""

from __future__ import annotations

import numpy as np
import pytest

from streamplace.classifier.baselines import (
    BASELINES,
    PIXEL_BASELINES,
    BaselineConfig,
    fit_baseline,
    unfit_reason,
)

FAST = BaselineConfig(bagging_estimators=8, adaboost_estimators=30, adaboost_depth=2)


def clusters(n: int, d: int, r: int, seed: int, spread: float = 0.15):
    rng = np.random.default_rng(seed)
    centers = rng.random((r, d))
    y = rng.integers(0, r, n)
    return (centers[y] + rng.normal(0.0, spread, (n, d))).clip(0, 1), y


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_each_baseline_learns_and_gives_a_posterior_over_the_label_set(name):
    x, y = clusters(450, 12, 3, seed=1)
    model = fit_baseline(name, x[:300], y[:300], n_classes=4, config=FAST)  # class 3 unseen
    p = model.posterior(x[300:])
    assert p.shape == (150, 4)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-9)
    assert (p[:, 3] == 0).all()
    assert (p.argmax(axis=1) == y[300:]).mean() > 0.9


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_same_seed_same_posterior(name):
    x, y = clusters(200, 8, 3, seed=2, spread=0.4)
    a = fit_baseline(name, x, y, 3, FAST).posterior(x)
    b = fit_baseline(name, x, y, 3, FAST).posterior(x)
    np.testing.assert_array_equal(a, b)


def test_knn_uses_the_l1_distance():
    # From the query (0, 0): a = (2, 2) is nearer in L2 (2.83 < 3.5), b = (3.5, 0) in L1 (3.5 < 4).
    x = np.array([[2.0, 2.0], [3.5, 0.0]])
    y = np.array([0, 1])
    model = fit_baseline("knn-l1", x, y, 2, BaselineConfig(knn_neighbors=1))
    assert model.posterior(np.array([[0.0, 0.0]])).argmax() == 1


def test_svm_is_degree_2_polynomial():
    # XOR-like quadrants: no linear separator, but x1*x2 separates them (a degree-2 term).
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (400, 2))
    y = (x[:, 0] * x[:, 1] > 0).astype(np.int64)
    model = fit_baseline("svm-poly2", x[:300], y[:300], 2, BaselineConfig(svm_c=10.0))
    assert (model.posterior(x[300:]).argmax(axis=1) == y[300:]).mean() > 0.9


def test_unknown_baseline_is_refused():
    with pytest.raises(ValueError, match="unknown baseline"):
        fit_baseline("forest", np.zeros((2, 2)), np.array([0, 1]), 2)


@pytest.mark.parametrize("name", [*BASELINES, *PIXEL_BASELINES])
def test_a_baseline_with_no_reason_against_it_fits_a_rare_room(name) -> None:
    """Each baseline either fits a training set whose rarest room has one frame, or says
    why not (unfit_reason): nothing else is raised by scikit-learn."""
    rng = np.random.default_rng(0)
    y = np.array([0] * 30 + [1] * 30 + [2], dtype=np.int64)
    x = rng.normal(size=(len(y), 768 if name in PIXEL_BASELINES else 16)) * 40 + 128
    x[:, 0] += 60 * y
    rooms = ["CR", "KT", "PA"]
    reason = unfit_reason(name, y, rooms)
    if reason is None:
        fitted = fit_baseline(name, x, y, 3)
        assert fitted.posterior(x[:2]).shape == (2, 3)
    else:
        assert name == "svm-poly2"
        assert reason.endswith("; PA has 1")


def test_the_svm_needs_five_frames_of_each_room_and_knn_its_neighbours() -> None:
    rooms = ["CR", "KT", "PA"]
    five = np.repeat([0, 1, 2], 5)
    assert unfit_reason("svm-poly2", five, rooms) is None
    assert unfit_reason("svm-poly2", five[1:], rooms) == (
        "Platt scaling on 5 folds needs 5 training frames of each room; CR has 4"
    )
    assert unfit_reason("svm-poly2", np.array([0] * 9 + [2] * 3), rooms).endswith("PA has 3")
    assert unfit_reason("knn-l1", np.repeat([0, 1], 5), rooms) is None
    assert unfit_reason("knn-l1", np.repeat([0, 1], [5, 4]), rooms) == (
        "9 training frames, fewer than its 10 neighbours"
    )
    for name in ("bagging", "adaboost", "pixels-1nn", "pixels-logreg"):
        assert unfit_reason(name, np.array([0, 1]), rooms) is None
