"""The place model: normalization, DBN and softmax over a label set, and its model file.

A :class:`PlaceModel` maps tiny images to a posterior over rooms (thesis §5.4, eq. 2.30) and
:func:`decide` applies the thesis's rejection (§5.5: a frame is kept only when
``max_r p(r | I) >= 0.55``).

The model file is one `safetensors <https://github.com/huggingface/safetensors>`_ file: the
tensors (all float32, little-endian) and, in the header's ``__metadata__``, the strings
``format`` = ``"streamplace-model"``, ``format_version``, ``config`` (JSON) and ``labels``
(JSON list). Loading it executes no code. The file is written by this module rather than by
``safetensors.save``, whose metadata order changes from one process to the next: here the
keys and tensors are sorted, so the same model always gives the same bytes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import struct
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal, NamedTuple, TypeVar

import numpy as np
import torch
from numpy.typing import NDArray
from safetensors import SafetensorError, safe_open

from streamplace.atomic import atomic_file
from streamplace.classifier.dbn import DBN, DBNConfig, Normalizer, as_pixels, train_dbn
from streamplace.errors import ModelError, StreamplaceError
from streamplace.classifier.features import ZCA
from streamplace.classifier.rbm import RBM, RBMConfig
from streamplace.classifier.softmax import Softmax, SoftmaxConfig, fit_softmax

FORMAT_NAME = "streamplace-model"
FORMAT_VERSION = 1
#: The thesis's rejection threshold on the largest posterior (§5.5).
REJECT_THRESHOLD = 0.55
#: The decision for a rejected frame.
UNKNOWN = -1

_RBM_SHAPES = {"weights": ("V", "H"), "visible_bias": ("V",), "hidden_bias": ("H",)}
#: The dtype of every tensor, as the safetensors header spells it.
_DTYPE = "F32"
#: What a malformed file may still raise from deep inside numpy, torch or the dataclasses;
#: :meth:`PlaceModel.load` turns any of them into a :class:`ModelError` naming the file.
_BUILD_ERRORS = (KeyError, TypeError, ValueError, OverflowError, RecursionError)

_T = TypeVar("_T")


@dataclass(frozen=True, eq=False)
class PlaceModel:
    """Normalization + DBN + softmax, with the rooms the softmax's outputs stand for."""

    labels: tuple[str, ...]  #: the label set, in softmax output order
    dbn: DBN
    softmax: Softmax
    softmax_config: SoftmaxConfig

    def __post_init__(self) -> None:
        if len(set(self.labels)) != len(self.labels):
            raise ValueError(f"label set has duplicates: {self.labels}")
        if self.softmax.n_classes != len(self.labels):
            raise ValueError(
                f"softmax has {self.softmax.n_classes} outputs for {len(self.labels)} labels"
            )
        if self.softmax.n_inputs != self.dbn.code_size:
            raise ValueError(
                f"softmax takes {self.softmax.n_inputs} inputs, DBN codes have {self.dbn.code_size}"
            )

    def codes(self, tiny_images: NDArray[np.floating]) -> NDArray[np.float64]:
        """DBN codes (N, code size) of tiny images (N, 24, 32) or (N, 768), 0..255."""
        with torch.no_grad():
            return self.dbn.code(as_pixels(tiny_images)).numpy()

    def posterior(self, tiny_images: NDArray[np.floating]) -> NDArray[np.float64]:
        """The posterior over :attr:`labels`, (N, R), for tiny images (N, 24, 32) or (N, 768).

        Each frame is computed on its own: a frame alone gets the same posterior as inside
        a batch (up to float64 rounding).
        """
        with torch.no_grad():
            return self.posterior_of_codes(self.dbn.code(as_pixels(tiny_images)))

    def posterior_of_codes(self, codes: NDArray[np.floating] | torch.Tensor) -> NDArray[np.float64]:
        """The posterior (N, R) for DBN codes (N, code size), as from :meth:`codes`."""
        with torch.no_grad():
            return self.softmax.posterior(torch.as_tensor(codes)).numpy()

    def check_labels(self, expected: Sequence[str], path: Path | str) -> None:
        """Raise :class:`ModelError` naming ``path`` unless the label set is ``expected``."""
        if tuple(expected) != self.labels:
            missing = sorted(set(expected) - set(self.labels))
            extra = sorted(set(self.labels) - set(expected))
            detail = f"missing {missing}, extra {extra}" if missing or extra else "order differs"
            raise ModelError(
                f"{path}: model label set {list(self.labels)} does not match the expected "
                f"{list(expected)} ({detail})"
            )

    # ------------------------------------------------------------------ the file

    def tensors(self) -> dict[str, NDArray[np.float32]]:
        """Every parameter by its name in the model file."""
        out: dict[str, NDArray[np.float32]] = {}
        zca = self.dbn.normalizer.zca
        if zca is not None:
            out["normalization.mean"] = np.asarray(zca.mean, dtype=np.float32)
            out["normalization.matrix"] = np.asarray(zca.matrix, dtype=np.float32)
        for i, rbm in enumerate(self.dbn.rbms):
            for name, tensor in rbm.tensors().items():
                out[f"rbm.{i}.{name}"] = tensor.detach().to(torch.float32).numpy()
        for name, tensor in self.softmax.tensors().items():
            out[f"softmax.{name}"] = tensor.detach().to(torch.float32).numpy()
        return out

    def metadata(self) -> dict[str, str]:
        config = {"dbn": self.dbn.config.to_json(), "softmax": asdict(self.softmax_config)}
        return {
            "format": FORMAT_NAME,
            "format_version": str(FORMAT_VERSION),
            "config": json.dumps(config, sort_keys=True),
            "labels": json.dumps(list(self.labels)),
        }

    def to_bytes(self) -> bytes:
        return serialize(self.tensors(), self.metadata())

    def save(self, path: Path | str) -> None:
        """Write the model file atomically: a temporary file beside ``path``, then a rename."""
        write_atomically(Path(path), self.to_bytes())

    @classmethod
    def load(cls, path: Path | str, expected_labels: Sequence[str] | None = None) -> PlaceModel:
        """Read a model file; :class:`ModelError` naming ``path`` when it is not one of ours,
        is of a newer format, has a config of the wrong types or out of range, lacks a
        tensor, has a tensor of the wrong dtype, shape or with non-finite values, or (given
        ``expected_labels``) was trained on another label set. Nothing else escapes."""
        path = Path(path)
        try:
            metadata, tensors = _read_safetensors(path)
            model = _build(path, metadata, tensors)
        except ModelError:
            raise
        except StreamplaceError as exc:  # e.g. a setting the RBM or ZCA refuses
            raise ModelError(f"{path}: model file does not hold a valid model ({exc})") from None
        except _BUILD_ERRORS as exc:  # a check this module lacks: still the file's fault
            raise ModelError(
                f"{path}: model file does not hold a valid model ({type(exc).__name__}: {exc})"
            ) from None
        if expected_labels is not None:
            model.check_labels(expected_labels, path)
        return model


