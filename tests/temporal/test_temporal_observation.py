"""The observation models (switching, discounted, dwell, regimes) against brute-force enumeration of
their state sequences, written from each model's definition (not from its expanded matrix)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from profiles import examples

from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.temporal import Transitions
from streamplace.temporal.modelfit import (
    FitSettings,
    HeldOutSegments,
    Steps,
    fit_observation_model,
    model_filter,
    model_smooth,
    model_viterbi,
)
from streamplace.temporal.novelty import Novelty
from streamplace.temporal.observation import (
    HMM,
    REGIME_STAYS,
    Discounted,
    Dwell,
    ObservationModel,
    Regimes,
    Switching,
    model_from_parameters,
)
from tests.temporal.temporal_strategies import dist, stochastic, wild

positive = st.sampled_from([0.01, 0.1, 0.25, 0.5, 0.9, 1.0, 3.0])
probability = st.sampled_from([0.0, 0.1, 0.5, 0.9, 0.99, 1.0])


@st.composite
def models(draw: st.DrawFn) -> ObservationModel:
    kind = draw(st.sampled_from(["switching", "discounted", "dwell"]))
    if kind == "switching":
        return Switching(draw(probability), draw(probability), draw(st.sampled_from([0, 0.5, 1])))
    if kind == "discounted":
        return Discounted(
            Novelty(
                image_scale=draw(st.sampled_from([None, 0.01, 0.1])),
                metres_scale=draw(st.sampled_from([None, 0.2])),
                floor=draw(st.sampled_from([0.0, 0.3, 1.0])),
            )
        )
    return Dwell(draw(st.integers(0, 3)), draw(probability))


@st.composite
def cases(draw: st.DrawFn, max_rooms: int = 3, max_frames: int = 4):
    n_rooms = draw(st.integers(1, max_rooms))
    n = draw(st.integers(1, max_frames))
    liks = np.array([[draw(positive) for _ in range(n_rooms)] for _ in range(n)])
    novelty = np.array(
        [
            [
                draw(st.sampled_from([0.0, 0.01, 0.2, math.nan])),
                draw(st.sampled_from([0.0, 0.3])),
                0.0,
            ]
            for _ in range(n)
        ]
    )
    trans = Transitions(matrix=draw(stochastic(n_rooms)), prior=draw(dist(n_rooms, positive=True)))
    return draw(models()), trans, liks, novelty


def _steps(liks: np.ndarray, novelty: np.ndarray, trans: Transitions) -> Steps:
    n = liks.shape[0]
    dt = np.full(n, trans.step_seconds)
    return Steps(liks, np.ones(n, dtype=bool), dt, np.full(n, np.nan), novelty)


def _paths(model: ObservationModel, trans: Transitions, liks: np.ndarray, novelty: np.ndarray):
    """Every (room path, joint probability of its expanded states and the evidence), by the
    model's definition."""
    n, r = liks.shape
    t, pi = trans.matrix, trans.prior
    out = []
    if isinstance(model, Switching):
        m = np.array(
            [
                [model.stay_reliable, 1 - model.stay_reliable],
                [1 - model.stay_confused, model.stay_confused],
            ]
        )
        lc, lr = 1 - model.stay_confused, 1 - model.stay_reliable
        pm = np.array([0.5, 0.5]) if lc + lr == 0 else np.array([lc, lr]) / (lc + lr)
        for rooms in itertools.product(range(r), repeat=n):
            for modes in itertools.product(range(2), repeat=n):
                p = pi[rooms[0]] * pm[modes[0]]
                for k in range(n):
                    if k:
                        p *= t[rooms[k - 1], rooms[k]] * m[modes[k - 1], modes[k]]
                    e = liks[k, rooms[k]]
                    g = model.confused_exponent
                    broad = float(pi @ liks[k])
                    p *= e if modes[k] == 0 else broad ** (1 - g) * e**g
                out.append((rooms, p))
    elif isinstance(model, Discounted):
        w = model.novelty.weights(novelty)
        for rooms in itertools.product(range(r), repeat=n):
            p = pi[rooms[0]] * liks[0, rooms[0]] ** w[0]
            for k in range(1, n):
                p *= t[rooms[k - 1], rooms[k]] * liks[k, rooms[k]] ** w[k]
            out.append((rooms, p))
    else:
        assert isinstance(model, Dwell)
        d_max = model.min_dwell + 1
        if model.hazard == 0:
            start = np.eye(d_max)[-1]
        else:
            start = np.ones(d_max)
            start[-1] = 1 / model.hazard
            start /= start.sum()
        for rooms in itertools.product(range(r), repeat=n):
            for d0 in range(d_max):
                p = pi[rooms[0]] * start[d0] * liks[0, rooms[0]]
                d = d0
                for k in range(1, n):
                    a, b = rooms[k - 1], rooms[k]
                    h = model.hazard if d >= model.min_dwell and t[a, a] < 1 else 0.0
                    if a == b:
                        p *= 1 - h
                        d = min(d + 1, d_max - 1)
                    else:
                        p *= h * t[a, b] / (1 - t[a, a]) if h > 0 else 0.0
                        d = 0
                    p *= liks[k, b]
                out.append((rooms, p))
    return out


