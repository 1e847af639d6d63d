"""FixedLagSmoother against forward_backward on the frames inside each lag window."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from profiles import examples
from temporal_strategies import dist, is_distribution, stochastic, vector

from streamplace.errors import UsageError
from streamplace.temporal import (
    BayesFilter,
    FixedLagSmoother,
    Transitions,
    forward_backward,
    uniform_stay,
)

SETTINGS = settings(max_examples=examples(40), deadline=None)


@st.composite
def stream(draw, max_frames=14):
    """A model and a sequence of (time, likelihood or None, moved)."""
    n_rooms = draw(st.integers(1, 4))
    model = Transitions(
        draw(stochastic(n_rooms)),
        draw(dist(n_rooms, positive=True)),
        step_metres=0.2,
        relax_seconds=draw(st.sampled_from([5.0, 30.0])),
    )
    n_frames = draw(st.integers(1, max_frames))
    gaps = draw(
        st.lists(
            st.sampled_from([0.1, 0.204, 0.204, 0.5, 2.0, 40.0]),
            min_size=n_frames,
            max_size=n_frames,
        )
    )
    times = 1000.0 + np.cumsum(gaps)
    frames = []
    for t in times:
        lik = draw(st.one_of(st.none(), vector(n_rooms)))
        moved = draw(st.one_of(st.none(), st.sampled_from([0.0, 0.05, 0.2, 1.0])))
        frames.append((float(t), lik, moved))
    return model, frames


def batch(model, frames):
    """forward_backward over `frames` with the smoother's own conventions."""
    n_rooms = model.n_rooms
    liks = np.array([np.ones(n_rooms) if f[1] is None else f[1] for f in frames]).reshape(
        len(frames), n_rooms
    )
    observed = np.array([f[1] is not None for f in frames])
    matrices = np.array(
        [model.at(b[0] - a[0], b[2]) for a, b in itertools.pairwise(frames)]
    ).reshape(len(frames) - 1, n_rooms, n_rooms)
    return forward_backward(liks, matrices, model.prior, observed)


def run(model, frames, lag):
    smoother = FixedLagSmoother(model, lag)
    out = {}
    emitted_at = {}
    for k, (t, lik, moved) in enumerate(frames):
        for frame, belief in smoother.push(t, lik, moved):
            assert frame not in out
            out[frame] = belief
            emitted_at[frame] = k
        assert smoother.pending <= len(frames)
    for frame, belief in smoother.flush():
        out[frame] = belief
        emitted_at[frame] = len(frames)
    assert sorted(out) == list(range(len(frames)))
    return out, emitted_at, smoother


@SETTINGS
@given(stream())
def test_infinite_lag_equals_forward_backward(case):
    model, frames = case
    out, emitted_at, _ = run(model, frames, math.inf)
    assert all(k == len(frames) for k in emitted_at.values())  # nothing before flush
    expected = batch(model, frames)
    assert np.allclose(np.array([out[i] for i in range(len(frames))]), expected, atol=1e-12)


@SETTINGS
@given(stream())
def test_zero_lag_equals_the_forward_filter(case):
    model, frames = case
    out, emitted_at, _ = run(model, frames, 0.0)
    f = BayesFilter(model)
    previous = None
    for i, (t, lik, moved) in enumerate(frames):
        belief = f.step(lik, 0.0 if previous is None else t - previous, moved)
        previous = t
        assert emitted_at[i] == i  # emitted on its own push
        assert np.allclose(out[i], belief, atol=1e-12)


@pytest.mark.slow
@SETTINGS
@given(stream(max_frames=40), st.sampled_from([0.3, 0.61, 1.0, 5.0, 45.0]))
def test_each_decision_uses_exactly_its_lag_window(case, lag):
    model, frames = case
    out, _, _ = run(model, frames, lag)
    times = [f[0] for f in frames]
    for i in range(len(frames)):
        last = max(j for j in range(len(frames)) if times[j] <= times[i] + lag)
        expected = batch(model, frames[: last + 1])[i]
        assert is_distribution(out[i], model.n_rooms)
        assert np.allclose(out[i], expected, atol=1e-12)


