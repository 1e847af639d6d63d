"""The results log of a replay: one MCAP file, JSON messages aligned to the input's
``log_time``, so that any MCAP tool lines them up with the camera frames.

=====================  ==========================================================
topic                  content (JSON, schema ``streamplace.<Name>``)
=====================  ==========================================================
``/place/posterior``   ``frame``, ``log``, ``log_index``, ``sequence``, ``posterior``
                       (list, model room order; null for a skipped frame)
``/place/decision``    ``frame``, ``decision``, ``accepted``, ``accepted_decision``,
                       ``truth`` (null without a label), ``skipped`` (reason or null)
``/place/belief``      ``frame``, ``belief``, ``decision``: the Bayes filter
``/place/lagged``      ``frame``, ``belief``, ``decision``: the fixed-lag smoother
``/place/smoothed``    ``frame``, ``belief``, ``decision``, ``viterbi`` (with ``--smooth``)
=====================  ==========================================================

Room indices refer to the ``rooms`` of the ``streamplace.results`` metadata record, which
also names the input logs and their SHA-256 (``log_sha256``, from format version 2), the
model file's SHA-256 and the filter settings; -1 is no room.
Each message's MCAP ``sequence`` is the replay frame index. The file is written to a
temporary file and renamed into place when complete; the same replay gives the same bytes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType, Writer
from numpy.typing import NDArray

from streamplace import __version__
from streamplace.atomic import atomic_file, check_output
from streamplace.logs import RESULTS_METADATA
from streamplace.replay.frames import FrameResult, LaggedResult, ReplayInfo, SmoothedResult

#: The results' format version: 2 added the input logs' digests (``log_sha256``).
RESULTS_VERSION = 2
#: The replay's summary figures (JSON, in ``json``), written when the replay finished.
SUMMARY_METADATA = "streamplace.summary"
TOPICS = {
    "/place/posterior": "Posterior",
    "/place/decision": "Decision",
    "/place/belief": "Belief",
    "/place/lagged": "Lagged",
    "/place/smoothed": "Smoothed",
}
_CHUNK_SIZE = 256 * 1024
#: Every message's JSON: compact, keys sorted. Built once (``json.dumps`` with these
#: options builds a new encoder for every call).
_ENCODER = json.JSONEncoder(separators=(",", ":"), sort_keys=True)


#: Each topic's fields and their kinds (the schema each message is written with, and that
#: :func:`message_problem` checks): ``frame``, ``count`` (integers >= 0), ``log`` (an index
#: into the results' logs), ``room`` (an index into its rooms), ``room-or-none`` (or -1),
#: ``truth`` (or -1, or null), ``text``, ``text-or-null``, ``flag`` (true or false),
#: ``probabilities`` (one number in [0, 1] per room) and ``probabilities-or-null``.
FIELDS: dict[str, dict[str, str]] = {
    "/place/posterior": {
        "frame": "frame",
        "log": "log",
        "log_index": "count",
        "sequence": "text",
        "posterior": "probabilities-or-null",
    },
    "/place/decision": {
        "frame": "frame",
        "decision": "room-or-none",
        "accepted": "flag",
        "accepted_decision": "room-or-none",
        "truth": "truth",
        "skipped": "text-or-null",
    },
    "/place/belief": {"frame": "frame", "belief": "probabilities", "decision": "room"},
    "/place/lagged": {"frame": "frame", "belief": "probabilities", "decision": "room"},
    "/place/smoothed": {
        "frame": "frame",
        "belief": "probabilities",
        "decision": "room",
        "viterbi": "room",
    },
}
_JSON_TYPES: dict[str, dict[str, object]] = {
    "frame": {"type": "integer", "minimum": 0},
    "count": {"type": "integer", "minimum": 0},
    "log": {"type": "integer", "minimum": 0},
    "room": {"type": "integer", "minimum": 0},
    "room-or-none": {"type": "integer", "minimum": -1},
    "truth": {"type": ["integer", "null"], "minimum": -1},
    "text": {"type": "string"},
    "text-or-null": {"type": ["string", "null"]},
    "flag": {"type": "boolean"},
    "probabilities": {"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1}},
    "probabilities-or-null": {
        "type": ["array", "null"],
        "items": {"type": "number", "minimum": 0, "maximum": 1},
    },
}


def _schema(topic: str) -> bytes:
    fields = FIELDS[topic]
    return json.dumps(
        {
            "title": f"streamplace.{TOPICS[topic]}",
            "type": "object",
            "properties": {name: _JSON_TYPES[kind] for name, kind in fields.items()},
            "required": list(fields),
        }
    ).encode()


def message_problem(topic: str, doc: object, rooms: int, logs: int) -> str | None:
    """What is wrong with a message ``doc`` of ``topic`` against :data:`FIELDS`, for a
    results log of ``rooms`` rooms and ``logs`` input logs; None when nothing is."""
    if not isinstance(doc, dict):
        return f"not a JSON object ({type(doc).__name__})"
    for name, kind in FIELDS[topic].items():
        if name not in doc:
            return f"no field {name!r}"
        problem = _value_problem(kind, doc[name], rooms, logs)
        if problem is not None:
            return f"field {name!r}: {problem} (got {_shown(doc[name])})"
    return None


def _value_problem(kind: str, value: object, rooms: int, logs: int) -> str | None:
    if kind.endswith("-or-null") and value is None:
        return None
    kind = kind.removesuffix("-or-null")
    if kind == "truth":
        return None if value is None else _value_problem("room-or-none", value, rooms, logs)
    if kind == "text":
        return None if isinstance(value, str) else "not a string"
    if kind == "flag":
        return None if isinstance(value, bool) else "not true or false"
    if kind == "probabilities":
        if not isinstance(value, list) or len(value) != rooms:
            return f"not a list of {rooms} numbers (one per room)"
        ok = all(is_number(v) and 0.0 <= float(v) <= 1.0 for v in value)
        return None if ok else "not numbers in [0, 1]"
    if not isinstance(value, int) or isinstance(value, bool):
        return "not an integer"
    low, high = {
        "frame": (0, None),
        "count": (0, None),
        "log": (0, logs),
        "room": (0, rooms),
        "room-or-none": (-1, rooms),
    }[kind]
    if value < low or (high is not None and value >= high):
        return f"out of range [{low}, {'' if high is None else high - 1}]"
    return None


def is_number(v: object) -> bool:
    """Whether a decoded JSON value is a finite number (not a bool, NaN or infinity)."""
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an int beyond any float (JSON holds 400 digits as readily as 4)
        return False


def _shown(value: object) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _floats(values: NDArray[np.float64]) -> list[float]:
    return [round(v, 9) for v in values.tolist()]


class ResultsWriter:
    """A sink writing the results log. Use as a context manager; the file appears at
    ``path`` only when the replay finished. It states the input logs' digests the replay
    info carries (unknown, "", when it carries none); that no output is an input is the
    replay's guard (:mod:`.outputs`)."""

    #: the replay reads the inputs' digests for it (:func:`~.frames.needs_digests`), whether
    #: it is one of the replay's outputs or a caller's sink
    needs_digests = True

    def __init__(self, path: Path, *, force: bool = False) -> None:
        self.path = Path(path)
        check_output(self.path, force=force)
        self._stack = ExitStack()
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}

    def __enter__(self) -> ResultsWriter:
        stream: IO[bytes] = self._stack.enter_context(atomic_file(self.path))
        self._writer = Writer(stream, chunk_size=_CHUNK_SIZE, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"streamplace {__version__}")
        for topic, name in TOPICS.items():
            schema = self._writer.register_schema(
                name=f"streamplace.{name}", encoding="jsonschema", data=_schema(topic)
            )
            self._channels[topic] = self._writer.register_channel(topic, "json", schema)
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if exc[0] is None and self._writer is not None:
                self._writer.finish()  # type: ignore[no-untyped-call]
        finally:
            self._stack.__exit__(*exc)  # type: ignore[arg-type]

    def _add(self, topic: str, time_ns: int, frame: int, doc: dict[str, object]) -> None:
        assert self._writer is not None, "use ResultsWriter as a context manager"
        data = _ENCODER.encode(doc).encode()
        self._writer.add_message(self._channels[topic], time_ns, data, time_ns, frame)

    # ---------------------------------------------------------------- the Sink protocol

    def start(self, info: ReplayInfo) -> None:
        assert self._writer is not None, "use ResultsWriter as a context manager"
        self._writer.add_metadata(
            RESULTS_METADATA,
            {
                "format": "streamplace-results",
                "format_version": str(RESULTS_VERSION),
                "logs": json.dumps(list(info.logs)),
                "log_sha256": json.dumps(list(info.log_sha256) or [""] * len(info.logs)),
                "rooms": json.dumps(list(info.rooms)),
                "model_sha256": info.model_sha256,
                "settings": json.dumps(info.settings, sort_keys=True),
            },
        )

    def frame(self, r: FrameResult) -> None:
        post = None if r.posterior is None else _floats(r.posterior)
        self._add(
            "/place/posterior",
            r.log_time_ns,
            r.frame,
            {
                "frame": r.frame,
                "log": r.log,
                "log_index": r.log_index,
                "sequence": r.sequence,
                "posterior": post,
            },
        )
        self._add(
            "/place/decision",
            r.log_time_ns,
            r.frame,
            {
                "frame": r.frame,
                "decision": r.decision,
                "accepted": r.accepted,
                "accepted_decision": r.accepted_decision,
                "truth": r.truth,
                "skipped": r.skipped,
            },
        )
        self._add(
            "/place/belief",
            r.log_time_ns,
            r.frame,
            {"frame": r.frame, "belief": _floats(r.belief), "decision": r.filtered},
        )

    def lagged(self, r: LaggedResult) -> None:
        self._add(
            "/place/lagged",
            r.log_time_ns,
            r.frame,
            {"frame": r.frame, "belief": _floats(r.belief), "decision": r.decision},
        )

    def smoothed(self, r: SmoothedResult) -> None:
        rows: Iterator[tuple[Any, ...]] = zip(
            r.indices.tolist(),
            r.log_times_ns.tolist(),
            r.beliefs,
            r.decisions.tolist(),
            r.viterbi.tolist(),
            strict=True,
        )
        for frame, time_ns, belief, decision, path in rows:
            self._add(
                "/place/smoothed",
                time_ns,
                frame,
                {"frame": frame, "belief": _floats(belief), "decision": decision, "viterbi": path},
            )

    def finish(self, summary: dict[str, object]) -> None:
        assert self._writer is not None
        self._writer.add_metadata(SUMMARY_METADATA, {"json": json.dumps(summary, sort_keys=True)})
