"""The place model: posterior, rejection, and the model file (round trip, bytes, bad files)."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import warnings
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from numpy.typing import NDArray
from safetensors.numpy import load_file, save_file
from safetensors.torch import save_file as save_torch

from streamplace.classifier.configs import DBNConfig
from streamplace.classifier.features import Normalization
from streamplace.classifier.model import Calibration, PlaceModel, fit_place_model
from streamplace.classifier.modelfile import (
    DIGEST_KEY,
    FORMAT_NAME,
    FORMAT_VERSION,
    load_model,
    model_bytes,
    model_metadata,
    model_tensors,
    save_model,
    serialize,
    tensor_digest,
)
from streamplace.classifier.scoring import UNKNOWN, decide, decide_frame
from streamplace.cli import run_filters
from streamplace.cli.classifier import FiltersRequest
from streamplace.errors import ModelError, UsageError

ROOMS = ("CR", "1PO1", "KT")

Trained = tuple[PlaceModel, NDArray[np.float32], list[str]]


def dataset(n: int = 210, seed: int = 0) -> tuple[NDArray[np.float32], list[str]]:
    rng = np.random.default_rng(seed)
    patterns = rng.random((3, 24, 32)) * 255
    which = np.arange(n) % 3
    x = 0.8 * patterns[which] + 0.2 * 255 * rng.random((n, 24, 32))
    return x.astype(np.float32), [ROOMS[i] for i in which]


def small(normalization: Normalization = "local", seed: int = 1) -> DBNConfig:
    return DBNConfig(
        layers=(20, 10),
        epochs=(3, 3),
        learning_rate=0.01,
        normalization=normalization,
        seed=seed,
    )


@pytest.fixture(scope="module")
def trained() -> Trained:
    x, y = dataset()
    model, _ = fit_place_model(x, y, small())
    return model, x, y


@pytest.mark.slow
def test_posterior_is_over_the_sorted_label_set(trained: Trained) -> None:
    model, x, y = trained
    assert model.labels == tuple(sorted(ROOMS))
    p = model.posterior(x)
    assert p.shape == (len(x), 3)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-12)
    truth = np.array([model.labels.index(r) for r in y])
    assert (p.argmax(axis=1) == truth).mean() > 0.8


def test_frame_alone_gives_the_same_posterior_as_in_a_batch(trained: Trained) -> None:
    model, x, _ = trained
    batch = model.posterior(x)
    for i in (0, 1, 100, len(x) - 1):
        np.testing.assert_allclose(model.posterior(x[i])[0], batch[i], atol=1e-6)
        np.testing.assert_allclose(
            model.posterior(x[i : i + 1].reshape(1, 768))[0], batch[i], atol=1e-6
        )


def test_decide_rejects_below_threshold() -> None:
    p = np.array([[0.6, 0.3, 0.1], [0.5, 0.4, 0.1], [0.2, 0.25, 0.55], [0.1, 0.9, 0.0]])
    np.testing.assert_array_equal(decide(p), [0, UNKNOWN, 2, 1])
    np.testing.assert_array_equal(decide(p, threshold=0.0), [0, 0, 2, 1])
    assert decide_frame(p[1]) == UNKNOWN
    assert decide_frame(p[3], threshold=0.95) == UNKNOWN
    with pytest.raises(ValueError, match=r"\(N, R\)"):
        decide(p[0])


@pytest.mark.parametrize("normalization", ["local", "zca"])
@pytest.mark.slow
def test_round_trip_gives_identical_posteriors(
    tmp_path: Path, normalization: Normalization
) -> None:
    x, y = dataset(150, seed=2)
    model, _ = fit_place_model(x, y, small(normalization))
    path = tmp_path / "m.safetensors"
    save_model(model, path)
    loaded = load_model(path, expected_labels=model.labels)
    assert loaded.labels == model.labels
    assert loaded.dbn.config == model.dbn.config
    assert loaded.softmax_config == model.softmax_config
    np.testing.assert_array_equal(loaded.posterior(x), model.posterior(x))
    assert model_bytes(loaded) == path.read_bytes()
    assert not [p for p in tmp_path.iterdir() if p.name != "m.safetensors"]  # no temp left


@pytest.mark.slow
def test_same_seed_same_bytes_other_seed_other_bytes(tmp_path: Path) -> None:
    x, y = dataset(120, seed=3)
    a, _ = fit_place_model(x, y, small(seed=4))
    b, _ = fit_place_model(x, y, small(seed=4))
    c, _ = fit_place_model(x, y, small(seed=5))
    save_model(a, tmp_path / "a")
    save_model(b, tmp_path / "b")
    assert (tmp_path / "a").read_bytes() == (tmp_path / "b").read_bytes()
    assert model_bytes(a) != model_bytes(c)


def test_file_is_plain_safetensors_with_our_metadata(tmp_path: Path, trained: Trained) -> None:
    model, _, _ = trained
    path = tmp_path / "m.safetensors"
    save_model(model, path)
    tensors = load_file(str(path))  # the reference reader accepts it
    assert set(tensors) == set(model_tensors(model))
    header_len = int.from_bytes(path.read_bytes()[:8], "little")
    header = json.loads(path.read_bytes()[8 : 8 + header_len])
    meta = header["__metadata__"]
    assert meta["format"] == FORMAT_NAME
    assert meta["format_version"] == str(FORMAT_VERSION)
    assert json.loads(meta["labels"]) == list(model.labels)
    assert json.loads(meta["config"])["dbn"]["layers"] == [20, 10]


# ------------------------------------------------------------------ bad files


def rewrite(
    model: PlaceModel,
    path: Path,
    *,
    drop: Iterable[str] = (),
    meta: Mapping[str, str] | None = None,
    reshape: str | None = None,
) -> Path:
    tensors = {k: v for k, v in model_tensors(model).items() if k not in drop}
    if reshape:
        tensors[reshape] = tensors[reshape][:-1]
    metadata = {**model_metadata(model), **(meta or {})}
    path.write_bytes(serialize(tensors, metadata))
    return path


def bad_files(tmp_path: Path, model: PlaceModel) -> dict[str, tuple[Path, str]]:
    good = tmp_path / "good.safetensors"
    save_model(model, good)
    random_bytes = tmp_path / "random.bin"
    random_bytes.write_bytes(np.random.default_rng(0).bytes(4096))
    truncated = tmp_path / "truncated.safetensors"
    truncated.write_bytes(good.read_bytes()[:-100])
    foreign = tmp_path / "foreign.safetensors"
    save_file({"weight": np.zeros((3, 3), np.float32)}, str(foreign), metadata={"format": "pt"})
    bare = tmp_path / "bare.safetensors"
    save_file({"weight": np.zeros((3, 3), np.float32)}, str(bare))
    empty = tmp_path / "empty.safetensors"
    empty.write_bytes(b"")
    return {
        "random": (random_bytes, "not safetensors"),
        "truncated": (truncated, "not safetensors"),
        "foreign": (foreign, "not a streamplace model"),
        "bare": (bare, "not a streamplace model"),
        "empty": (empty, "not safetensors"),
        "newer": (
            rewrite(model, tmp_path / "newer", meta={"format_version": str(FORMAT_VERSION + 1)}),
            "newer",
        ),
        "noversion": (
            rewrite(model, tmp_path / "nov", meta={"format_version": "x"}),
            "format_version",
        ),
        "missing": (
            rewrite(model, tmp_path / "missing", drop=("rbm.1.weights",)),
            "lacks tensor 'rbm.1.weights'",
        ),
        "shape": (rewrite(model, tmp_path / "shape", reshape="softmax.bias"), "has shape"),
        "badconfig": (
            rewrite(model, tmp_path / "cfg", meta={"config": "{"}),
            "metadata is malformed",
        ),
        "nofile": (tmp_path / "absent.safetensors", "no such model file"),
        "folder": (tmp_path, "not a file"),
    }


def test_bad_files_give_a_model_error_naming_the_file(tmp_path: Path, trained: Trained) -> None:
    model, _, _ = trained
    for name, (path, fragment) in bad_files(tmp_path, model).items():
        with pytest.raises(ModelError) as info:
            load_model(path)
        message = str(info.value)
        assert str(path) in message, name
        assert fragment in message, (name, message)


def test_mismatched_label_set_is_refused(tmp_path: Path, trained: Trained) -> None:
    model, _, _ = trained
    path = tmp_path / "m.safetensors"
    save_model(model, path)
    with pytest.raises(ModelError, match="does not match") as info:
        load_model(path, expected_labels=["CR", "KT", "TL"])
    assert str(path) in str(info.value)
    assert "missing ['TL']" in str(info.value)
    with pytest.raises(ModelError, match="order differs"):
        load_model(path, expected_labels=list(reversed(model.labels)))


def test_non_finite_weights_are_refused(tmp_path: Path, trained: Trained) -> None:
    model, _, _ = trained
    tensors = model_tensors(model)
    tensors["rbm.0.weights"] = tensors["rbm.0.weights"].copy()
    tensors["rbm.0.weights"][0, 0] = np.nan
    path = tmp_path / "nan.safetensors"
    path.write_bytes(serialize(tensors, model_metadata(model)))
    with pytest.raises(ModelError, match="NaN") as info:
        load_model(path)
    assert str(path) in str(info.value)


def test_save_into_missing_folder_is_a_usage_error(tmp_path: Path, trained: Trained) -> None:
    """The same error as for every other output (streamplace.atomic.check_output)."""
    model, _, _ = trained
    with pytest.raises(UsageError, match="does not exist"):
        save_model(model, tmp_path / "no" / "m.safetensors")
    assert not os.listdir(tmp_path)


# ------------------------------------------------------------------ crafted files
# Each is our own file with one thing changed; each must be a ModelError naming the file
# and what is wrong, never another exception and never a model that loads.


@pytest.fixture(scope="module")
def trained_zca() -> PlaceModel:
    x, y = dataset(150, seed=2)
    model, _ = fit_place_model(x, y, small("zca"))
    return model


def with_config(model: PlaceModel, path: Path, section: str, key: str, value: Any) -> Path:
    """``model``'s file with ``config[section][key] = value`` (a missing key if ``...``)."""
    config = json.loads(model_metadata(model)["config"])
    if value is ...:
        del config[section][key]
    else:
        config[section][key] = value
    meta = {**model_metadata(model), "config": json.dumps(config)}
    path.write_bytes(serialize(model_tensors(model), meta))
    return path


