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

import json
import struct
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from safetensors import SafetensorError, safe_open

from streamplace.atomic import atomic_file
from streamplace.dbn import DBN, DBNConfig, Normalizer, as_pixels, train_dbn
from streamplace.errors import ModelError, StreamplaceError
from streamplace.features import ZCA
from streamplace.rbm import RBM
from streamplace.softmax import Softmax, SoftmaxConfig, fit_softmax

FORMAT_NAME = "streamplace-model"
FORMAT_VERSION = 1
#: The thesis's rejection threshold on the largest posterior (§5.5).
REJECT_THRESHOLD = 0.55
#: The decision for a rejected frame.
UNKNOWN = -1

_RBM_SHAPES = {"weights": ("V", "H"), "visible_bias": ("V",), "hidden_bias": ("H",)}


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
            codes = self.dbn.code(as_pixels(tiny_images))
            return self.softmax.posterior(codes).numpy()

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
        is of a newer format, lacks a tensor, has a wrong shape, or (given
        ``expected_labels``) was trained on another label set."""
        path = Path(path)
        metadata, tensors = _read_safetensors(path)
        try:
            model = _build(path, metadata, tensors)
        except ModelError:
            raise
        except StreamplaceError as exc:  # e.g. a setting the RBM or ZCA refuses
            raise ModelError(f"{path}: model file does not hold a valid model ({exc})") from None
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
            tensors = {name: np.asarray(f.get_tensor(name)) for name in f.keys()}  # noqa: SIM118
    except SafetensorError as exc:
        raise ModelError(f"{path}: not a streamplace model file (not safetensors: {exc})") from None
    except OSError as exc:
        raise ModelError(f"{path}: cannot read model file: {exc.strerror}") from None
    for name, tensor in tensors.items():
        if tensor.dtype != np.float32:
            raise ModelError(f"{path}: tensor {name!r} is {tensor.dtype}, expected float32")
    return dict(metadata), tensors


def _check_version(path: Path, text: str | None) -> None:
    try:
        version = int(text) if text is not None else None
    except ValueError:
        version = None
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
    try:
        config = json.loads(metadata["config"])
        labels = json.loads(metadata["labels"])
        dbn_config = DBNConfig.from_json(config["dbn"])
        softmax_config = SoftmaxConfig(**config["softmax"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(
            f"{path}: model metadata is malformed ({type(exc).__name__}: {exc})"
        ) from None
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
        return tensor

    pixels = dbn_config.rbm_configs()[0].n_visible
    zca: ZCA | None = None
    if dbn_config.normalization == "zca":
        mean = take("normalization.mean", (pixels,))
        matrix = take("normalization.matrix", (pixels, pixels))
        try:
            zca = ZCA(mean=mean, matrix=matrix, epsilon=dbn_config.zca_epsilon)
        except ModelError as exc:
            raise ModelError(f"{path}: normalization: {exc}") from None
    rbms: list[RBM] = []
    for i, rbm_config in enumerate(dbn_config.rbm_configs()):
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
