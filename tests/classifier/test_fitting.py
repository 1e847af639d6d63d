"""The training protocol: fine-tuning (thesis §2.4.6), the frozen-code head (eq. 2.27) against
scikit-learn's solver, selection on held-out frames, the model file's record of it."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from click.testing import CliRunner
from sklearn.linear_model import LogisticRegression
from test_train import FAST, make_log

from streamplace.classifier.calibrate import label_indices
from streamplace.classifier.configs import AugmentConfig, DBNConfig, FineTuneConfig, SoftmaxConfig
from streamplace.classifier.dbn import train_dbn
from streamplace.classifier.finetune import LabelledImages, fine_tune
from streamplace.classifier.fitting import FINE_TUNE_DECAYS, SOFTMAX_DECAYS
from streamplace.classifier.model import fit_head
from streamplace.classifier.modelfile import (
    FORMAT_VERSION,
    load_model,
    model_bytes,
    model_metadata,
    model_tensors,
    serialize,
    tensor_digest,
)
from streamplace.classifier.softmax import fit_softmax
from streamplace.classifier.trainingset import read_training_set
from streamplace.cli import TrainRequest, run_train
from streamplace.cli.classifier import train_command
from streamplace.errors import ModelError


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    # 120 frames: enough for the protocol to hold a fifth out (it needs 100)
    return make_log(tmp_path_factory.mktemp("fit") / "run.mcap", n=120)


@pytest.fixture(scope="module")
def trained(tmp_path_factory, log):
    out = tmp_path_factory.mktemp("model") / "m.safetensors"
    assert run_train(TrainRequest((log,), out, progress=False, **FAST)) == 0
    return out


@pytest.fixture(scope="module")
def switching(trained):
    return trained  # the default observation model is the switching one


@pytest.mark.slow
def test_the_default_model_is_fine_tuned_and_says_what_was_chosen(trained):
    model = load_model(trained)
    assert model.head == "fine-tuned"
    info = model.training
    assert info is not None and info.fine_tune is not None
    assert info.fine_tune.weight_decay in FINE_TUNE_DECAYS
    assert info.fine_tune.max_epochs >= 1
    assert info.softmax_decay in SOFTMAX_DECAYS
    assert info.refit
    assert info.augment == AugmentConfig()
    assert model.calibration is not None and model.calibration.held_out > 0


@pytest.mark.slow
def test_fine_tuning_is_deterministic(tmp_path, log, trained):
    again = tmp_path / "again.safetensors"
    assert run_train(TrainRequest((log,), again, progress=False, **FAST)) == 0
    assert again.read_bytes() == trained.read_bytes()
    other = tmp_path / "other.safetensors"
    assert run_train(TrainRequest((log,), other, seed=1, progress=False, **FAST)) == 0
    assert other.read_bytes() != trained.read_bytes()


@pytest.mark.slow
def test_frozen_mode_is_the_thesis_protocol(tmp_path, log):
    out = tmp_path / "frozen.safetensors"
    thesis = {k: v for k, v in FAST.items() if k != "fine_tune_epochs"}
    assert run_train(TrainRequest((log,), out, fine_tune=False, progress=False, **thesis)) == 0
    model = load_model(out)
    assert model.head == "frozen"
    assert model.training is not None and model.training.fine_tune is None
    # the head is fitted at the λ the held-out frames chose
    assert model.softmax_config.weight_decay == model.training.softmax_decay


@pytest.mark.slow
def test_augment_none_trains_on_the_frames_as_they_are(tmp_path, log, trained):
    out = tmp_path / "plain.safetensors"
    assert run_train(TrainRequest((log,), out, augment=(), progress=False, **FAST)) == 0
    model = load_model(out)
    assert model.training is not None and model.training.augment.parts == ()
    assert out.read_bytes() != trained.read_bytes()


@pytest.mark.slow
def test_no_refit_keeps_the_model_the_held_out_frames_judged(tmp_path, log):
    out = tmp_path / "norefit.safetensors"
    assert run_train(TrainRequest((log,), out, refit=False, progress=False, **FAST)) == 0
    model = load_model(out)
    assert model.training is not None and not model.training.refit


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--augment", "blur"], "--augment takes none, all or parts"),
        (["--augment", ""], "--augment takes none, all or parts"),
        (["--fine-tune-epochs", "0"], "--fine-tune-epochs"),
        (["--fine-tune-epochs", "x"], "--fine-tune-epochs"),
        (["--no-fine-tune", "--augment", "shift"], "fine-tuning (--fine-tune)"),
        (["--no-fine-tune", "--fine-tune-epochs", "5"], "fine-tuning (--fine-tune)"),
    ],
)
def test_bad_fine_tuning_options_get_one_line(tmp_path, log, args, fragment):
    out = tmp_path / "m.safetensors"
    result = CliRunner().invoke(
        train_command, [str(log), "-o", str(out), "--quiet", "--layers", "16,8", *args]
    )
    assert result.exit_code == 2
    assert fragment in result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def _objective(weights, bias, x, y, decay):
    logits = x @ weights + bias
    ce = torch.nn.functional.cross_entropy(logits, y)
    return float(ce + 0.5 * decay * ((weights**2).sum() + (bias**2).sum()))


@pytest.mark.parametrize("decay", SOFTMAX_DECAYS)
@pytest.mark.slow
def test_the_softmax_head_reaches_the_optimum_scikit_learn_finds(log, decay):
    data = read_training_set([log])
    dbn, _ = train_dbn(data.pixels, DBNConfig(layers=(16, 8), epochs=(2, 2)))
    codes = dbn.code(data.pixels)
    labels = tuple(sorted(set(data.rooms)))
    y = label_indices(data.rooms, labels)
    ours = fit_softmax(codes, y, len(labels), SoftmaxConfig(weight_decay=decay))
    # eq. 2.27 decays the intercepts too: give scikit-learn a constant column instead of
    # its unpenalized intercept; its C * sum CE + |w|²/2 is eq. 2.27 scaled, C = 1/(λ m)
    m = codes.shape[0]
    augmented = np.hstack([codes.numpy(), np.ones((m, 1))])
    reference = LogisticRegression(
        C=1.0 / (decay * m), fit_intercept=False, tol=1e-10, max_iter=10_000
    ).fit(augmented, y)
    w_ref = torch.from_numpy(reference.coef_[:, :-1].T.copy())
    b_ref = torch.from_numpy(reference.coef_[:, -1].copy())
    x64, y64 = codes.to(torch.float64), torch.from_numpy(y)
    mine = _objective(ours.weights.double(), ours.bias.double(), x64, y64, decay)
    theirs = _objective(w_ref, b_ref, x64, y64, decay)
    assert mine <= theirs + 1e-6
    assert mine == pytest.approx(theirs, abs=1e-5)


@pytest.mark.slow
def test_fine_tuning_lowers_the_training_loss_and_stops_at_its_best_epoch(log):
    data = read_training_set([log])
    dbn, _ = train_dbn(data.pixels, DBNConfig(layers=(16, 8), epochs=(2, 2)))
    labels = tuple(sorted(set(data.rooms)))
    y = label_indices(data.rooms, labels)
    frozen = fit_head(dbn, data.pixels, list(data.rooms))
    fit, held = np.arange(0, 120, 2), np.arange(1, 120, 2)
    config = FineTuneConfig(max_epochs=15, patience=3)
    tuned = fine_tune(
        frozen,
        LabelledImages(data.pixels[fit], y[fit]),
        config,
        AugmentConfig(),
        held=LabelledImages(data.pixels[held], y[held]),
    )
    curve = tuned.held_out_loss
    assert 1 <= len(curve) <= 15
    if tuned.epochs:
        assert curve[tuned.epochs - 1] == min(curve)
    # the kept weights give the held-out loss the curve says (clean frames, and one varied
    # copy each: the first half of the held-out set is the frames as they are)
    model = replace(frozen, dbn=tuned.dbn, softmax=tuned.softmax)
    if tuned.epochs:
        p = model.posterior(data.pixels[held])
        clean = -np.log(p[np.arange(len(held)), y[held]]).mean()
        assert clean <= 2 * min(curve) + 1e-6
    fixed = fine_tune(
        frozen, LabelledImages(data.pixels, y), config, AugmentConfig(parts=()), epochs=10
    )
    assert fixed.epochs == 10 and fixed.held_out_loss == ()
    before = frozen.posterior(data.pixels)
    after = replace(model, dbn=fixed.dbn, softmax=fixed.softmax).posterior(data.pixels)
    nll = lambda p: -np.log(p[np.arange(len(y)), y]).mean()  # noqa: E731
    assert nll(after) < nll(before)


@pytest.mark.slow
def test_the_model_file_round_trips_the_training_record(tmp_path, trained):
    model = load_model(trained)
    again = tmp_path / "again.safetensors"
    again.write_bytes(model_bytes(model))
    back = load_model(again)
    assert back.training == model.training
    assert model_bytes(back) == trained.read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize(
    "change",
    [
        lambda doc: doc.update(refit="yes"),
        lambda doc: doc.pop("augment"),
        lambda doc: doc["augment"].update(parts=["blur"]),
        lambda doc: doc["fine_tune"].update(max_epochs=0),
        lambda doc: doc["fine_tune"].update(learning_rate="fast"),
        lambda doc: doc.update(softmax_decay=-1),
    ],
)
def test_a_bad_training_record_is_one_line_naming_the_file(tmp_path, trained, change):
    _refused_with_one_line(tmp_path, trained, "training", change)


def _refused_with_one_line(tmp_path, model_path, key, change):
    """The model at ``model_path`` with its JSON metadata entry ``key`` changed by
    ``change`` (and its digest made again) is refused with one line naming the file."""
    model = load_model(model_path)
    tensors = model_tensors(model)
    metadata = model_metadata(model, tensors)
    doc = json.loads(metadata[key])
    change(doc)
    metadata[key] = json.dumps(doc)
    metadata["digest"] = tensor_digest(tensors, metadata)
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(serialize(tensors, metadata))
    with pytest.raises(ModelError, match=f"^{bad}: model ") as info:
        load_model(bad)
    assert "\n" not in str(info.value)


def test_a_format_3_model_loads_as_the_thesis_head(tmp_path):
    old = Path(__file__).resolve().parents[1] / "fixtures" / "model-format3.safetensors"
    model = load_model(old)
    assert model.training is None and model.head == "frozen"


@pytest.mark.slow
def test_the_filter_is_calibrated_on_held_out_blocks_with_the_default_observation_model(
    tmp_path, log, trained
):
    from streamplace.temporal import REJECTED_TEMPERATURE_FACTOR
    from streamplace.temporal.observation import DEFAULT_OBSERVATION

    cal = load_model(trained).calibration
    assert cal is not None
    assert cal.held_out == 20  # blocks 20-29, 70-79 of the 120 frames (one in 5 blocks of 10)
    assert cal.observation is not None and cal.observation.name == DEFAULT_OBSERVATION
    assert cal.rejected_temperature_factor == REJECTED_TEMPERATURE_FACTOR  # stored with it
    out = tmp_path / "hmm.safetensors"
    assert run_train(TrainRequest((log,), out, observation="hmm", progress=False, **FAST)) == 0
    plain = load_model(out).calibration
    assert plain is not None and plain.observation is None
    # the HMM's own T and b are fitted either way, the same
    assert (plain.temperature, plain.prior_exponent) == (cal.temperature, cal.prior_exponent)


@pytest.mark.slow
@pytest.mark.parametrize(
    "change",
    [
        lambda doc: doc.pop("observation"),
        lambda doc: doc.update(observation="switching"),
        lambda doc: doc.update(
            observation={
                "name": "kalman",
                "parameters": {},
                "temperature": 1.0,
                "prior_exponent": 0.5,
            }
        ),
        lambda doc: doc.update(
            observation={
                "name": "switching",
                "parameters": {"stay": 2.0},
                "temperature": 1.0,
                "prior_exponent": 0.5,
            }
        ),
        lambda doc: doc.update(
            observation={
                "name": "hmm",
                "parameters": {},
                "temperature": -1.0,
                "prior_exponent": 0.5,
            }
        ),
    ],
)
def test_a_bad_observation_entry_is_one_line_naming_the_file(tmp_path, switching, change):
    _refused_with_one_line(tmp_path, switching, "calibration", change)


@pytest.mark.slow
def test_replay_runs_the_fitted_observation_model_unless_asked_for_the_hmm(switching, log):
    from streamplace.replay import ReplayConfig, Summary, run_replay
    from streamplace.temporal.observation import HMM

    trained = switching
    cal = load_model(trained).calibration
    assert cal is not None
    used = {}
    for name, config in (("model", ReplayConfig()), ("hmm", ReplayConfig(observation=HMM()))):
        sink = Summary()
        seen = {}
        sink.start = lambda info, seen=seen, sink=sink: (  # type: ignore[method-assign]
            seen.update(info.settings),
            Summary.start(sink, info),
        )
        run_replay([log], trained, config, sinks=[sink])
        used[name] = seen
    fitted = cal.observation
    assert used["model"]["observation_model_used"] == (fitted.name if fitted else "hmm")
    assert used["hmm"]["observation_model_used"] == "hmm"
    assert used["hmm"]["temperature_used"] == cal.temperature
    # a rejected frame's weight is the model file's, whichever observation model runs
    for run in used.values():
        assert run["rejected_temperature_factor_used"] == cal.rejected_temperature_factor
    if fitted is not None:
        assert used["model"]["temperature_used"] == fitted.temperature
        assert used["model"]["observation_parameters_used"] == dict(fitted.parameters)


@pytest.mark.slow
def test_a_model_without_its_digest_loads_only_for_format_1(tmp_path, trained):
    model = load_model(trained)
    tensors = model_tensors(model)
    metadata = model_metadata(model, tensors)
    del metadata["digest"]
    bad = tmp_path / "nodigest.safetensors"
    bad.write_bytes(serialize(tensors, metadata))
    version = f"version {FORMAT_VERSION}"
    with pytest.raises(ModelError, match=f"^{bad}: model file is damaged .*{version}.*digest"):
        load_model(bad)