def with_nan(model: PlaceModel, path: Path, name: str) -> Path:
    tensors = model_tensors(model)
    tensors[name] = tensors[name].copy()
    tensors[name].flat[-1] = np.nan
    path.write_bytes(serialize(tensors, model_metadata(model)))
    return path


def with_bf16(model: PlaceModel, path: Path, name: str) -> Path:
    tensors = {k: torch.from_numpy(v.copy()) for k, v in model_tensors(model).items()}
    tensors[name] = tensors[name].to(torch.bfloat16)
    save_torch(tensors, str(path), metadata=model_metadata(model))
    return path


CONFIG_CASES: dict[str, tuple[str, str, Any, list[str]]] = {
    # (section, key, value): what the message must say
    "seed-string": ("dbn", "seed", "x", ["dbn.seed", '"x"', "expected an integer"]),
    "rate-string": ("dbn", "learning_rate", "fast", ["dbn.learning_rate", "a finite number"]),
    "switch-null": ("dbn", "momentum_switch_epoch", None, ["momentum_switch_epoch", "null"]),
    "layers-float": ("dbn", "layers", [256, 128.7], ["dbn.layers", "[256, 128.7]", "integer"]),
    "cd_k-float": ("dbn", "cd_k", 1.5, ["dbn.cd_k", "1.5", "expected an integer"]),
    "cd_k-bool": ("dbn", "cd_k", True, ["dbn.cd_k", "true", "expected an integer"]),
    "epsilon-nan": ("dbn", "zca_epsilon", float("nan"), ["dbn.zca_epsilon", "finite number"]),
    "normalization": ("dbn", "normalization", "pca", ["dbn.normalization", "'local', 'zca'"]),
    "layers-not-list": ("dbn", "layers", 20, ["dbn.layers", "expected a list"]),
    "softmax-iterations": ("softmax", "max_iterations", "9", ["softmax.max_iterations"]),
    "missing-setting": ("dbn", "seed", ..., ["missing settings ['seed']"]),
    "unknown-setting": ("softmax", "colour", "red", ["unknown settings ['colour']"]),
    "out-of-range": ("dbn", "learning_rate", -1.0, ["config is invalid", "learning rate"]),
    "layer-mismatch": ("dbn", "epochs", [3], ["config is invalid", "one epoch count per layer"]),
}


