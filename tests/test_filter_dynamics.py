"""The log evidence of tools/filter_dynamics.py: each frame's prediction against the prior."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from streamplace.temporal import HMM, Steps, model_filter, uniform_stay

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tools"))

from filter_dynamics import log_evidence  # noqa: E402


def steps(likelihoods: list[list[float]], evidence: list[bool] | None = None) -> Steps:
    n = len(likelihoods)
    return Steps(
        np.array(likelihoods, dtype=np.float64),
        np.array(evidence if evidence is not None else [True] * n),
        np.full(n, 0.2),
        np.full(n, np.nan),
        np.zeros((n, 3)),
    )


def test_a_prediction_that_is_the_prior_has_no_evidence_either_way() -> None:
    trans = uniform_stay(3, 1.0 / 3.0)  # every row the (uniform) prior
    s = steps([[1.0, 0.2, 0.1], [0.1, 1.0, 0.3], [0.5, 0.5, 1.0]])
    assert log_evidence(model_filter(HMM(), trans, s), s, trans) == pytest.approx(0.0, abs=1e-12)


def test_frames_that_repeat_a_room_favour_the_dynamics_that_keeps_it() -> None:
    s = steps([[1.0, 0.1]] * 20)
    sticky, loose = uniform_stay(2, 0.95), uniform_stay(2, 0.6)
    e_sticky = log_evidence(model_filter(HMM(), sticky, s), s, sticky)
    e_loose = log_evidence(model_filter(HMM(), loose, s), s, loose)
    assert e_sticky > e_loose > 0.0


def test_frames_that_alternate_favour_the_dynamics_that_moves() -> None:
    s = steps([[1.0, 0.1], [0.1, 1.0]] * 10)
    sticky, loose = uniform_stay(2, 0.95), uniform_stay(2, 0.6)
    e_sticky = log_evidence(model_filter(HMM(), sticky, s), s, sticky)
    e_loose = log_evidence(model_filter(HMM(), loose, s), s, loose)
    assert e_loose > e_sticky


def test_a_frame_without_evidence_adds_nothing() -> None:
    trans = uniform_stay(2, 0.9)
    with_gap = steps([[1.0, 0.1], [0.1, 1.0], [1.0, 0.1]], [True, False, True])
    without = steps([[1.0, 0.1], [1.0, 0.1]])
    # the frame without evidence only predicts: two steps of 0.9 against one
    two_steps = uniform_stay(2, 0.9 * 0.9 + 0.1 * 0.1)
    assert log_evidence(model_filter(HMM(), trans, with_gap), with_gap, trans) == pytest.approx(
        log_evidence(model_filter(HMM(), two_steps, without), without, two_steps)
    )
