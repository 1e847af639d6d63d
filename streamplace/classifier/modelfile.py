"""The model file of a :class:`~streamplace.classifier.model.PlaceModel`.

The model file is one `safetensors <https://github.com/huggingface/safetensors>`_ file: the
tensors (all float32, little-endian) and, in the header's ``__metadata__``, the strings
``format`` = ``"streamplace-model"``, ``format_version``, ``config`` (JSON) and ``labels``
(JSON list), and ``digest`` (:func:`tensor_digest`, checked at load). Loading it executes
no code. The file is written by this module rather than by
``safetensors.save``, whose metadata order changes from one process to the next: here the
keys and tensors are sorted, so the same model always gives the same bytes.

Size: over 400 lines because writing, the digest and the typed check of every setting and
tensor on load are one file format, checked in one place.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import struct
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any, Literal, TypeVar

import numpy as np
import torch
from numpy.typing import NDArray
from safetensors import SafetensorError, safe_open

from streamplace.atomic import atomic_file, check_output
from streamplace.classifier.augment import AugmentConfig
from streamplace.classifier.dbn import DBN, DBNConfig, Normalizer
from streamplace.classifier.features import ZCA
from streamplace.classifier.finetune import FineTuneConfig
from streamplace.classifier.model import Calibration, ObservationFit, PlaceModel, TrainingInfo
from streamplace.classifier.rbm import RBM, RBMConfig
from streamplace.classifier.softmax import Softmax, SoftmaxConfig
from streamplace.errors import ConfigError, ModelError

FORMAT_NAME = "streamplace-model"
FORMAT_VERSION = 4
#: Version 2 adds the Bayes filter's calibration: tensors ``calibration.prior`` (R,) and
#: ``calibration.transitions`` (R, R), and a ``calibration`` metadata entry (JSON:
#: temperature, step_seconds, step_metres, held_out), present when ``train`` calibrated. A
#: version-1 file, like a model trained without calibration, loads with ``calibration``
#: None; the replay then needs ``--transitions stay`` and uses temperature 1.
#: Version 3 adds ``prior_exponent`` to the calibration entry (the likelihood divides the
#: tempered posterior by ``prior ** prior_exponent``). A version-2 file loads with
#: ``prior_exponent`` 1, the likelihood it was calibrated for.
#: Version 4 adds a ``training`` metadata entry (JSON: ``fine_tune``, the
#: :class:`~streamplace.classifier.finetune.FineTuneConfig` that produced the weights or null
#: for the thesis's frozen codes; ``augment``; ``refit``; ``softmax_decay``). A file without it
#: (every earlier version) holds a frozen-code model. Version 4 also adds ``observation`` to
#: the calibration entry: null (the plain HMM) or the fitted observation model's ``name``,
#: ``parameters``, ``temperature`` and ``prior_exponent``; earlier files load with the HMM.

_RBM_SHAPES = {"weights": ("V", "H"), "visible_bias": ("V",), "hidden_bias": ("H",)}
#: The dtype of every tensor, as the safetensors header spells it.
_DTYPE = "F32"
#: What a malformed file may still raise from deep inside numpy, torch or the dataclasses;
#: :func:`load_model` turns any of them into a :class:`ModelError` naming the file.
_BUILD_ERRORS = (KeyError, TypeError, ValueError, OverflowError, RecursionError)

_T = TypeVar("_T")


def model_tensors(model: PlaceModel) -> dict[str, NDArray[np.float32]]:
    """Every parameter of ``model`` by its name in the model file."""
    out: dict[str, NDArray[np.float32]] = {}
    zca = model.dbn.normalizer.zca
    if zca is not None:
        out["normalization.mean"] = np.asarray(zca.mean, dtype=np.float32)
        out["normalization.matrix"] = np.asarray(zca.matrix, dtype=np.float32)
    for i, rbm in enumerate(model.dbn.rbms):
        for name, tensor in rbm.tensors().items():
            out[f"rbm.{i}.{name}"] = tensor.detach().to(torch.float32).numpy()
    for name, tensor in model.softmax.tensors().items():
        out[f"softmax.{name}"] = tensor.detach().to(torch.float32).numpy()
    if model.calibration is not None:
        out["calibration.prior"] = model.calibration.prior.astype(np.float32)
        out["calibration.transitions"] = model.calibration.transitions.astype(np.float32)
    return out


def model_metadata(
    model: PlaceModel, tensors: Mapping[str, NDArray[np.float32]] | None = None
) -> dict[str, str]:
    """The header metadata of ``model``'s file: format, version, config and label set, and
    the digest of ``tensors`` (:func:`model_tensors`, made here when not given)."""
    config = {"dbn": model.dbn.config.to_json(), "softmax": asdict(model.softmax_config)}
    metadata = {
        "format": FORMAT_NAME,
        "format_version": str(FORMAT_VERSION),
        "config": json.dumps(config, sort_keys=True),
        "labels": json.dumps(list(model.labels)),
        **_calibration_metadata(model.calibration),
        **_training_metadata(model.training),
    }
    metadata[DIGEST_KEY] = tensor_digest(
        model_tensors(model) if tensors is None else tensors, metadata
    )
    return metadata


#: The metadata entry holding :func:`tensor_digest` (safetensors has no checksum of its own).
DIGEST_KEY = "digest"


def tensor_digest(
    tensors: Mapping[str, NDArray[np.float32]], metadata: Mapping[str, str] | None = None
) -> str:
    """``sha256:<hex>`` of every tensor's name, shape and little-endian float32 bytes, in
    name order, then of the other metadata entries (label names, config), in key order.
    Checked at load: a flipped byte in the tensor data (or in a label's name) is a damaged
    file. A file of format version 1 without it loads unchecked."""
    h = hashlib.sha256()
    others = {k: v for k, v in (metadata or {}).items() if k != DIGEST_KEY}
    h.update(json.dumps(others, sort_keys=True).encode())
    for name in sorted(tensors):
        array = np.ascontiguousarray(tensors[name], dtype="<f4")
        h.update(json.dumps([name, list(array.shape)]).encode())
        h.update(array.tobytes())
    return f"sha256:{h.hexdigest()}"


def _calibration_metadata(cal: Calibration | None) -> dict[str, str]:
    if cal is None:
        return {}
    doc = {
        "temperature": cal.temperature,
        "step_seconds": cal.step_seconds,
        "step_metres": cal.step_metres,
        "held_out": cal.held_out,
        "prior_exponent": cal.prior_exponent,
        "observation": None
        if cal.observation is None
        else {
            "name": cal.observation.name,
            "parameters": dict(cal.observation.parameters),
            "temperature": cal.observation.temperature,
            "prior_exponent": cal.observation.prior_exponent,
        },
    }
    return {"calibration": json.dumps(doc, sort_keys=True)}


def _training_metadata(info: TrainingInfo | None) -> dict[str, str]:
    if info is None:
        return {}
    doc = {
        "fine_tune": None if info.fine_tune is None else asdict(info.fine_tune),
        "augment": {**asdict(info.augment), "parts": list(info.augment.parts)},
        "refit": info.refit,
        "softmax_decay": info.softmax_decay,
    }
    return {"training": json.dumps(doc, sort_keys=True)}


def model_bytes(model: PlaceModel) -> bytes:
    """The model file's bytes: the same model always gives the same bytes."""
    tensors = model_tensors(model)
    return serialize(tensors, model_metadata(model, tensors))


def save_model(model: PlaceModel, path: Path | str, *, force: bool = False) -> None:
    """Write the model file atomically: a temporary file beside ``path``, then a rename.
    The output is checked as every output is (:func:`streamplace.atomic.check_output`)."""
    path = Path(path)
    check_output(path, force=force)
    with atomic_file(path) as stream:
        stream.write(model_bytes(model))


def load_model(path: Path | str, expected_labels: Sequence[str] | None = None) -> PlaceModel:
    """Read a model file; :class:`ModelError` naming ``path`` when it is not one of ours,
    is of a newer format, has a config of the wrong types or out of range, lacks a
    tensor, has a tensor of the wrong dtype, shape or with non-finite values, or (given
    ``expected_labels``) was trained on another label set. Nothing else escapes."""
    path = Path(path)
    try:
        metadata, tensors = _read_safetensors(path)
        model = _build(path, metadata, tensors)
        _check_digest(path, metadata, tensors)
    except ConfigError as exc:  # a setting the RBM or ZCA refuses
        raise ModelError(f"{path}: model file does not hold a valid model ({exc})") from None
    except _BUILD_ERRORS as exc:  # a check this module lacks: still the file's fault
        raise ModelError(
            f"{path}: model file does not hold a valid model ({type(exc).__name__}: {exc})"
        ) from None
    if expected_labels is not None:
        model.check_labels(expected_labels, path)
    return model


# ---------------------------------------------------------------------- serialization


def serialize(tensors: Mapping[str, NDArray[np.float32]], metadata: Mapping[str, str]) -> bytes:
    """The safetensors bytes of float32 ``tensors`` and string ``metadata``, in sorted order.

    Layout (safetensors spec): an 8-byte little-endian header length, the JSON header padded
    with spaces to a multiple of 8, then the tensors' bytes back to back.
    """
    header: dict[str, Any] = {"__metadata__": {k: metadata[k] for k in sorted(metadata)}}
    blobs: list[bytes] = []
    offset = 0
    for name in sorted(tensors):
        blob = np.ascontiguousarray(tensors[name], dtype="<f4").tobytes()
        shape = list(np.shape(tensors[name]))
        header[name] = {
            "dtype": "F32",
            "shape": shape,
            "data_offsets": [offset, offset + len(blob)],
        }
        blobs.append(blob)
        offset += len(blob)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + b"".join(blobs)


def _read_safetensors(path: Path) -> tuple[dict[str, str], dict[str, NDArray[np.float32]]]:
    if not path.exists():
        raise ModelError(f"{path}: no such model file")
    if not path.is_file():
        raise ModelError(f"{path}: not a file (expected a streamplace model file)")
    try:
        with safe_open(str(path), framework="numpy") as f:
            metadata = f.metadata() or {}
            if metadata.get("format") != FORMAT_NAME:
                raise ModelError(f"{path}: a safetensors file, but not a streamplace model")
            _check_version(path, metadata.get("format_version"))
            names = sorted(f.keys())
            for name in names:  # from the header, before numpy is asked to read the data
                dtype = f.get_slice(name).get_dtype()
                if dtype != _DTYPE:
                    raise ModelError(
                        f"{path}: tensor {name!r} has dtype {dtype}, expected {_DTYPE} (float32)"
                    )
            tensors = {name: np.asarray(f.get_tensor(name)) for name in names}
    except SafetensorError as exc:
        raise ModelError(f"{path}: not a streamplace model file (not safetensors: {exc})") from None
    except OSError as exc:
        raise ModelError(f"{path}: cannot read model file: {exc.strerror}") from None
    for name, tensor in tensors.items():
        if tensor.dtype != np.float32:
            raise ModelError(f"{path}: tensor {name!r} is {tensor.dtype}, expected float32")
    return dict(metadata), tensors


def _check_digest(
    path: Path, metadata: Mapping[str, str], tensors: Mapping[str, NDArray[np.float32]]
) -> None:
    digest = metadata.get(DIGEST_KEY)
    version = int(metadata.get("format_version", FORMAT_VERSION))  # checked on reading
    if digest is None and version > 1:  # every file since version 2 was written with one
        raise ModelError(
            f"{path}: model file is damaged (format version {version} files carry a digest; "
            "this one has none)"
        )
    if digest is None:  # a version-1 file from before the digest holds exactly these entries
        extra = sorted(set(metadata) - {"format", "format_version", "config", "labels"})
        if extra:
            raise ModelError(
                f"{path}: model file is damaged (no digest, but unknown metadata {extra})"
            )
        return
    if digest != tensor_digest(tensors, metadata):
        raise ModelError(
            f"{path}: model file is damaged (its tensors do not match the digest it records)"
        )


def _check_version(path: Path, text: str | None) -> None:
    # ASCII digits only: int() would also take " 1", "+1", "1_0" and other scripts' digits
    ok = text is not None and text.isascii() and text.isdigit()
    version = int(text) if ok and text is not None else None
    if version is None or version < 1:
        raise ModelError(f"{path}: model file has no valid format_version ({text!r})")
    if version > FORMAT_VERSION:
        raise ModelError(
            f"{path}: model format version {version} is newer than this streamplace "
            f"reads ({FORMAT_VERSION}); upgrade streamplace"
        )


def _calibration(
    path: Path,
    metadata: Mapping[str, str],
    take: Callable[[str, tuple[int, ...]], NDArray[np.float32]],
    rooms: int,
) -> Calibration:
    doc = _json_metadata(path, metadata, "calibration")
    if not isinstance(doc, dict):
        raise ModelError(f"{path}: model calibration is {_kind(doc)}, expected a JSON object")
    version = int(metadata.get("format_version", FORMAT_VERSION))
    exponent = ["prior_exponent"] if version >= 3 else []  # version 2: 1, as calibrated
    observation = ["observation"] if version >= 4 else []  # before 4: the plain HMM
    _check_keys(
        path,
        "calibration",
        doc,
        ["held_out", "step_metres", "step_seconds", "temperature", *exponent, *observation],
    )
    values = {k: _as_float(doc[k]) for k in ("temperature", "step_seconds", *exponent)}
    metres = doc["step_metres"]
    held = doc["held_out"]
    if None in values.values() or (metres is not None and _as_float(metres) is None):
        raise ModelError(f"{path}: model calibration values must be finite numbers")
    if not isinstance(held, int) or isinstance(held, bool) or held < 0:
        raise ModelError(f"{path}: model calibration held_out must be a count")
    prior = take("calibration.prior", (rooms,)).astype(np.float64)
    trans = take("calibration.transitions", (rooms, rooms)).astype(np.float64)
    try:
        with np.errstate(divide="raise", invalid="raise"):  # an all-zero prior or row
            prior = prior / prior.sum()
            trans = trans / trans.sum(axis=1, keepdims=True)
        return Calibration(
            temperature=float(doc["temperature"]),
            prior=prior,
            transitions=trans,
            step_seconds=float(doc["step_seconds"]),
            step_metres=None if metres is None else float(metres),
            held_out=held,
            prior_exponent=float(doc["prior_exponent"]) if exponent else 1.0,
            observation=_observation(path, doc.get("observation")),
        )
    except (ValueError, ZeroDivisionError, FloatingPointError) as exc:
        raise ModelError(f"{path}: model calibration is invalid ({exc})") from None


def _observation(path: Path, doc: object) -> ObservationFit | None:
    """The calibration's observation entry: null, or name, parameters, T and b."""
    if doc is None:
        return None
    if not isinstance(doc, dict):
        raise ModelError(
            f"{path}: model calibration observation is {_kind(doc)}, expected an object"
        )
    _check_keys(path, "observation", doc, ["name", "parameters", "prior_exponent", "temperature"])
    name, params = doc["name"], doc["parameters"]
    t, b = _as_float(doc["temperature"]), _as_float(doc["prior_exponent"])
    ok = isinstance(params, dict) and all(
        isinstance(k, str) and (v is None or _as_float(v) is not None) for k, v in params.items()
    )
    if not isinstance(name, str) or not ok or t is None or b is None:
        raise ModelError(
            f"{path}: model calibration observation needs a name, numeric parameters, T and b"
        )
    values = tuple(sorted((k, None if v is None else float(v)) for k, v in params.items()))
    try:
        return ObservationFit(name, values, t, b)
    except ValueError as exc:
        raise ModelError(f"{path}: model calibration observation is invalid ({exc})") from None


def _training(path: Path, metadata: Mapping[str, str]) -> TrainingInfo:
    version = int(metadata.get("format_version", FORMAT_VERSION))
    if version < 4:
        raise ModelError(f"{path}: model format version {version} has no training entry")
    doc = _json_metadata(path, metadata, "training")
    if not isinstance(doc, dict):
        raise ModelError(f"{path}: model training is {_kind(doc)}, expected a JSON object")
    _check_keys(path, "training", doc, ["augment", "fine_tune", "refit", "softmax_decay"])
    refit, decay = doc["refit"], _as_float(doc["softmax_decay"])
    if not isinstance(refit, bool) or decay is None or decay < 0:
        raise ModelError(
            f"{path}: model training refit must be true or false, softmax_decay a number >= 0"
        )
    try:
        augment = _construct(
            AugmentConfig, _settings(path, "augment", doc["augment"], AugmentConfig)
        )
        tune = None
        if doc["fine_tune"] is not None:
            values = _settings(path, "fine_tune", doc["fine_tune"], FineTuneConfig)
            tune = _construct(FineTuneConfig, values)
    except ValueError as exc:
        raise ModelError(f"{path}: model training settings are invalid ({exc})") from None
    return TrainingInfo(fine_tune=tune, augment=augment, refit=refit, softmax_decay=decay)


def _build(
    path: Path, metadata: dict[str, str], tensors: dict[str, NDArray[np.float32]]
) -> PlaceModel:
    dbn_config, softmax_config, rbm_configs = _parse_config(
        path, _json_metadata(path, metadata, "config")
    )
    labels = _json_metadata(path, metadata, "labels")
    if not isinstance(labels, list) or not all(isinstance(x, str) for x in labels) or not labels:
        raise ModelError(f"{path}: model label set is not a non-empty list of strings")

    def take(name: str, shape: tuple[int, ...]) -> NDArray[np.float32]:
        if name not in tensors:
            raise ModelError(f"{path}: model file lacks tensor {name!r}")
        tensor = tensors[name]
        if tensor.shape != shape:
            raise ModelError(
                f"{path}: tensor {name!r} has shape {list(tensor.shape)}, expected {list(shape)}"
            )
        if not np.isfinite(tensor).all():
            raise ModelError(f"{path}: tensor {name!r} contains NaN or infinite values")
        return tensor

    pixels = rbm_configs[0].n_visible
    zca: ZCA | None = None
    if dbn_config.normalization == "zca":
        mean = take("normalization.mean", (pixels,))
        matrix = take("normalization.matrix", (pixels, pixels))
        try:
            zca = ZCA(mean=mean, matrix=matrix, epsilon=dbn_config.zca_epsilon)
        except ModelError as exc:
            raise ModelError(f"{path}: normalization: {exc}") from None
    rbms: list[RBM] = []
    for i, rbm_config in enumerate(rbm_configs):
        sizes = {"V": rbm_config.n_visible, "H": rbm_config.n_hidden}
        parts = {
            name: torch.from_numpy(take(f"rbm.{i}.{name}", tuple(sizes[d] for d in dims)).copy())
            for name, dims in _RBM_SHAPES.items()
        }
        try:
            rbms.append(RBM.from_tensors(rbm_config, parts))
        except ModelError as exc:
            raise ModelError(f"{path}: layer {i + 1}: {exc}") from None
    top = dbn_config.layers[-1]
    softmax = Softmax(
        weights=torch.from_numpy(take("softmax.weights", (top, len(labels))).copy()),
        bias=torch.from_numpy(take("softmax.bias", (len(labels),)).copy()),
    )
    known = {f"rbm.{i}.{n}" for i in range(len(rbms)) for n in _RBM_SHAPES}
    known |= {"softmax.weights", "softmax.bias"}
    calibration = None
    if "calibration" in metadata:
        calibration = _calibration(path, metadata, take, len(labels))
        known |= {"calibration.prior", "calibration.transitions"}
    if zca is not None:
        known |= {"normalization.mean", "normalization.matrix"}
    extra = sorted(set(tensors) - known)
    if extra:
        raise ModelError(f"{path}: model file has unexpected tensors {extra}")
    training = _training(path, metadata) if "training" in metadata else None
    dbn = DBN(dbn_config, Normalizer(dbn_config.normalization, zca), tuple(rbms))
    try:
        return PlaceModel(tuple(labels), dbn, softmax, softmax_config, calibration, training)
    except ValueError as exc:
        raise ModelError(f"{path}: model file is inconsistent ({exc})") from None


# ---------------------------------------------------------------------- config schema
#
# The config is checked against the fields of DBNConfig and SoftmaxConfig themselves: each
# field's annotation gives the JSON type its value must have (int: a JSON integer, float: a
# finite JSON number, bool: true/false, a Literal: one of its strings, tuple[X, ...]: a list
# of X), and every field must be present with no others (all of them were written since
# format version 1). Ranges are the dataclasses' own (``__post_init__`` of DBNConfig, of
# each layer's RBMConfig and of SoftmaxConfig), run here so that a bad config is refused
# before any tensor is looked at.


def _json_metadata(path: Path, metadata: Mapping[str, str], key: str) -> object:
    if key not in metadata:
        raise ModelError(f"{path}: model metadata is malformed (no {key!r} entry)")
    try:
        return json.loads(metadata[key])
    except (ValueError, RecursionError) as exc:
        raise ModelError(
            f"{path}: model metadata is malformed ({key} is not JSON: {type(exc).__name__}: {exc})"
        ) from None


def _parse_config(path: Path, doc: object) -> tuple[DBNConfig, SoftmaxConfig, list[RBMConfig]]:
    """The configs in the ``config`` metadata, or :class:`ModelError` saying what is wrong."""
    if not isinstance(doc, dict):
        raise ModelError(f"{path}: model config is {_kind(doc)}, expected a JSON object")
    _check_keys(path, "config", doc, ["dbn", "softmax"])
    dbn_values = _settings(path, "dbn", doc["dbn"], DBNConfig)
    softmax_values = _settings(path, "softmax", doc["softmax"], SoftmaxConfig)
    try:
        dbn_config = _construct(DBNConfig, dbn_values)
        rbm_configs = dbn_config.rbm_configs()
        softmax_config = _construct(SoftmaxConfig, softmax_values)
    except (ValueError, ConfigError) as exc:
        raise ModelError(f"{path}: model config is invalid ({exc})") from None
    return dbn_config, softmax_config, rbm_configs


def _construct(cls: Callable[..., _T], values: Mapping[str, object]) -> _T:
    return cls(**values)


def _check_keys(path: Path, section: str, doc: Mapping[str, object], names: list[str]) -> None:
    missing = [name for name in names if name not in doc]
    unknown = sorted(set(doc) - set(names))
    problems = [f"missing settings {missing}"] if missing else []
    problems += [f"unknown settings {unknown}"] if unknown else []
    if problems:
        raise ModelError(f"{path}: model config {section} has {' and '.join(problems)}")


def _settings(path: Path, section: str, doc: object, cls: type[Any]) -> dict[str, object]:
    """The values of JSON object ``doc`` for the fields of dataclass ``cls``, type-checked
    against the fields' annotations (lists become tuples, integers in float fields floats)."""
    if not isinstance(doc, dict):
        raise ModelError(f"{path}: model config {section} is {_kind(doc)}, expected a JSON object")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    _check_keys(path, section, doc, names)
    values: dict[str, object] = {}
    for name in names:
        expected, convert = _schema(hints[name])
        value = convert(doc[name])
        if value is None:
            raise ModelError(
                f"{path}: model config {section}.{name} is {_shown(doc[name])}, expected {expected}"
            )
        values[name] = value
    return values


def _schema(hint: object) -> tuple[str, Callable[[object], object | None]]:
    """What a field annotated ``hint`` takes in JSON, and a converter from a JSON value to
    the field's value (None when the value is not of that type)."""
    if hint is bool:
        return "true or false", lambda v: v if isinstance(v, bool) else None
    if hint is int:
        return "an integer", lambda v: v if isinstance(v, int) and not isinstance(v, bool) else None
    if hint is float:
        return "a finite number", _as_float
    if hint is str:
        return "a string", lambda v: v if isinstance(v, str) else None
    args = typing.get_args(hint)
    origin = typing.get_origin(hint)
    if origin is Literal and all(isinstance(a, str) for a in args):
        return f"one of {list(args)}", lambda v: v if isinstance(v, str) and v in args else None
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        item, convert = _schema(args[0])

        def convert_list(v: object) -> object | None:
            if not isinstance(v, list):
                return None
            items = [convert(x) for x in v]
            return None if any(x is None for x in items) else tuple(items)

        return f"a list, each item {item}", convert_list
    raise NotImplementedError(f"no JSON schema for a setting of type {hint!r}")  # our bug


def _as_float(v: object) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        x = float(v)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def _kind(value: object) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean"}.get(
        type(value), "a number" if isinstance(value, (int, float)) else "null"
    )


def _shown(value: object) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."
