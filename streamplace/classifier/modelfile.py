"""The model file of a :class:`~streamplace.classifier.model.PlaceModel`.

The model file is one `safetensors <https://github.com/huggingface/safetensors>`_ file: the
tensors (all float32, little-endian) and, in the header's ``__metadata__``, the strings
``format`` = ``"streamplace-model"``, ``format_version``, ``config`` (JSON) and ``labels``
(JSON list), and ``digest`` (:func:`tensor_digest`, checked at load). Loading it executes
no code. The file is written by this module rather than by
``safetensors.save``, whose metadata order changes from one process to the next: here the
keys and tensors are sorted, so the same model always gives the same bytes.

- writing: :func:`model_tensors`, :func:`model_metadata` (with :func:`tensor_digest`),
  :func:`serialize`, :func:`model_bytes`, :func:`save_model`;
- reading: :func:`load_model`, which checks the header (format name and version, every
  tensor float32), builds the model from the checked entries
  (:mod:`streamplace.classifier.entries`) and the tensors (each of the expected shape and
  finite, none left over), then checks the digest.

A weight or bias of the DBN or the softmax larger in magnitude than :data:`MAX_PARAMETER`
is refused, digest or not: weight decay (thesis §2.3.2.3, from eq. 2.26) keeps a trained
model's parameters near 1 (measured: at most 26, a softmax bias, over the demo's and the
tests' models). With its softmax a thousand times larger, a demo model put 97% of a night
drive's frames at a posterior of exactly 1 and every frame above 0.9999: rejection (§5.5)
and the filter's calibration would measure nothing.
"""

from __future__ import annotations

import hashlib
import json
import struct
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from safetensors import SafetensorError, safe_open

from streamplace.atomic import atomic_file, check_output
from streamplace.classifier.entries import (
    calibration_entry,
    config_entry,
    json_entry,
    training_entry,
)
from streamplace.classifier.features import ZCA
from streamplace.classifier.model import Calibration, PlaceModel, TrainingInfo
from streamplace.errors import ConfigError, ModelError
from streamplace.temporal.localization import PlaceMap

FORMAT_NAME = "streamplace-model"
FORMAT_VERSION = 6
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
#: Version 5 adds ``rejected_temperature_factor`` to the calibration entry: how many times
#: more the filter tempers a frame the classifier rejects (its evidence is weak, not none),
#: or null. Earlier files load with null, the filter they were calibrated for: a rejected
#: frame is predicted, not updated.
#: Version 6 adds the place maps (:mod:`streamplace.temporal.localization`): a
#: ``place_maps`` metadata entry (JSON list of lab names) and tensors ``place_map.poses``
#: (M, 3: x, y, yaw in the map frame), ``place_map.rooms`` (M,, indices into the labels) and
#: ``place_map.labs`` (M,, indices into the list), present when the training logs had map
#: poses. Earlier files load without maps: the replay filters over rooms alone.

_RBM_SHAPES = {"weights": ("V", "H"), "visible_bias": ("V",), "hidden_bias": ("H",)}
#: The dtype of every tensor, as the safetensors header spells it.
_DTYPE = "F32"
#: What a malformed file may still raise from deep inside numpy, torch or the dataclasses;
#: :func:`load_model` turns any of them into a :class:`ModelError` naming the file.
_BUILD_ERRORS = (KeyError, TypeError, ValueError, OverflowError, RecursionError)


def model_tensors(model: PlaceModel) -> dict[str, NDArray[np.float32]]:
    """Every parameter of ``model`` by its name in the model file."""
    import torch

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
    if model.place_maps:
        maps = model.place_maps
        out["place_map.poses"] = np.concatenate([m.poses for m in maps]).astype(np.float32)
        out["place_map.rooms"] = np.concatenate([m.rooms for m in maps]).astype(np.float32)
        out["place_map.labs"] = np.concatenate(
            [np.full(m.rooms.shape[0], i) for i, m in enumerate(maps)]
        ).astype(np.float32)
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
    if model.place_maps:
        metadata["place_maps"] = json.dumps([m.lab for m in model.place_maps])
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
        "rejected_temperature_factor": cal.rejected_temperature_factor,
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


