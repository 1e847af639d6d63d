"""Fuzz the model loader: arbitrary bytes, and mutations of a valid model file. Allowed: the
very model that was saved (same labels, same tensors), or a ModelError with one line."""

from __future__ import annotations

import functools

import numpy as np
from fuzzkit import SCRATCH, mutated, outcome, scratch
from hypothesis import given
from hypothesis import strategies as st

from streamplace.classifier.configs import DBNConfig
from streamplace.classifier.model import fit_place_model
from streamplace.classifier.modelfile import load_model, model_tensors, save_model
from streamplace.errors import ModelError


@functools.cache
def base_model() -> tuple[bytes, tuple[str, ...], dict[str, np.ndarray]]:
    rng = np.random.default_rng(0)
    pixels = rng.uniform(0, 255, (40, 768)).astype(np.float32)
    rooms = tuple(["CR", "KT"] * 20)
    model, _ = fit_place_model(pixels, rooms, DBNConfig(layers=(6,), epochs=(1,)))
    path = SCRATCH / "base.safetensors"
    path.unlink(missing_ok=True)
    save_model(model, path)
    return path.read_bytes(), model.labels, model_tensors(model)


def check(data: bytes) -> None:
    path = scratch("fuzz.safetensors", data)
    model = outcome(lambda: load_model(path), ModelError)
    if model is None:
        return
    _, labels, tensors = base_model()
    assert model.labels == labels
    got = model_tensors(model)
    assert got.keys() == tensors.keys()
    for name, tensor in tensors.items():
        assert np.array_equal(got[name], tensor), name


@given(
    st.one_of(
        st.binary(max_size=300),
        st.binary(max_size=300).map(lambda b: len(b).to_bytes(8, "little") + b),
    )
)
def test_arbitrary_bytes(data: bytes) -> None:
    check(data)


@given(st.data())
def test_mutated_model_file(data: st.DataObject) -> None:
    check(data.draw(mutated(base_model()[0])))