def test_memory_is_bounded_by_the_window():
    model = uniform_stay(3, 0.95)
    smoother = FixedLagSmoother(model, 1.0)
    rng = np.random.default_rng(0)
    most = 0
    for k in range(500):
        smoother.push(0.2 * k, rng.random(3))
        most = max(most, smoother.pending)
    assert most <= 6  # frames within 1 s at 5 Hz, plus the newest
    pending = smoother.pending
    assert len(smoother.flush()) == pending
    assert smoother.pending == 0


def test_gap_longer_than_the_lag_closes_earlier_windows():
    model = uniform_stay(2, 0.9)
    smoother = FixedLagSmoother(model, 1.0)
    assert smoother.push(0.0, np.array([0.9, 0.1])) == []
    assert smoother.push(0.2, np.array([0.8, 0.2])) == []
    out = smoother.push(300.0, np.array([0.0, 1.0]))
    assert [o.frame for o in out] == [0, 1]
    expected = forward_backward(np.array([[0.9, 0.1], [0.8, 0.2]]), model.matrix, model.prior)
    assert np.allclose(np.array([o.belief for o in out]), expected, atol=1e-15)
    assert np.allclose(smoother.filtered, [0.0, 1.0])
    rest = smoother.flush()
    assert [o.frame for o in rest] == [2]


def test_flush_resets_the_sequence():
    model = uniform_stay(2, 0.9)
    smoother = FixedLagSmoother(model, 10.0)
    smoother.push(5.0, np.array([0.9, 0.1]))
    smoother.flush()
    assert smoother.pending == 0 and np.array_equal(smoother.filtered, model.prior)
    smoother.push(1.0, np.array([0.9, 0.1]))  # time may start again after a flush
    assert [o.frame for o in smoother.flush()] == [0]


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: FixedLagSmoother(uniform_stay(2, 0.9), -1.0), "lag_seconds"),
        (lambda: FixedLagSmoother(uniform_stay(2, 0.9), math.nan), "lag_seconds"),
        (lambda: FixedLagSmoother(np.eye(2), 1.0), "Transitions"),
        (lambda: FixedLagSmoother(uniform_stay(2, 0.9), 1.0).push(math.nan, None), "finite"),
        (lambda: FixedLagSmoother(uniform_stay(2, 0.9), 1.0).push(0.0, np.ones(3)), "shape"),
    ],
)
def test_bad_parameters_raise_usage_error(make, message):
    with pytest.raises(UsageError, match=message) as info:
        make()
    assert "\n" not in str(info.value)


def test_time_must_increase():
    smoother = FixedLagSmoother(uniform_stay(2, 0.9), 1.0)
    smoother.push(1.0, None)
    with pytest.raises(UsageError, match="increase"):
        smoother.push(1.0, None)


@pytest.mark.slow
@SETTINGS
@given(stream(max_frames=60), st.sampled_from([0.61, 5.0, 45.0, math.inf]))
def test_long_windows_equal_forward_backward_and_unchecked_pushes_equal_checked(case, lag):
    # windows longer than the smoother's first buffers: they grow and are compacted
    model, frames = case
    out, _, _ = run(model, frames, lag)
    trusted = FixedLagSmoother(model, lag)
    got = {}
    for t, lik, moved in frames:
        vouched = None if lik is None else np.asarray(lik, dtype=np.float64)
        got.update(trusted.push_unchecked(t, vouched, moved))
    got.update(trusted.flush())
    for i in range(len(frames)):
        assert np.array_equal(got[i], out[i])
    if lag == math.inf:
        expected = batch(model, frames)
        assert np.allclose(np.array([out[i] for i in range(len(frames))]), expected, atol=1e-12)