def _marginal(paths, n: int, r: int, upto: int, at: int) -> np.ndarray:
    """p(room_at | y_0..y_upto): paths' probabilities are summed over evidence beyond
    ``upto`` by the caller's choice of likelihoods (see below)."""
    m = np.zeros(r)
    for rooms, p in paths:
        m[rooms[at]] += p
    return m / m.sum()


@pytest.mark.slow
@settings(max_examples=examples(150), deadline=None)
@given(cases())
def test_filter_smoother_viterbi_match_brute_force(case):
    model, trans, liks, novelty = case
    n, r = liks.shape
    paths = _paths(model, trans, liks, novelty)
    total = sum(p for _, p in paths)
    assume(total > 1e-250)  # every path (almost) impossible: no posterior to compare with
    smoothed = model_smooth(model, trans, _steps(liks, novelty, trans))
    filtered = model_filter(model, trans, _steps(liks, novelty, trans))
    for k in range(n):
        expected = _marginal(paths, n, r, n - 1, k)
        np.testing.assert_allclose(smoothed[k], expected, rtol=1e-7, atol=1e-10)
        # filtered at k: the evidence after k made uniform
        cut = liks.copy()
        cut[k + 1 :] = 1.0
        prefix = _paths(model, trans, cut, novelty)
        np.testing.assert_allclose(
            filtered[k], _marginal(prefix, n, r, k, k), rtol=1e-7, atol=1e-10
        )
    # Viterbi: its room path carries the largest expanded-path probability
    path = tuple(int(x) for x in model_viterbi(model, trans, _steps(liks, novelty, trans)))
    best = max(p for _, p in paths)
    mine = max(p for rooms, p in paths if rooms == path)
    assert mine == pytest.approx(best, rel=1e-7)


@pytest.mark.slow
@settings(max_examples=examples(150), deadline=None)
@given(models(), st.integers(1, 4), st.integers(1, 6), st.data())
def test_belief_is_a_distribution_for_any_likelihood(model, n_rooms, n, data):
    trans = Transitions(matrix=data.draw(stochastic(n_rooms)), prior=data.draw(dist(n_rooms)))
    liks = np.array([[data.draw(wild) for _ in range(n_rooms)] for _ in range(n)])
    novelty = np.zeros((n, 3))
    steps = _steps(liks, novelty, trans)
    for beliefs in (model_filter(model, trans, steps), model_smooth(model, trans, steps)):
        assert np.all(np.isfinite(beliefs)) and np.all(beliefs >= 0)
        np.testing.assert_allclose(beliefs.sum(axis=1), 1.0, atol=1e-9)
    rooms = model_viterbi(model, trans, steps)
    assert rooms.shape == (n,) and np.all((rooms >= 0) & (rooms < n_rooms))


@pytest.mark.slow
@settings(max_examples=examples(100), deadline=None)
@given(cases(max_frames=5), st.data())
def test_a_uniform_likelihood_changes_nothing(case, data):
    model, trans, liks, novelty = case
    n = liks.shape[0]
    k = data.draw(st.integers(0, n - 1))
    uniform = liks.copy()
    uniform[k] = data.draw(positive)  # any constant row
    skipped = _steps(liks, novelty, trans)
    evidence = skipped.evidence.copy()
    evidence[k] = False
    skipped = Steps(liks, evidence, skipped.dt, skipped.moved, novelty)
    np.testing.assert_allclose(
        model_filter(model, trans, _steps(uniform, novelty, trans)),
        model_filter(model, trans, skipped),
        rtol=1e-9,
        atol=1e-12,
    )


def test_hmm_like_settings_equal_the_hmm():
    rng = np.random.default_rng(3)
    trans = Transitions(matrix=np.full((3, 3), 0.1) + 0.7 * np.eye(3), prior=np.ones(3) / 3)
    liks = rng.random((30, 3))
    steps = _steps(liks, rng.random((30, 3)), trans)
    hmm = model_filter(HMM(), trans, steps)
    for model in (Switching(0.9, 0.8, 1.0), Discounted(Novelty(floor=1.0))):
        np.testing.assert_allclose(model_filter(model, trans, steps), hmm, rtol=1e-12)