#: The largest magnitude of a DBN or softmax parameter a model file may hold.
MAX_PARAMETER = 1e4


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
    version = int(metadata["format_version"])  # checked on reading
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


def _build(
    path: Path, metadata: dict[str, str], tensors: dict[str, NDArray[np.float32]]
) -> PlaceModel:
    import torch  # here, not at the top: a command reads its defaults without torch

    from streamplace.classifier.dbn import DBN, Normalizer
    from streamplace.classifier.rbm import RBM
    from streamplace.classifier.softmax import Softmax

    version = int(metadata["format_version"])  # checked on reading
    dbn_config, softmax_config, rbm_configs = config_entry(
        path, json_entry(path, metadata, "config")
    )
    labels = json_entry(path, metadata, "labels")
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
        largest = float(np.abs(tensor).max(initial=0.0))
        if name.startswith(("rbm.", "softmax.")) and largest > MAX_PARAMETER:
            raise ModelError(
                f"{path}: tensor {name!r} holds a value of magnitude {largest:.3g}, beyond the "
                f"{MAX_PARAMETER:g} no training makes (a trained model's are near 1)"
            )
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
        calibration = calibration_entry(path, metadata, take, len(labels), version)
        known |= {"calibration.prior", "calibration.transitions"}
    if zca is not None:
        known |= {"normalization.mean", "normalization.matrix"}
    maps = _place_maps(path, metadata, tensors, take, len(labels)) if version >= 6 else ()
    known |= {"place_map.poses", "place_map.rooms", "place_map.labs"} if maps else set()
    extra = sorted(set(tensors) - known)
    if extra:
        raise ModelError(f"{path}: model file has unexpected tensors {extra}")
    training = training_entry(path, metadata, version) if "training" in metadata else None
    dbn = DBN(dbn_config, Normalizer(dbn_config.normalization, zca), tuple(rbms))
    try:
        return PlaceModel(tuple(labels), dbn, softmax, softmax_config, calibration, training, maps)
    except ValueError as exc:
        raise ModelError(f"{path}: model file is inconsistent ({exc})") from None


def _place_maps(
    path: Path,
    metadata: Mapping[str, str],
    tensors: Mapping[str, NDArray[np.float32]],
    take: Callable[[str, tuple[int, ...]], NDArray[np.float32]],
    n_rooms: int,
) -> tuple[PlaceMap, ...]:
    if "place_maps" not in metadata:
        return ()
    labs = json_entry(path, metadata, "place_maps")
    if (
        not isinstance(labs, list)
        or not labs
        or not all(isinstance(x, str) and x for x in labs)
        or len(set(labs)) != len(labs)
    ):
        raise ModelError(f"{path}: place_maps is not a list of distinct lab names")
    poses = tensors.get("place_map.poses")
    if poses is None or poses.ndim != 2 or poses.shape[0] == 0:
        raise ModelError(f"{path}: model file lacks tensor 'place_map.poses' (M, 3)")
    m = poses.shape[0]
    poses = take("place_map.poses", (m, 3))
    rooms = take("place_map.rooms", (m,))
    lab_index = take("place_map.labs", (m,))
    for name, values, limit in (("rooms", rooms, n_rooms), ("labs", lab_index, len(labs))):
        whole = np.array_equal(values, np.round(values))
        if not whole or values.min() < 0 or values.max() >= limit:
            raise ModelError(
                f"{path}: tensor 'place_map.{name}' holds a value that is not an index "
                f"below {limit}"
            )
    out = []
    for i, lab in enumerate(labs):
        mask = lab_index == i
        if not mask.any():
            raise ModelError(f"{path}: the place map of {lab!r} has no pose")
        out.append(PlaceMap(lab, poses[mask].astype(np.float64), rooms[mask].astype(np.int64)))
    return tuple(out)
