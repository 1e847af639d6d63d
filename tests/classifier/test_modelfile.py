"""The model file (streamplace.classifier.modelfile): its digest finds a flipped byte or a
renamed label; a file from before the digest loads as before.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import pytest
from builders import (
    small_model,
)

from streamplace.classifier.modelfile import load_model
from streamplace.errors import ModelError


@pytest.fixture(scope="module")
def model_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return small_model(tmp_path_factory.mktemp("model") / "m.safetensors")


def test_flipped_tensor_byte_is_refused(model_file: Path, tmp_path: Path) -> None:
    """Defect: a flipped byte in a model's tensor data loaded without complaint."""
    data = bytearray(model_file.read_bytes())
    (header_len,) = struct.unpack("<Q", data[:8])
    data[8 + header_len + 100] ^= 0x01  # the lowest mantissa bit of one weight: still finite
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(bytes(data))
    with pytest.raises(ModelError, match="damaged") as info:
        load_model(bad)
    assert str(bad) in str(info.value)
    load_model(model_file)  # the original loads


def test_renamed_label_is_refused(model_file: Path, tmp_path: Path) -> None:
    data = model_file.read_bytes()
    bad = tmp_path / "renamed.safetensors"
    bad.write_bytes(data.replace(b'[\\"CR\\",', b'[\\"CX\\",', 1))
    assert bad.read_bytes() != data
    with pytest.raises(ModelError, match="damaged"):
        load_model(bad)


def test_a_file_without_digest_loads_as_before(model_file: Path, tmp_path: Path) -> None:
    from safetensors import safe_open

    from streamplace.classifier.modelfile import serialize

    with safe_open(str(model_file), framework="numpy") as f:
        meta = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    del meta["digest"]
    # a version-1 file: no digest yet, and none of the later entries
    meta = {k: v for k, v in meta.items() if k in ("format", "config", "labels")}
    meta["format_version"] = "1"
    tensors = {k: v for k, v in tensors.items() if not k.startswith("calibration.")}
    old = tmp_path / "v1.safetensors"
    old.write_bytes(serialize(tensors, meta))
    assert load_model(old).labels == ("CR", "KT")
    assert json.loads(meta["labels"]) == ["CR", "KT"]


def test_renamed_digest_entry_does_not_switch_the_check_off(
    model_file: Path, tmp_path: Path
) -> None:
    """Found by the fuzzer: 'digest' renamed by damage (and a tensor bit flipped) loaded
    unchecked, as a file from before the digest."""
    data = bytearray(model_file.read_bytes())
    data[data.index(b'"digest"') + 6] = ord("u")
    (header_len,) = struct.unpack("<Q", data[:8])
    data[8 + header_len + 100] ^= 0x01
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(bytes(data))
    with pytest.raises(ModelError, match="damaged"):
        load_model(bad)
