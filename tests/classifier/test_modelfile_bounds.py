"""A model file whose parameters no training makes (weights x1e30, the digest recomputed)
is refused at load; a model's own parameters load."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from builders import small_model
from safetensors import safe_open

from streamplace.classifier.modelfile import (
    DIGEST_KEY,
    MAX_PARAMETER,
    load_model,
    serialize,
    tensor_digest,
)
from streamplace.errors import ModelError


@pytest.fixture(scope="module")
def model_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return small_model(tmp_path_factory.mktemp("model") / "m.safetensors")


def _scaled(model_file: Path, out: Path, name: str, factor: float) -> Path:
    """The model with tensor ``name`` times ``factor``, its digest made anew (so the file
    is not damaged: only its numbers are implausible)."""
    with safe_open(str(model_file), framework="numpy") as f:
        meta = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    tensors[name] = (tensors[name].astype(np.float64) * factor).astype(np.float32)
    meta[DIGEST_KEY] = tensor_digest(tensors, meta)
    out.write_bytes(serialize(tensors, meta))
    return out


@pytest.mark.parametrize("name", ["softmax.weights", "softmax.bias", "rbm.0.weights"])
def test_parameters_no_training_makes_are_refused(model_file, tmp_path, name: str) -> None:
    bad = _scaled(model_file, tmp_path / "bad.safetensors", name, 1e30)
    with pytest.raises(ModelError, match=rf"{bad}: tensor '{name}' holds a value of magnitude"):
        load_model(bad)
    fine = _scaled(model_file, tmp_path / "fine.safetensors", name, 10.0)  # the control
    assert load_model(fine).labels == load_model(model_file).labels


def test_the_bound_is_far_above_a_trained_models_parameters(model_file) -> None:
    with safe_open(str(model_file), framework="numpy") as f:
        largest = max(float(np.abs(f.get_tensor(k)).max()) for k in f.keys())  # noqa: SIM118
    assert largest * 100 < MAX_PARAMETER
