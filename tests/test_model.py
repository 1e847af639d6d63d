"""The place model: posterior, rejection, and the model file (round trip, bytes, bad files)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from safetensors.numpy import load_file, save_file

from streamplace.dbn import DBNConfig
from streamplace.errors import ModelError
from streamplace.model import (
    FORMAT_NAME,
    FORMAT_VERSION,
    UNKNOWN,
    PlaceModel,
    decide,
    decide_frame,
    fit_place_model,
    serialize,
)

ROOMS = ("CR", "1PO1", "KT")


def dataset(n: int = 210, seed: int = 0):
    rng = np.random.default_rng(seed)
    patterns = rng.random((3, 24, 32)) * 255
    which = np.arange(n) % 3
    x = 0.8 * patterns[which] + 0.2 * 255 * rng.random((n, 24, 32))
    return x.astype(np.float32), [ROOMS[i] for i in which]


def small(normalization: str = "local", seed: int = 1) -> DBNConfig:
    return DBNConfig(
        layers=(20, 10),
        epochs=(3, 3),
        learning_rate=0.01,
        normalization=normalization,
        seed=seed,  # type: ignore[arg-type]
    )


@pytest.fixture(scope="module")
def trained():
    x, y = dataset()
    model, _ = fit_place_model(x, y, small())
    return model, x, y


def test_posterior_is_over_the_sorted_label_set(trained):
    model, x, y = trained
    assert model.labels == tuple(sorted(ROOMS))
    p = model.posterior(x)
    assert p.shape == (len(x), 3)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-12)
    truth = np.array([model.labels.index(r) for r in y])
    assert (p.argmax(axis=1) == truth).mean() > 0.8


def test_frame_alone_gives_the_same_posterior_as_in_a_batch(trained):
    model, x, _ = trained
    batch = model.posterior(x)
    for i in (0, 1, 100, len(x) - 1):
        np.testing.assert_allclose(model.posterior(x[i])[0], batch[i], atol=1e-6)
        np.testing.assert_allclose(
            model.posterior(x[i : i + 1].reshape(1, 768))[0], batch[i], atol=1e-6
        )


def test_decide_rejects_below_threshold():
    p = np.array([[0.6, 0.3, 0.1], [0.5, 0.4, 0.1], [0.2, 0.25, 0.55], [0.1, 0.9, 0.0]])
    np.testing.assert_array_equal(decide(p), [0, UNKNOWN, 2, 1])
    np.testing.assert_array_equal(decide(p, threshold=0.0), [0, 0, 2, 1])
    assert decide_frame(p[1]) == UNKNOWN
    assert decide_frame(p[3], threshold=0.95) == UNKNOWN
    with pytest.raises(ValueError, match=r"\(N, R\)"):
        decide(p[0])


@pytest.mark.parametrize("normalization", ["local", "zca"])
def test_round_trip_gives_identical_posteriors(tmp_path, normalization):
    x, y = dataset(150, seed=2)
    model, _ = fit_place_model(x, y, small(normalization))
    path = tmp_path / "m.safetensors"
    model.save(path)
    loaded = PlaceModel.load(path, expected_labels=model.labels)
    assert loaded.labels == model.labels
    assert loaded.dbn.config == model.dbn.config
    assert loaded.softmax_config == model.softmax_config
    np.testing.assert_array_equal(loaded.posterior(x), model.posterior(x))
    assert loaded.to_bytes() == path.read_bytes()
    assert not [p for p in tmp_path.iterdir() if p.name != "m.safetensors"]  # no temp left


def test_same_seed_same_bytes_other_seed_other_bytes(tmp_path):
    x, y = dataset(120, seed=3)
    a, _ = fit_place_model(x, y, small(seed=4))
    b, _ = fit_place_model(x, y, small(seed=4))
    c, _ = fit_place_model(x, y, small(seed=5))
    a.save(tmp_path / "a")
    b.save(tmp_path / "b")
    assert (tmp_path / "a").read_bytes() == (tmp_path / "b").read_bytes()
    assert a.to_bytes() != c.to_bytes()


def test_file_is_plain_safetensors_with_our_metadata(tmp_path, trained):
    model, _, _ = trained
    path = tmp_path / "m.safetensors"
    model.save(path)
    tensors = load_file(str(path))  # the reference reader accepts it
    assert set(tensors) == set(model.tensors())
    header_len = int.from_bytes(path.read_bytes()[:8], "little")
    header = json.loads(path.read_bytes()[8 : 8 + header_len])
    meta = header["__metadata__"]
    assert meta["format"] == FORMAT_NAME
    assert meta["format_version"] == str(FORMAT_VERSION)
    assert json.loads(meta["labels"]) == list(model.labels)
    assert json.loads(meta["config"])["dbn"]["layers"] == [20, 10]


# ------------------------------------------------------------------ bad files


def rewrite(model: PlaceModel, path, *, drop=(), meta=None, reshape=None):
    tensors = {k: v for k, v in model.tensors().items() if k not in drop}
    if reshape:
        tensors[reshape] = tensors[reshape][:-1]
    metadata = {**model.metadata(), **(meta or {})}
    path.write_bytes(serialize(tensors, metadata))
    return path


def bad_files(tmp_path, model):
    good = tmp_path / "good.safetensors"
    model.save(good)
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
        "newer": (rewrite(model, tmp_path / "newer", meta={"format_version": "2"}), "newer"),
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


def test_bad_files_give_a_model_error_naming_the_file(tmp_path, trained):
    model, _, _ = trained
    for name, (path, fragment) in bad_files(tmp_path, model).items():
        with pytest.raises(ModelError) as info:
            PlaceModel.load(path)
        message = str(info.value)
        assert str(path) in message, name
        assert fragment in message, (name, message)


def test_mismatched_label_set_is_refused(tmp_path, trained):
    model, _, _ = trained
    path = tmp_path / "m.safetensors"
    model.save(path)
    with pytest.raises(ModelError, match="does not match") as info:
        PlaceModel.load(path, expected_labels=["CR", "KT", "TL"])
    assert str(path) in str(info.value)
    assert "missing ['TL']" in str(info.value)
    with pytest.raises(ModelError, match="order differs"):
        PlaceModel.load(path, expected_labels=list(reversed(model.labels)))


def test_non_finite_weights_are_refused(tmp_path, trained):
    model, _, _ = trained
    tensors = model.tensors()
    tensors["rbm.0.weights"] = tensors["rbm.0.weights"].copy()
    tensors["rbm.0.weights"][0, 0] = np.nan
    path = tmp_path / "nan.safetensors"
    path.write_bytes(serialize(tensors, model.metadata()))
    with pytest.raises(ModelError, match="NaN") as info:
        PlaceModel.load(path)
    assert str(path) in str(info.value)


def test_save_into_missing_folder_is_a_model_error(tmp_path, trained):
    model, _, _ = trained
    with pytest.raises(ModelError, match="does not exist"):
        model.save(tmp_path / "no" / "m.safetensors")
    assert not os.listdir(tmp_path)