@pytest.mark.parametrize("case", list(CONFIG_CASES))
def test_config_of_wrong_type_or_range_is_refused(
    tmp_path: Path, trained: Trained, case: str
) -> None:
    model, _, _ = trained
    section, key, value, fragments = CONFIG_CASES[case]
    path = with_config(model, tmp_path / f"{case}.safetensors", section, key, value)
    with pytest.raises(ModelError) as info:
        load_model(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    for fragment in fragments:
        assert fragment in message, message


@pytest.mark.parametrize(
    ("zca", "name"),
    [
        (False, "softmax.bias"),
        (False, "softmax.weights"),
        (False, "rbm.1.hidden_bias"),
        (True, "normalization.mean"),
        (True, "normalization.matrix"),
    ],
)
@pytest.mark.slow
def test_non_finite_tensors_are_refused_wherever_they_are(
    tmp_path: Path, trained: Trained, trained_zca: PlaceModel, zca: bool, name: str
) -> None:
    model = trained_zca if zca else trained[0]
    path = with_nan(model, tmp_path / "nan.safetensors", name)
    with pytest.raises(ModelError) as info:
        load_model(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert name in message and "NaN or infinite" in message, message


@pytest.mark.parametrize("name", ["softmax.bias", "rbm.0.weights"])
def test_tensor_of_another_dtype_is_refused(tmp_path: Path, trained: Trained, name: str) -> None:
    model, _, _ = trained
    path = with_bf16(model, tmp_path / "bf16.safetensors", name)
    with pytest.raises(ModelError) as info:
        load_model(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert f"tensor {name!r} has dtype BF16, expected F32" in message, message


@pytest.mark.parametrize(
    ("meta", "fragment"),
    [
        ({"config": "[" * 100_000}, "config is not JSON"),
        ({"config": "[]"}, "config is a list, expected a JSON object"),
        ({"config": '{"dbn": {}}'}, "missing settings ['softmax']"),
        ({"labels": '["CR", "CR", "KT"]'}, "duplicates"),
        ({"labels": '{"CR": 1}'}, "label set is not a non-empty list"),
        ({"format_version": " 1"}, "format_version"),
        ({"format_version": "\u0661"}, "format_version"),  # an Arabic-Indic 1
    ],
)
def test_malformed_metadata_is_refused(
    tmp_path: Path, trained: Trained, meta: dict[str, str], fragment: str
) -> None:
    model, _, _ = trained
    path = rewrite(model, tmp_path / "meta.safetensors", meta=meta)
    with pytest.raises(ModelError) as info:
        load_model(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert fragment in message, message


def test_cli_on_a_crafted_model_exits_non_zero_with_one_line(
    tmp_path: Path, trained: Trained, capsys: pytest.CaptureFixture[str]
) -> None:
    model, _, _ = trained
    path = with_config(model, tmp_path / "seed.safetensors", "dbn", "seed", "x")
    out = tmp_path / "filters.png"
    assert run_filters(FiltersRequest(path, out)) == 1
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"streamplace: {path}: model config dbn.seed"), lines
    assert "Traceback" not in captured.err + captured.out
    assert not out.exists()


def test_score_frames_counts_unknown_rooms_wrong_and_rejects_below_threshold() -> None:
    from streamplace.classifier.scoring import score_frames

    posterior = np.array([[0.9, 0.1], [0.5, 0.5], [0.2, 0.8], [0.6, 0.4]])
    truth = np.array([0, 1, -1, 0])  # frame 2's room is not in the label set
    scores = score_frames(posterior, truth)
    assert scores.accuracy == 0.5  # frames 0 and 3; frame 1's argmax is room 0
    assert scores.accepted == 0.75  # frame 1 (max 0.5) is rejected
    assert scores.accuracy_accepted == 2 / 3


def calibrated(model: PlaceModel, exponent: float) -> PlaceModel:
    r = len(model.labels)
    cal = Calibration(
        temperature=4.0,
        prior=np.full(r, 1.0 / r),
        transitions=np.full((r, r), 1.0 / r),
        step_seconds=0.2,
        step_metres=None,
        held_out=30,
        prior_exponent=exponent,
    )
    return dataclasses.replace(model, calibration=cal)


def test_calibration_round_trips_with_its_prior_exponent(tmp_path: Path, trained: Trained) -> None:
    model = calibrated(trained[0], 0.375)
    save_model(model, tmp_path / "m.safetensors")
    cal = load_model(tmp_path / "m.safetensors").calibration
    assert cal is not None
    assert (cal.temperature, cal.prior_exponent, cal.held_out) == (4.0, 0.375, 30)


def with_calibration(
    model: PlaceModel, path: Path, edit: Callable[[dict[str, Any]], object], **meta: str
) -> Path:
    """``model`` written to ``path`` with its calibration document changed by ``edit`` (and
    ``meta`` over its metadata), its digest made again: only the change is wrong."""
    metadata = {**model_metadata(model), **meta}
    doc = json.loads(metadata["calibration"])
    edit(doc)
    metadata["calibration"] = json.dumps(doc, sort_keys=True)
    tensors = model_tensors(model)
    metadata[DIGEST_KEY] = tensor_digest(tensors, metadata)
    path.write_bytes(serialize(tensors, metadata))
    return path


def drop(*keys: str) -> Callable[[dict[str, Any]], object]:
    """An edit for :func:`with_calibration` that removes ``keys``."""
    return lambda doc: [doc.pop(key) for key in keys]


def put(**values: object) -> Callable[[dict[str, Any]], object]:
    """An edit for :func:`with_calibration` that sets ``values``."""
    return lambda doc: doc.update(values)


def test_version_2_file_loads_with_the_whole_prior_divided_out(
    tmp_path: Path, trained: Trained
) -> None:
    # a version-2 file's calibration has no prior exponent: it was fitted for b = 1
    path = with_calibration(
        calibrated(trained[0], 1.0),
        tmp_path / "v2.safetensors",
        drop("prior_exponent", "observation", "rejected_temperature_factor"),  # all later
        format_version="2",
    )
    cal = load_model(path).calibration
    assert cal is not None
    assert cal.prior_exponent == 1.0
    assert cal.temperature == 4.0


def test_version_2_file_with_a_prior_exponent_is_refused(tmp_path: Path, trained: Trained) -> None:
    path = with_calibration(
        calibrated(trained[0], 0.5),
        tmp_path / "v2b.safetensors",
        drop("observation", "rejected_temperature_factor"),  # only b is too new here
        format_version="2",
    )
    with pytest.raises(ModelError, match=re.escape("unknown settings ['prior_exponent']")):
        load_model(path)


@pytest.mark.parametrize(("value", "message"), [(1.5, "prior_exponent must be in"), (None, "")])
def test_bad_prior_exponent_is_refused(
    tmp_path: Path, trained: Trained, value: float | None, message: str
) -> None:
    edit = put(prior_exponent=value)
    if value is None:
        edit = drop("prior_exponent")  # a version-3 file must have it
        message = "missing settings ['prior_exponent']"
    path = with_calibration(calibrated(trained[0], 1.0), tmp_path / "bad.safetensors", edit)
    with pytest.raises(ModelError, match=re.escape(message)) as info:
        load_model(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (0.5, "rejected_temperature_factor must be >= 1"),
        ("8", "values must be finite numbers"),
        (float("inf"), "values must be finite numbers"),
    ],
)
def test_a_bad_rejected_frame_factor_is_refused(
    tmp_path: Path, trained: Trained, value: object, message: str
) -> None:
    path = with_calibration(
        calibrated(trained[0], 1.0),
        tmp_path / "bad.safetensors",
        put(rejected_temperature_factor=value),
    )
    with pytest.raises(ModelError, match=re.escape(message)) as info:
        load_model(path)
    assert str(info.value).startswith(f"{path}: ")
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("zeroed", ["calibration.prior", "calibration.transitions"])
def test_all_zero_calibration_tensors_are_refused_without_warnings(
    tmp_path: Path, trained: Trained, zeroed: str
) -> None:
    model = calibrated(trained[0], 1.0)
    tensors = model_tensors(model)
    tensors[zeroed] = np.zeros_like(tensors[zeroed])
    meta = dict(model_metadata(model))
    meta[DIGEST_KEY] = tensor_digest(tensors, meta)
    path = tmp_path / "zero.safetensors"
    path.write_bytes(serialize(tensors, meta))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's divide warnings would print before the line
        with pytest.raises(ModelError, match="model calibration is invalid") as info:
            load_model(path)
    assert str(path) in str(info.value)
