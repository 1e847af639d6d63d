"""The filter's calibration on the training logs (streamplace.classifier.calibrate)."""

from __future__ import annotations

import numpy as np
import pytest

from streamplace.classifier.calibrate import (
    BLOCK_FRAMES,
    FOLDS,
    HMM_PRIOR_EXPONENTS,
    HMM_TEMPERATURES,
    HeldBlocks,
    calibrate,
    filter_nll,
    held_out,
)
from streamplace.classifier.configs import MIN_HELD_FRAMES
from streamplace.classifier.trainingset import TrainingSet
from streamplace.temporal import REJECTED_TEMPERATURE_FACTOR, Transitions, uniform_stay


def data_of(sequences: list[tuple[str, int]]) -> TrainingSet:
    names = tuple(name for name, n in sequences for _ in range(n))
    return TrainingSet(np.zeros((len(names), 768), np.float32), ("CR",) * len(names), names, 0)


def test_held_out_blocks_are_counted_within_each_sequence() -> None:
    data = data_of([("lab/seq1_cloudy1", 120), ("lab/seq2_cloudy1", 55)])
    mask = held_out(data)
    first, second = mask[:120], mask[120:]
    # block FOLDS // 2 of each FOLDS blocks of BLOCK_FRAMES frames, from each sequence's start
    expected = (np.arange(120) // BLOCK_FRAMES) % FOLDS == FOLDS // 2
    assert np.array_equal(first, expected)
    assert np.array_equal(second, ((np.arange(55) // BLOCK_FRAMES) % FOLDS == FOLDS // 2))
    assert 0.15 < mask.mean() < 0.25


def test_too_few_frames_hold_nothing_out() -> None:
    # the floor train --help states (configs' MIN_HELD_FRAMES) is the one held_out applies
    assert not held_out(data_of([("lab/seq1_cloudy1", MIN_HELD_FRAMES - 1)])).any()
    assert held_out(data_of([("lab/seq1_cloudy1", MIN_HELD_FRAMES)])).any()


def test_filter_nll_trusts_good_evidence_and_doubts_bad() -> None:
    rng = np.random.default_rng(0)
    trans = uniform_stay(3, 0.95)
    truth = np.repeat([0, 1, 2, 1], 10)
    runs = [slice(0, 20), slice(20, 40)]
    # a classifier that is right and fairly sure: a sharper likelihood (low T) is better
    good = np.full((40, 3), 0.15)
    good[np.arange(40), truth] = 0.7
    right = HeldBlocks(good, truth, runs)
    assert filter_nll(right, trans, 0.5) < filter_nll(right, trans, 8.0)
    # one that is as sure but wrong half the time: a flatter likelihood (high T) is better
    bad = good.copy()
    wrong = rng.random(40) < 0.5
    bad[wrong] = np.roll(good[wrong], 1, axis=1)
    bad = np.clip(bad, 1e-3, None) ** 4
    bad /= bad.sum(axis=1, keepdims=True)
    often_wrong = HeldBlocks(bad, truth, runs)
    assert filter_nll(often_wrong, trans, 8.0) < filter_nll(often_wrong, trans, 0.5)


def test_filter_nll_weighs_a_rejected_frame_as_the_replay_does() -> None:
    # sure frames are right; unsure ones (below the rejection threshold) lean to the wrong
    # room. Tempered more, as the replay tempers them, they cost less than at T
    trans = uniform_stay(2, 0.9)
    truth = np.zeros(20, dtype=np.int64)
    post = np.tile([0.9, 0.1], (20, 1))
    post[1::2] = [0.45, 0.55 - 1e-3]
    blocks = HeldBlocks(post, truth, [slice(0, 20)])
    weak = filter_nll(blocks, trans, 1.0)
    assert weak == filter_nll(blocks, trans, 1.0, rejected_factor=REJECTED_TEMPERATURE_FACTOR)
    assert weak < filter_nll(blocks, trans, 1.0, rejected_factor=1.0)
    assert filter_nll(blocks, trans, 1.0, rejected_factor=None) < weak  # no evidence at all


def test_unknown_rooms_are_not_scored() -> None:
    trans = uniform_stay(2, 0.9)
    post = np.array([[0.9, 0.1], [0.9, 0.1]])
    one = filter_nll(HeldBlocks(post, np.array([0, -1]), [slice(0, 2)]), trans, 1.0)
    alone = filter_nll(HeldBlocks(post[:1], np.array([0]), [slice(0, 1)]), trans, 1.0)
    assert one == alone


def test_dividing_a_flat_posterior_by_the_whole_prior_drifts_to_rare_rooms() -> None:
    # the robot stays in the common room 0; the classifier leans to it only a little. Tempered
    # hard (T = 8) and divided by the whole prior, every frame is evidence for rooms 1 and 2
    trans = uniform_stay(3, 0.95, prior=np.array([0.8, 0.1, 0.1]))
    truth = np.zeros(30, dtype=np.int64)
    post = np.tile([0.5, 0.25, 0.25], (30, 1))
    blocks = HeldBlocks(post, truth, [slice(0, 30)])
    whole = filter_nll(blocks, trans, 8.0, 1.0)
    none = filter_nll(blocks, trans, 8.0, 0.0)
    assert none < whole
    assert filter_nll(blocks, trans, 8.0) == whole  # b = 1 is the default


class Leaning:
    """A stand-in classifier: a posterior that leans a little to the true room."""

    def __init__(self, labels: tuple[str, ...], truth: np.ndarray) -> None:
        self.labels = labels
        self.truth = truth

    def posterior(self, pixels: np.ndarray) -> np.ndarray:
        rows = pixels[:, 0].astype(np.int64)  # each row's pixel 0 holds its frame index
        r = len(self.labels)
        post = np.full((rows.size, r), 1.0 / r)
        if r > 1:
            post[np.arange(rows.size), self.truth[rows]] += 0.3
            post /= post.sum(axis=1, keepdims=True)
        return post


def leaning_data(rooms: tuple[str, ...]) -> TrainingSet:
    pixels = np.zeros((len(rooms), 768), np.float32)
    pixels[:, 0] = np.arange(len(rooms))
    return TrainingSet(pixels, rooms, ("lab/seq1_cloudy1",) * len(rooms), 0)


@pytest.mark.slow
def test_calibrate_stores_the_best_temperature_and_prior_exponent_of_the_grid() -> None:
    # a common room and two rare ones, and a classifier that says little
    rooms = tuple(["CR"] * 40 + ["PA"] * 10 + ["CR"] * 40 + ["TL"] * 10 + ["CR"] * 50)
    data = leaning_data(rooms)
    labels = ("CR", "PA", "TL")
    truth = np.array([labels.index(r) for r in rooms])
    model = Leaning(labels, truth)
    held = held_out(data)
    cal = calibrate(model, data, held)  # type: ignore[arg-type]
    assert cal.held_out == int(held.sum())
    trans = Transitions(cal.transitions, cal.prior, cal.step_seconds)
    post = model.posterior(data.pixels[held])
    runs = [slice(k, k + BLOCK_FRAMES) for k in range(0, int(held.sum()), BLOCK_FRAMES)]
    blocks = HeldBlocks(post, truth[held], runs)
    losses = {
        (float(t), float(b)): filter_nll(blocks, trans, float(t), float(b))
        for t in HMM_TEMPERATURES
        for b in HMM_PRIOR_EXPONENTS
    }
    best = min(losses.values())
    assert losses[(cal.temperature, cal.prior_exponent)] == best
    assert cal.prior_exponent < 1.0  # dividing by the whole prior would favour PA and TL


def test_calibrate_keeps_t_and_b_at_1_when_nothing_tells_them_apart() -> None:
    data = leaning_data(("CR",) * 150)  # one room: every likelihood is the same
    cal = calibrate(Leaning(("CR",), np.zeros(150, np.int64)), data, held_out(data))  # type: ignore[arg-type]
    assert (cal.temperature, cal.prior_exponent) == (1.0, 1.0)


def test_a_room_seen_only_in_held_out_blocks_holds_nothing_out() -> None:
    first = FOLDS // 2 * BLOCK_FRAMES  # the first held-out block
    rooms = ["CR"] * 150
    rooms[first : first + BLOCK_FRAMES] = ["PA"] * BLOCK_FRAMES
    data = TrainingSet(
        np.zeros((150, 768), np.float32), tuple(rooms), ("lab/seq1_cloudy1",) * 150, 0
    )
    assert not held_out(data).any()
    rooms[first - 1] = "PA"  # one PA frame in the fit: the blocks are held out again
    data = TrainingSet(data.pixels, tuple(rooms), data.sequences, 0)
    assert held_out(data).sum() == 30
