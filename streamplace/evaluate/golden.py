"""The golden file's schema, checked before a golden is compared with a replay.

:func:`golden_problem` says what is wrong with a golden document (None: nothing): every
field :mod:`.check` writes must be there with its type (but ``clip_sha256``, which goldens
made by earlier versions lack: when there, it is a SHA-256 in hex); numbers are finite;
posteriors are one number in [0, 1] per room of ``rooms``, which are distinct names;
decisions name one of those rooms or none (""); frames are numbered 0, 1, ... in order;
replay settings that :class:`~streamplace.replay.ReplayConfig` knows have its types;
figures are fractions in [0, 1] (or null). That the golden is for this clip (its bytes,
name and frame times) and holds its labels and this model's rooms is checked by
:mod:`.check`, which knows the clip and the model.
"""

from __future__ import annotations

import re
from dataclasses import fields
from typing import Any

from streamplace.replay.config import TRANSITIONS
from streamplace.replay.results import is_number
from streamplace.replay.summary import STREAMS
from streamplace.temporal.localization import LocalizationConfig

#: The decision streams a golden pins (viterbi is not: it may tie).
PINNED = ("per_frame", "accepted", "filtered", "lagged", "smoothed")

_SHA256 = re.compile(r"[0-9a-f]{64}")
_NUMBER = "number"
_SETTINGS: dict[str, tuple[str, ...]] = {
    "threshold": (_NUMBER,),
    "transitions": TRANSITIONS,
    "stay": (_NUMBER,),
    "temperature": (_NUMBER, "null"),
    "prior_exponent": (_NUMBER, "null"),
    "relax_seconds": (_NUMBER,),
    "odometry": ("bool",),
    "lag": (_NUMBER,),
    "smooth": ("bool",),
    "image_topic": ("str",),
    "batch": ("int",),
    "rate": (_NUMBER, "null"),
}
_WORDS = {
    _NUMBER: "a number",
    "null": "null",
    "bool": "true or false",
    "str": "a string",
    "int": "an integer",
}


def _fraction(value: object) -> bool:
    return is_number(value) and 0.0 <= float(value) <= 1.0  # type: ignore[arg-type]


def _kind_ok(value: object, kinds: tuple[str, ...]) -> bool:
    for kind in kinds:
        if kind == _NUMBER and is_number(value):
            return True
        if kind == "null" and value is None:
            return True
        if kind == "bool" and isinstance(value, bool):
            return True
        if kind == "str" and isinstance(value, str):
            return True
        if kind == "int" and isinstance(value, int) and not isinstance(value, bool):
            return True
        if kind not in (_NUMBER, "null", "bool", "str", "int") and value == kind:
            return True
    return False


def golden_problem(doc: dict[str, Any]) -> str | None:
    """What is wrong with the golden ``doc`` (see the module docstring); None: nothing."""
    for name, kind in (("clip", str), ("model_sha256", str), ("rooms", list)):
        if not isinstance(doc.get(name), kind):
            return f"{name!r} is missing or not a {'list' if kind is list else 'string'}"
    if "clip_sha256" in doc and not (
        isinstance(doc["clip_sha256"], str) and _SHA256.fullmatch(doc["clip_sha256"])
    ):
        return f"'clip_sha256' is {doc['clip_sha256']!r}, not a SHA-256 (64 hex digits)"
    rooms = doc["rooms"]
    if (
        not rooms
        or not all(isinstance(r, str) and r for r in rooms)
        or len(set(rooms)) != len(rooms)
    ):
        return "'rooms' is not a list of distinct room names"
    return (
        _settings_problem(doc.get("settings"))
        or _figures_problem(doc.get("figures"))
        or (_frames_problem(doc.get("frames"), rooms))
    )


def _settings_problem(settings: object) -> str | None:
    if not isinstance(settings, dict):
        return "'settings' is missing or not an object"
    if "observation" in settings:  # a model object, stored by name (observation_model)
        return "setting 'observation' is not one a golden stores (observation_model is)"
    localization = settings.get("localization")
    if localization is not None:
        known = {f.name for f in fields(LocalizationConfig)}
        if not isinstance(localization, dict):
            return f"setting 'localization' is {localization!r}, not null or an object"
        extra = sorted(set(localization) - known)
        if extra:
            return f"setting 'localization' has unknown fields {extra}"
        for key, value in localization.items():
            if not is_number(value):
                return f"setting 'localization' field {key!r} is {value!r}, not a number"
    for key, kinds in _SETTINGS.items():
        if key in settings and not _kind_ok(settings[key], kinds):
            wanted = " or ".join(_WORDS.get(kind, repr(kind)) for kind in kinds)
            return f"setting {key!r} is {settings[key]!r}, not {wanted}"
    return None


def _figures_problem(figures: object) -> str | None:
    if not isinstance(figures, dict):
        return "'figures' is missing or not an object"
    accuracy = figures.get("accuracy")
    if not isinstance(accuracy, dict):
        return "'figures.accuracy' is missing or not an object"
    for stream in STREAMS:
        value = accuracy.get(stream)
        if value is not None and not _fraction(value):
            return f"'figures.accuracy.{stream}' is {value!r}, not a fraction in [0, 1]"
    acceptance = figures.get("acceptance")
    if acceptance is not None and not _fraction(acceptance):
        return f"'figures.acceptance' is {acceptance!r}, not a fraction in [0, 1]"
    return None


def _frames_problem(frames: object, rooms: list[str]) -> str | None:
    if not isinstance(frames, list):
        return "'frames' is missing or not a list"
    names = {*rooms, ""}
    for i, row in enumerate(frames):
        where = f"frame {i}"
        if not isinstance(row, dict):
            return f"{where} is not an object"
        if row.get("frame") != i or isinstance(row.get("frame"), bool):
            return f"{where} is numbered {row.get('frame')!r}"
        if not isinstance(row.get("time_ns"), int) or isinstance(row["time_ns"], bool):
            return f"{where}: 'time_ns' is {row.get('time_ns')!r}, not an integer"
        if not isinstance(row.get("truth"), str):
            return f"{where}: 'truth' is {row.get('truth')!r}, not a room name"
        post = row.get("posterior", 0)
        if post is not None and (
            not isinstance(post, list)
            or len(post) != len(rooms)
            or not all(_fraction(p) for p in post)
        ):
            return f"{where}: 'posterior' is not one number in [0, 1] per room ({len(rooms)})"
        for stream in PINNED:
            value = row.get(stream)
            if not (isinstance(value, str) and value in names):
                return f"{where}: {stream!r} is {row.get(stream)!r}, not one of the rooms {rooms}"
    return None