def decide(
    posterior: NDArray[np.floating], threshold: float = REJECT_THRESHOLD
) -> NDArray[np.int64]:
    """The label index of each frame of ``posterior`` (N, R), or :data:`UNKNOWN` (-1) when
    its largest probability is below ``threshold`` (thesis §5.5)."""
    p = np.asarray(posterior)
    if p.ndim != 2:
        raise ValueError(f"posterior must be (N, R), got shape {p.shape}")
    best = p.argmax(axis=1).astype(np.int64)
    return np.where(p.max(axis=1) >= threshold, best, UNKNOWN).astype(np.int64)


def decide_frame(posterior: NDArray[np.floating], threshold: float = REJECT_THRESHOLD) -> int:
    """:func:`decide` for one frame's posterior (R,)."""
    return int(decide(np.asarray(posterior).reshape(1, -1), threshold)[0])


class FrameScores(NamedTuple):
    """Per-frame figures of a classifier on labelled frames (thesis Tables 5.1-5.2)."""

    accuracy: float  #: fraction of frames whose most probable room is right
    accepted: float  #: fraction of frames not rejected by the threshold
    accuracy_accepted: float  #: accuracy over the accepted frames (NaN when none is)


def score_frames(
    posterior: NDArray[np.floating],
    truth: NDArray[np.integer],
    threshold: float = REJECT_THRESHOLD,
) -> FrameScores:
    """Score a posterior (N, R) against true label indices (N,); -1 marks a room the
    classifier does not know (always wrong). Rejection is :func:`decide`'s."""
    p = np.asarray(posterior)
    correct = p.argmax(axis=1) == np.asarray(truth)
    kept = decide(p, threshold) != UNKNOWN
    accuracy_accepted = float(correct[kept].mean()) if kept.any() else float("nan")
    return FrameScores(float(correct.mean()), float(kept.mean()), accuracy_accepted)


def fit_place_model(
    pixels: NDArray[np.floating],
    labels: Sequence[str],
    dbn_config: DBNConfig,
    softmax_config: SoftmaxConfig | None = None,
    *,
    progress: bool = False,
) -> tuple[PlaceModel, list[list[float]]]:
    """Train the DBN on tiny images (N, 768) and the softmax on their codes.

    The label set is the sorted distinct ``labels``. Returns the model and the RBMs'
    reconstruction error per epoch.
    """
    x = as_pixels(pixels)
    if len(labels) != x.shape[0]:
        raise ValueError(f"{len(labels)} labels for {x.shape[0]} images")
    dbn, errors = train_dbn(x, dbn_config, progress=progress)
    return fit_head(dbn, x, labels, softmax_config), errors


def fit_head(
    dbn: DBN,
    pixels: NDArray[np.floating],
    labels: Sequence[str],
    softmax_config: SoftmaxConfig | None = None,
) -> PlaceModel:
    """Fit the softmax on the codes of labelled tiny images under an already trained DBN.

    The thesis trains the DBN, unsupervised, on images from the whole database (§4.4:
    137,069 COLD tiny images) and the classifier per lab and condition (§5.2.2); this is
    the second step. The label set is the sorted distinct ``labels``.
    """
    softmax_config = softmax_config or SoftmaxConfig()
    x = as_pixels(pixels)
    if len(labels) != x.shape[0]:
        raise ValueError(f"{len(labels)} labels for {x.shape[0]} images")
    label_set = tuple(sorted(set(labels)))
    index = {label: i for i, label in enumerate(label_set)}
    y = np.fromiter((index[label] for label in labels), dtype=np.int64, count=len(labels))
    with torch.no_grad():
        codes = dbn.code(x)
    softmax = fit_softmax(codes, y, len(label_set), softmax_config)
    return PlaceModel(label_set, dbn, softmax, softmax_config)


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


def write_atomically(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    if not path.parent.is_dir():
        raise ModelError(f"{path}: output folder {path.parent} does not exist")
    with atomic_file(path) as stream:
        stream.write(data)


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
    if zca is not None:
        known |= {"normalization.mean", "normalization.matrix"}
    extra = sorted(set(tensors) - known)
    if extra:
        raise ModelError(f"{path}: model file has unexpected tensors {extra}")
    dbn = DBN(dbn_config, Normalizer(dbn_config.normalization, zca), tuple(rbms))
    try:
        return PlaceModel(tuple(labels), dbn, softmax, softmax_config)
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
    except (ValueError, StreamplaceError) as exc:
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
