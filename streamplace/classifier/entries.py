"""The model file's JSON entries, each checked before any model is built from it.

- :func:`json_entry`: a metadata entry's JSON value;
- :func:`config_entry`: ``config`` as the DBN, softmax and per-layer RBM configs;
- :func:`calibration_entry`: ``calibration`` (format version 2 on) with its two tensors, as
  the Bayes filter's :class:`~streamplace.classifier.model.Calibration`;
- :func:`training_entry`: ``training`` (format version 4 on), as
  :class:`~streamplace.classifier.model.TrainingInfo`;
- the typed check below them: a JSON object against a frozen dataclass's fields. Each
  field's annotation gives the JSON type its value must have (int: a JSON integer, float: a
  finite JSON number, bool: true/false, a Literal: one of its strings, tuple[X, ...]: a list
  of X), and every field must be present with no others. Ranges are the dataclasses' own
  (their ``__post_init__``), so a bad setting is refused before any tensor is looked at.

Every failure is a :class:`~streamplace.errors.ModelError` naming the file and the entry.
The layout and versions of the file are :mod:`streamplace.classifier.modelfile`'s.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal, TypeVar

import numpy as np
from numpy.typing import NDArray

from streamplace.classifier.configs import (
    AugmentConfig,
    DBNConfig,
    FineTuneConfig,
    RBMConfig,
    SoftmaxConfig,
)
from streamplace.classifier.model import Calibration, ObservationFit, TrainingInfo
from streamplace.errors import ConfigError, ModelError

_T = TypeVar("_T")

#: The calibration settings added after format version 2, with the version that added each.
_CALIBRATION_SINCE = {"prior_exponent": 3, "observation": 4, "rejected_temperature_factor": 5}


def json_entry(path: Path, metadata: Mapping[str, str], key: str) -> object:
    """The JSON value of metadata entry ``key``, which must be present and parse."""
    if key not in metadata:
        raise ModelError(f"{path}: model metadata is malformed (no {key!r} entry)")
    try:
        return json.loads(metadata[key])
    except (ValueError, RecursionError) as exc:
        raise ModelError(
            f"{path}: model metadata is malformed ({key} is not JSON: {type(exc).__name__}: {exc})"
        ) from None


def config_entry(path: Path, doc: object) -> tuple[DBNConfig, SoftmaxConfig, list[RBMConfig]]:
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


def calibration_entry(
    path: Path,
    metadata: Mapping[str, str],
    take: Callable[[str, tuple[int, ...]], NDArray[np.float32]],
    rooms: int,
    version: int,
) -> Calibration:
    """The ``calibration`` entry of a file of format ``version`` with its two tensors
    (``take`` checks each one's shape and values), normalized to distributions."""
    if version < 2:
        raise ModelError(f"{path}: model format version {version} has no calibration entry")
    doc = json_entry(path, metadata, "calibration")
    if not isinstance(doc, dict):
        raise ModelError(f"{path}: model calibration is {_kind(doc)}, expected a JSON object")
    exponent = ["prior_exponent"] if version >= 3 else []  # version 2: 1, as calibrated
    observation = ["observation"] if version >= 4 else []  # before 4: the plain HMM
    rejected = ["rejected_temperature_factor"] if version >= 5 else []  # before 5: none
    names = [
        "held_out",
        "step_metres",
        "step_seconds",
        "temperature",
        *exponent,
        *observation,
        *rejected,
    ]
    later = sorted(k for k, since in _CALIBRATION_SINCE.items() if k in doc and since > version)
    if later:  # a later version's setting: the file's own version is the cause
        raise ModelError(
            f"{path}: model calibration has unknown settings {later} for its format "
            f"version {version} (added in a later version)"
        )
    missing = [name for name in names if name not in doc]
    if missing:
        raise ModelError(
            f"{path}: model calibration has missing settings {missing} "
            f"(format version {version} files have them)"
        )
    _check_keys(path, "calibration", doc, names)
    values = {k: _as_float(doc[k]) for k in ("temperature", "step_seconds", *exponent)}
    metres = doc["step_metres"]
    held = doc["held_out"]
    factor = doc.get("rejected_temperature_factor")
    if (
        None in values.values()
        or (metres is not None and _as_float(metres) is None)
        or (factor is not None and _as_float(factor) is None)
    ):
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
            rejected_temperature_factor=None if factor is None else float(factor),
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


def training_entry(path: Path, metadata: Mapping[str, str], version: int) -> TrainingInfo:
    """The ``training`` entry (format version 4 on) of a file of format ``version``."""
    if version < 4:
        raise ModelError(f"{path}: model format version {version} has no training entry")
    doc = json_entry(path, metadata, "training")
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


# ------------------------------------------------------------- typed check of settings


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
