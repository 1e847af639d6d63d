"""The replay with an observation model other than the HMM: its filtered, lagged,
smoothed and Viterbi answers are those of the temporal package's batch functions on the
same frames, and its settings name the model; with the HMM nothing changes."""

from __future__ import annotations

import numpy as np
import pytest
from replaylab import ROUTE

from streamplace.classifier.modelfile import load_model
from streamplace.replay import ReplayConfig, Summary, replay, run_replay
from streamplace.replay.config import transitions_for
from streamplace.temporal import frame_likelihoods
from streamplace.temporal.modelfit import (
    Steps,
    model_filter,
    model_smooth,
    model_viterbi,
)
from streamplace.temporal.novelty import Novelty, heading_change, novelty_features
from streamplace.temporal.observation import HMM, Discounted, Dwell, Regimes, Switching

MODELS = [
    Switching(0.95, 0.9, 0.0),
    Discounted(Novelty(image_scale=0.05, metres_scale=0.2, floor=0.1)),
    Dwell(3, 0.05),
    Regimes(0.95, 0.9, 0.0, share=0.01),
]


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.name)
def test_streaming_answers_equal_the_batch_functions(lab, model) -> None:
    log, model_path = lab
    frames: list = []
    lagged: dict[int, np.ndarray] = {}
    smoothed: dict[int, np.ndarray] = {}
    viterbi: dict[int, int] = {}

    class Keep(Summary):
        def frame(self, result) -> None:  # type: ignore[no-untyped-def]
            frames.append(result)

        def lagged(self, result) -> None:  # type: ignore[no-untyped-def]
            lagged[result.frame] = result.belief

        def smoothed(self, result) -> None:  # type: ignore[no-untyped-def]
            for i, b, v in zip(result.indices, result.beliefs, result.viterbi, strict=True):
                smoothed[int(i)] = b
                viterbi[int(i)] = int(v)

    config = ReplayConfig(smooth=True, lag=0.0, observation=model)
    replay([log], model_path, [Keep()], config)
    trans, settings = transitions_for(load_model(model_path), config)
    for start in (0, len(ROUTE)):
        rows = frames[start : start + len(ROUTE)]
        # a rejected frame is evidence tempered more, as train calibrated (make_steps')
        liks, evidence = frame_likelihoods(
            np.array([r.posterior for r in rows]),
            trans.prior,
            settings.temperature,
            settings.prior_exponent,
            config.threshold,
            settings.rejected_factor,
        )
        novelty = []
        previous = None
        for k, r in enumerate(rows):
            turned = heading_change(r.pose.yaw, rows[k - 1].pose.yaw) if k else None
            novelty.append(novelty_features(r.tiny, previous, r.moved_m, turned))
            previous = r.tiny if r.tiny is not None else previous
        dt = np.array([r.gap_s for r in rows])
        moved = np.array([np.nan if r.moved_m is None else r.moved_m for r in rows])
        steps = Steps(liks, evidence, dt, moved, np.array(novelty))
        filtered = model_filter(model, trans, steps)
        marginals = model_smooth(model, trans, steps)
        path = model_viterbi(model, trans, steps)
        for k, r in enumerate(rows):
            assert np.allclose(r.belief, filtered[k], atol=1e-9)
            assert np.allclose(lagged[r.frame], filtered[k], atol=1e-9)  # lag 0: the filter
            assert np.allclose(smoothed[r.frame], marginals[k], atol=1e-9)
            assert viterbi[r.frame] == path[k]


def test_settings_name_the_model_and_the_hmm_changes_nothing(lab) -> None:
    log, model_path = lab
    assert "observation_model" not in ReplayConfig().settings()
    settings = ReplayConfig(observation=Switching(0.9, 0.8, 0.0)).settings()
    assert settings["observation_model"] == "switching"
    assert settings["observation_parameters"] == {
        "stay_reliable": 0.9,
        "stay_confused": 0.8,
        "confused_exponent": 0.0,
    }
    _, default = run_replay([log], model_path, ReplayConfig(smooth=True))
    _, hmm = run_replay([log], model_path, ReplayConfig(smooth=True, observation=HMM()))
    _, other = run_replay([log], model_path, ReplayConfig(smooth=True, observation=MODELS[0]))
    # the observation model changes the filter, never the per-frame answers
    assert other["accuracy"]["per_frame"] == default["accuracy"]["per_frame"]
    assert hmm["accuracy"]["per_frame"] == default["accuracy"]["per_frame"]
    cal = load_model(model_path).calibration
    assert cal is not None and cal.observation is not None
    # --json names the filter that ran: the fitted model by default, the HMM when asked
    assert default["filter"] == {
        "observation_model": cal.observation.name,
        "parameters": dict(cal.observation.parameters),
        "temperature": cal.observation.temperature,
        "prior_exponent": cal.observation.prior_exponent,
        "rejected_temperature_factor": cal.rejected_temperature_factor,
    }
    assert hmm["filter"]["observation_model"] == "hmm"
    assert hmm["filter"]["parameters"] == {}
    # the HMM asked for by name runs with its own fitted T and b
    _, used = transitions_for(load_model(model_path), ReplayConfig(observation=HMM()))
    assert (used.temperature, used.prior_exponent) == (cal.temperature, cal.prior_exponent)