def test_a_repeated_view_adds_little_evidence():
    """A wrong view seen five times in a row: the discounted filter follows it less."""
    trans = Transitions(matrix=np.array([[0.95, 0.05], [0.05, 0.95]]), prior=np.array([0.5, 0.5]))
    liks = np.array([[0.9, 0.1]] * 5 + [[0.2, 0.8]] * 5)
    novelty = np.zeros((10, 3))
    novelty[0, 0] = novelty[5, 0] = math.inf
    steps = _steps(liks, novelty, trans)
    hmm = model_filter(HMM(), trans, steps)
    disc = model_filter(Discounted(Novelty(image_scale=0.05, floor=0.1)), trans, steps)
    assert disc[-1, 1] < hmm[-1, 1]


GRID = FitSettings(temperatures=(1.0, 4.0), prior_exponents=(0.0, 1.0))
BY_NLL = FitSettings(temperatures=(1.0, 4.0), prior_exponents=(0.0, 1.0), objective="nll")


@pytest.mark.slow
def test_fit_finds_a_model_no_worse_than_the_hmm_on_its_objective():
    rng = np.random.default_rng(0)
    truth = np.repeat(rng.integers(0, 3, 12), 15)
    n = truth.size
    post = np.full((n, 3), 0.15)
    wrong = (np.arange(n) // 5) % 4 == 0  # errors in runs of 5
    post[np.arange(n), np.where(wrong, (truth + 1) % 3, truth)] = 0.7
    trans = Transitions(matrix=np.full((3, 3), 0.01) + 0.97 * np.eye(3), prior=np.ones(3) / 3)
    times = np.arange(n) * 0.2
    novelty = np.column_stack([np.full(n, 0.01), np.full(n, np.nan), np.full(n, np.nan)])
    held = HeldOutSegments(post, truth, times, novelty, [(0, n)])
    base = fit_observation_model("hmm", held, trans, threshold=REJECT_THRESHOLD, settings=GRID)
    base_nll = fit_observation_model(
        "hmm", held, trans, threshold=REJECT_THRESHOLD, settings=BY_NLL
    )
    for name in ("switching", "discounted", "dwell"):
        fit = fit_observation_model(name, held, trans, threshold=REJECT_THRESHOLD, settings=GRID)
        assert fit.model.name == name
        if name != "dwell":  # the dwell grid holds no exact HMM
            assert fit.accuracy >= base.accuracy
        by_nll = fit_observation_model(
            name, held, trans, threshold=REJECT_THRESHOLD, settings=BY_NLL
        )
        if name != "dwell":
            assert by_nll.nll <= base_nll.nll + 1e-12
        again = model_from_parameters(fit.model.name, fit.model.parameters())
        assert again == fit.model


def test_batch_novelty_equals_the_streaming_features():
    from streamplace.temporal.novelty import heading_change, novelty_features, novelty_of_rows

    rng = np.random.default_rng(1)
    tiny = rng.random((7, 24, 32)) * 255
    xy = rng.random((7, 2))
    yaw = rng.uniform(-3, 3, 7)
    batch = novelty_of_rows(tiny, xy, [0, 4], yaw)
    previous = None
    for i in range(7):
        start = i in (0, 4)
        metres = None if start else float(np.hypot(*(xy[i] - xy[i - 1])))
        turned = None if start else heading_change(yaw[i], yaw[i - 1])
        one = novelty_features(tiny[i], None if start else previous, metres, turned)
        np.testing.assert_allclose(batch[i], one, equal_nan=True)
        previous = tiny[i]


def test_each_model_is_listed_under_its_own_name() -> None:
    from streamplace.temporal.observation import MODELS

    assert list(MODELS) == ["hmm", "switching", "discounted", "dwell", "regimes"]
    assert all(model.name == name for name, model in MODELS.items())


def _uniform(r: int, stay: float) -> np.ndarray:
    if r == 1:
        return np.ones((1, 1))
    m = np.full((r, r), (1 - stay) / (r - 1))
    np.fill_diagonal(m, stay)
    return m


def _regime_paths(model: Regimes, trans: Transitions, liks: np.ndarray):
    """Every (room path, probability) of the regimes model, enumerated over rooms, regimes
    and the switching regime's modes, from its definition."""
    n, r = liks.shape
    t, pi = trans.matrix, trans.prior
    m = model.switching().mode_matrix()
    pm = model.switching().mode_prior()
    # the states of one room: (regime, mode); regime 0 is the switching one
    states = [(0, 0), (0, 1)] + [(1 + j, 0) for j in range(len(REGIME_STAYS))]
    zr = model.regime_prior()
    dynamics = [t] + [_uniform(r, stay) for stay in REGIME_STAYS]

    def entry(z: int, mode: int) -> float:
        return float(pm[mode]) if z == 0 else 1.0

    def emission(k: int, room: int, state: tuple[int, int]) -> float:
        z, mode = state
        e = liks[k, room]
        if z == 0 and mode == 1:
            g = model.confused_exponent
            return float(pi @ liks[k]) ** (1 - g) * e**g
        return float(e)

    out = []
    for rooms in itertools.product(range(r), repeat=n):
        for path in itertools.product(states, repeat=n):
            z0, m0 = path[0]
            p = pi[rooms[0]] * zr[z0] * entry(z0, m0) * emission(0, rooms[0], path[0])
            for k in range(1, n):
                (za, ma), (zb, mb) = path[k - 1], path[k]
                if za == zb:  # kept (or drawn again as itself): its own mode chain
                    keep = 1 - model.share + model.share * zr[za]
                    p *= keep * (m[ma, mb] if za == 0 else 1.0)
                else:  # drawn again as another: entered in its stationary mode
                    p *= model.share * zr[zb] * entry(zb, mb)
                p *= dynamics[zb][rooms[k - 1], rooms[k]] * emission(k, rooms[k], path[k])
            out.append((rooms, p))
    return out


@pytest.mark.slow
@settings(max_examples=examples(60), deadline=None)
@given(cases(max_rooms=2, max_frames=3), st.data())
def test_regimes_filter_and_smoother_match_brute_force(case, data):
    _, trans, liks, novelty = case
    model = Regimes(
        data.draw(probability),
        data.draw(probability),
        data.draw(st.sampled_from([0, 0.5, 1])),
        share=data.draw(st.sampled_from([0.0, 0.003, 0.3, 1.0])),
        switching_weight=data.draw(st.sampled_from([0.0, 0.5, 1.0])),
    )
    n, r = liks.shape
    paths = _regime_paths(model, trans, liks)
    assume(sum(p for _, p in paths) > 1e-250)
    steps = _steps(liks, novelty, trans)
    smoothed = model_smooth(model, trans, steps)
    filtered = model_filter(model, trans, steps)
    for k in range(n):
        np.testing.assert_allclose(
            smoothed[k], _marginal(paths, n, r, n - 1, k), rtol=1e-7, atol=1e-10
        )
        cut = liks.copy()
        cut[k + 1 :] = 1.0
        prefix = _regime_paths(model, trans, cut)
        np.testing.assert_allclose(
            filtered[k], _marginal(prefix, n, r, k, k), rtol=1e-7, atol=1e-10
        )


def test_regimes_with_all_weight_on_the_switching_regime_are_the_switching_model():
    rng = np.random.default_rng(0)
    trans = Transitions(matrix=np.array([[0.9, 0.1], [0.2, 0.8]]), prior=np.array([0.3, 0.7]))
    liks = rng.uniform(0.05, 1.0, size=(12, 2))
    steps = _steps(liks, np.zeros((12, 3)), trans)
    switching = Switching(0.9, 0.8, 0.25)
    only = Regimes(0.9, 0.8, 0.25, share=0.0, switching_weight=1.0)
    np.testing.assert_allclose(
        model_filter(only, trans, steps), model_filter(switching, trans, steps), atol=1e-12
    )
    np.testing.assert_allclose(
        model_smooth(only, trans, steps), model_smooth(switching, trans, steps), atol=1e-12
    )
    assert Regimes.around(switching).switching() == switching


def test_a_drive_whose_classifier_never_errs_is_followed_at_once_among_the_regimes():
    """Rooms change every six frames and every frame is read right: the sticky switching
    model answers each change a frame or two late; the regimes move their weight to a loose
    regime, which has predicted the frames better, and follow each change at once."""
    n = 120
    trans = Transitions(matrix=np.array([[0.98, 0.02], [0.02, 0.98]]), prior=np.array([0.5, 0.5]))
    truth = (np.arange(n) // 6) % 2
    liks = np.where(truth[:, None] == np.arange(2)[None, :], 1.0, 0.05)
    steps = _steps(liks, np.zeros((n, 3)), trans)
    switching = Switching(0.9, 0.8, 0.0)
    sticky = model_filter(switching, trans, steps).argmax(axis=1)
    loose = model_filter(Regimes.around(switching), trans, steps).argmax(axis=1)
    assert (sticky[6:] != truth[6:]).sum() >= n // 6 - 1  # late at every change
    assert (loose[12:] == truth[12:]).all()  # once the weight has moved: at once
