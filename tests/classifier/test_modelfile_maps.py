"""The place maps in the model file (format version 6): they round-trip exactly (float32
poses), and a file whose maps are broken is refused in one line naming it."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from builders import small_model

from streamplace.classifier.modelfile import (
    DIGEST_KEY,
    load_model,
    model_bytes,
    model_metadata,
    model_tensors,
    save_model,
    serialize,
    tensor_digest,
)
from streamplace.errors import ModelError
from streamplace.temporal.localization import PlaceMap

POSES = np.array([[0.0, 0.0, 0.0], [0.5, 0.25, 1.5], [1.0, 0.5, -3.0]])


@pytest.fixture(scope="module")
def mapped(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    root = tmp_path_factory.mktemp("maps")
    model = load_model(small_model(root / "small.safetensors"))
    maps = (PlaceMap("a", POSES, np.array([0, 1, 1])), PlaceMap("b", POSES[:1], np.array([1])))
    return replace(model, place_maps=maps)


def test_maps_round_trip_and_the_same_model_gives_the_same_bytes(mapped, tmp_path: Path) -> None:
    path = tmp_path / "m.safetensors"
    save_model(mapped, path)
    back = load_model(path)
    assert [m.lab for m in back.place_maps] == ["a", "b"]
    np.testing.assert_array_equal(back.place_maps[0].poses, POSES.astype(np.float32))
    np.testing.assert_array_equal(back.place_maps[0].rooms, [0, 1, 1])
    np.testing.assert_array_equal(back.place_maps[1].rooms, [1])
    assert back.place_map("b") is back.place_maps[1] and back.place_map("c") is None
    assert model_bytes(back) == path.read_bytes()


def forged(model, path: Path, tensors=None, **meta: str) -> Path:  # type: ignore[no-untyped-def]
    """``model`` written with ``tensors`` and ``meta`` over its own, digest made again."""
    metadata = {**model_metadata(model), **meta}
    all_tensors = {**model_tensors(model), **(tensors or {})}
    metadata[DIGEST_KEY] = tensor_digest(all_tensors, metadata)
    path.write_bytes(serialize(all_tensors, metadata))
    return path


@pytest.mark.parametrize(
    ("tensors", "meta", "says"),
    [
        ({"place_map.rooms": np.array([0, 2, 1, 1], np.float32)}, {}, "not an index below 2"),
        ({"place_map.rooms": np.array([0, 0.5, 1, 1], np.float32)}, {}, "not an index"),
        ({"place_map.labs": np.array([0, 0, 0, 2], np.float32)}, {}, "not an index below 2"),
        ({"place_map.labs": np.array([0, 0, 0, 0], np.float32)}, {}, "of 'b' has no pose"),
        ({"place_map.poses": np.full((4, 3), np.nan, np.float32)}, {}, "NaN or infinite"),
        ({"place_map.poses": np.zeros((4, 2), np.float32)}, {}, "shape [4, 2], expected [4, 3]"),
        ({}, {"place_maps": json.dumps(["a", "a"])}, "not a list of distinct lab names"),
        ({}, {"place_maps": json.dumps("a")}, "not a list of distinct lab names"),
    ],
)
def test_a_broken_map_is_refused_in_one_line_naming_the_file(
    mapped, tmp_path: Path, tensors, meta, says
) -> None:
    path = forged(mapped, tmp_path / "bad.safetensors", tensors, **meta)
    with pytest.raises(ModelError) as err:
        load_model(path)
    text = str(err.value)
    assert text.startswith(str(path)) and says in text and "\n" not in text
