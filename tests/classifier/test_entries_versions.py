"""The model file's entries against its format version (streamplace.classifier.entries):
a setting or entry the file's version does not have is refused in one line that gives the
file's own version, the real cause, not only "unknown settings".
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from safetensors import safe_open

from streamplace.classifier.modelfile import DIGEST_KEY, load_model, serialize, tensor_digest
from streamplace.cli import run_filters
from streamplace.cli.classifier import FiltersRequest
from streamplace.errors import ModelError

#: The recordings' model: format version 5, calibrated (with an observation model), trained.
MODEL = Path(__file__).resolve().parents[2] / "recordings" / "model.safetensors"


def rewritten(path: Path, version: str, calibration: dict[str, object] | None = None) -> Path:
    """The recordings' model declared of format ``version`` (its calibration replaced when
    given), with a valid digest: only the version is wrong for the entries it holds."""
    with safe_open(str(MODEL), framework="numpy") as f:
        meta = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    meta["format_version"] = version
    meta.pop("training")  # from version 4: its own message ("has no training entry") is tested
    drop_place_maps(meta, tensors)  # from version 6
    if calibration is not None:
        meta["calibration"] = json.dumps(calibration, sort_keys=True)
    del meta[DIGEST_KEY]
    meta[DIGEST_KEY] = tensor_digest(tensors, meta)
    path.write_bytes(serialize(tensors, meta))
    return path


def drop_place_maps(meta: dict[str, str], tensors: dict[str, object]) -> None:
    """Take the place maps (format version 6 on) out of a model file's entries."""
    meta.pop("place_maps", None)
    for name in [k for k in tensors if k.startswith("place_map.")]:
        del tensors[name]


def stored_calibration() -> dict[str, object]:
    with safe_open(str(MODEL), framework="numpy") as f:
        doc: dict[str, object] = json.loads(f.metadata()["calibration"])
    return doc


def refusal(path: Path) -> str:
    with pytest.raises(ModelError) as info:
        load_model(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert "\n" not in message, message
    return message


def test_the_recordings_model_loads_as_it_is() -> None:
    assert load_model(MODEL).calibration is not None


@pytest.mark.parametrize(
    ("version", "later"),
    [
        ("4", "['rejected_temperature_factor']"),
        ("3", "['observation', 'rejected_temperature_factor']"),
        ("2", "['observation', 'prior_exponent', 'rejected_temperature_factor']"),
    ],
)
def test_a_later_versions_calibration_setting_names_the_files_version(
    tmp_path: Path, version: str, later: str
) -> None:
    """Defect: 'model config calibration has unknown settings ['observation']', with no word
    that the file says it is of format version 3, which has no such setting."""
    message = refusal(rewritten(tmp_path / f"v{version}.safetensors", version))
    assert f"unknown settings {later}" in message, message
    assert f"format version {version}" in message, message


def test_a_calibration_in_a_version_1_file_names_version_1(tmp_path: Path) -> None:
    """Defect: a version-1 file (from before calibration) with a calibration entry was
    refused for its settings, as if a calibration were allowed there."""
    message = refusal(rewritten(tmp_path / "v1.safetensors", "1"))
    assert "model format version 1 has no calibration entry" in message, message


def test_a_missing_setting_names_the_version_that_needs_it(tmp_path: Path) -> None:
    doc = stored_calibration()
    del doc["prior_exponent"]
    message = refusal(rewritten(tmp_path / "v5.safetensors", "5", doc))
    assert "missing settings ['prior_exponent']" in message, message
    assert "format version 5" in message, message


def test_the_cli_gives_one_line_with_the_files_version_and_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = rewritten(tmp_path / "v3.safetensors", "3")
    out = tmp_path / "filters.png"
    assert run_filters(FiltersRequest(path, out)) == 1
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"streamplace: {path}: model calibration"), lines
    assert "format version 3" in lines[0], lines
    assert "Traceback" not in captured.err + captured.out
    assert not out.exists()


def test_a_version_4_file_loads_with_no_weight_for_a_rejected_frame(tmp_path: Path) -> None:
    """A file from before the rejected frame's weight was stored: its filter was calibrated
    with a rejected frame as no evidence, and replays so."""
    from streamplace.replay import ReplayConfig
    from streamplace.replay.config import transitions_for

    with safe_open(str(MODEL), framework="numpy") as f:
        meta = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    doc = json.loads(meta["calibration"])
    del doc["rejected_temperature_factor"]
    drop_place_maps(meta, tensors)  # from version 6
    meta["format_version"] = "4"
    meta["calibration"] = json.dumps(doc, sort_keys=True)
    del meta[DIGEST_KEY]
    meta[DIGEST_KEY] = tensor_digest(tensors, meta)
    path = tmp_path / "v4.safetensors"
    path.write_bytes(serialize(tensors, meta))
    model = load_model(path)
    assert model.calibration is not None
    assert model.calibration.rejected_temperature_factor is None
    assert transitions_for(model, ReplayConfig())[1].rejected_factor is None
    assert load_model(MODEL).calibration.rejected_temperature_factor == 8.0  # type: ignore[union-attr]
