"""The one-standard-error rule of the filter's fit (:func:`one_se_choice`), against its
definition written out with the standard library, and in use by the fit."""

from __future__ import annotations

import math
import statistics
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from profiles import examples

from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.errors import UsageError
from streamplace.temporal import Transitions
from streamplace.temporal.modelfit import (
    MIN_SEGMENTS,
    FitSettings,
    HeldOutSegments,
    fit_observation_model,
    one_se_choice,
)


def by_definition(losses: list[list[float]], temps: list[float], se: float) -> int:
    """The rule as the docstring states it, option by option."""
    totals = [sum(row) for row in losses]
    best = min(range(len(totals)), key=lambda i: (totals[i], i))
    n = len(losses[0])
    if se == 0 or n < MIN_SEGMENTS:
        return best
    within = []
    for i, row in enumerate(losses):
        diffs = [(a - b) * n for a, b in zip(row, losses[best], strict=True)]
        error = statistics.stdev(diffs) / math.sqrt(n)
        if totals[i] - totals[best] <= se * error:
            within.append(i)
    return min(within, key=lambda i: (temps[i], totals[i], i))


@st.composite
def grids(draw: st.DrawFn) -> tuple[list[list[float]], list[float]]:
    options = draw(st.integers(1, 6))
    segments = draw(st.integers(1, 8))
    value = st.sampled_from([0.0, 0.5, 1.0, 2.0, 3.5, 8.0])
    losses = [[draw(value) for _ in range(segments)] for _ in range(options)]
    temps = [draw(st.sampled_from([1.0, 2.0, 4.0])) for _ in range(options)]
    return losses, temps


@settings(max_examples=examples(200))
@given(grids(), st.sampled_from([0.0, 0.5, 1.0, 2.0]))
def test_the_choice_is_the_rule_as_defined(grid: tuple[list[list[float]], list[float]], se: float):
    losses, temps = grid
    chosen = one_se_choice(np.array(losses), temps, se)
    assert chosen == by_definition(losses, temps, se)
    totals = [sum(row) for row in losses]
    if se == 0:
        assert totals[chosen] == min(totals)
    assert temps[chosen] <= temps[int(np.argmin(totals))]  # never leans harder than the best


def test_a_lower_temperature_within_the_noise_is_taken_and_one_beyond_it_is_not():
    # option 0: T = 4, the least loss; option 1: T = 1, worse by less than the noise
    # between segments; option 2: T = 1, worse on every segment by far
    noisy = np.array(
        [[1.0, 5.0, 1.0, 5.0, 1.0], [2.0, 4.0, 2.0, 4.5, 2.0], [9.0, 9.0, 9.0, 9.0, 9.0]]
    )
    assert one_se_choice(noisy, [4.0, 1.0, 1.0], se=0.0) == 0
    assert one_se_choice(noisy, [4.0, 1.0, 1.0], se=1.0) == 1
    assert one_se_choice(noisy[:, :4], [4.0, 1.0, 1.0], se=1.0) == 0  # too few segments
    steady = np.array([[1.0] * 5, [1.5] * 5])
    assert one_se_choice(steady, [4.0, 1.0], se=1.0) == 0  # worse everywhere: no noise


@pytest.mark.parametrize(
    ("losses", "temps", "se"),
    [(np.zeros((0, 3)), [], 1.0), (np.zeros((2, 3)), [1.0], 1.0), (np.zeros((2, 3)), [1, 2], -1)],
)
def test_bad_arguments_are_refused(losses: np.ndarray, temps: list[float], se: float):
    with pytest.raises(UsageError):
        one_se_choice(losses, temps, se)


def test_the_fit_with_the_rule_trusts_frames_more_on_few_noisy_segments():
    """Runs of confident wrong frames in a few segments make a high T the least NLL; the
    rule takes a lower T when the gain is within the segments' noise."""
    rng = np.random.default_rng(3)
    segments = [(k * 10, k * 10 + 10) for k in range(8)]
    n = 80
    truth = np.repeat(rng.integers(0, 3, 8), 10)
    post = np.full((n, 3), 0.05)
    wrong = np.zeros(n, dtype=bool)
    wrong[[13, 14, 15, 52, 53]] = True
    post[np.arange(n), np.where(wrong, (truth + 1) % 3, truth)] = 0.9
    trans = Transitions(matrix=np.full((3, 3), 0.02) + 0.94 * np.eye(3), prior=np.ones(3) / 3)
    times = np.arange(n) * 0.4
    novelty = np.column_stack([np.full(n, 0.01), np.full(n, np.nan), np.full(n, np.nan)])
    held = HeldOutSegments(post, truth, times, novelty, segments)
    grid = FitSettings(temperatures=(1.0, 2.0, 4.0, 8.0), prior_exponents=(0.0,), objective="nll")
    plain = fit_observation_model("hmm", held, trans, threshold=REJECT_THRESHOLD, settings=grid)
    ruled = fit_observation_model(
        "hmm", held, trans, threshold=REJECT_THRESHOLD, settings=replace(grid, se=1.0)
    )
    assert plain.temperature > 1.0
    assert ruled.temperature < plain.temperature
    assert ruled.nll >= plain.nll  # the rule gives up a little of the objective, never gains


def test_what_a_fit_is_given_is_checked_before_it_fits():
    """The held-out segments and the fit's settings refuse what no fit can use."""
    post = np.full((4, 2), 0.5)
    times, novelty = np.arange(4) * 0.2, np.zeros((4, 3))
    with pytest.raises(UsageError, match="truth and times"):
        HeldOutSegments(post, np.zeros(3, np.int64), times, novelty, [(0, 4)])
    with pytest.raises(UsageError, match="no segment"):
        HeldOutSegments(post, np.zeros(4, np.int64), times, novelty, [(2, 2), (3, 9)])
    with pytest.raises(UsageError, match="no labelled frame"):
        HeldOutSegments(post, np.full(4, -1), times, novelty, [(0, 4)])
    held = HeldOutSegments(post.tolist(), [0, 1, -1, 1], times, novelty, [(0, 2), (1, 9), (2, 4)])
    assert held.segments == ((0, 2), (2, 4)) and held.labelled == 3
    assert held.posteriors.dtype == np.float64 and held.truth.dtype == np.int64
    with pytest.raises(UsageError, match="objective"):
        FitSettings(objective="loss")  # type: ignore[arg-type]
