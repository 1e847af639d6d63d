"""What ``view`` reads from a results log, checked before anything is drawn.

- :func:`read_results_info`: the ``streamplace.results`` record (input logs, their SHA-256
  from results format version 2, rooms, model digest, settings) and the summary figures;
  a record of a newer results format, or one whose fields have the wrong types, is refused.
- :func:`read_messages`: every message, each checked against its topic's schema
  (:data:`streamplace.replay.results.FIELDS`); the first malformed one is refused in one
  line naming the results log, the topic and the frame (the message's MCAP ``sequence``,
  which the replay writes as the frame index).
- :func:`check_logs_match`: the logs drawn over are the ones the results were made from
  (their SHA-256 against the record's; a version-1 results log states none, and only the
  frame count and frame numbers are checked, by :mod:`.view`).
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader

from streamplace.atomic import file_sha256
from streamplace.errors import RecordingError
from streamplace.logs import read_metadata
from streamplace.replay.frames import ReplayInfo
from streamplace.replay.inputs import check_version
from streamplace.replay.results import (
    RESULTS_METADATA,
    RESULTS_VERSION,
    SUMMARY_METADATA,
    TOPICS,
    message_problem,
)

_HEX = frozenset("0123456789abcdef")


@dataclass(frozen=True)
class ResultsLog:
    """What a results log says about its replay."""

    path: Path
    info: ReplayInfo
    summary: dict[str, object]


def is_results(path: Path) -> bool:
    """Whether ``path`` is a results log (it has the ``streamplace.results`` record)."""
    return any(name == RESULTS_METADATA for name, _ in read_metadata(path))


def read_results_info(path: Path) -> ResultsLog:
    """The results record and summary of the results log at ``path``, checked."""
    meta = dict(read_metadata(path))
    doc = meta.get(RESULTS_METADATA)
    if doc is None:
        raise RecordingError(f"{path}: not a results log (no {RESULTS_METADATA} metadata)")
    check_version(path, doc.get("format_version"), "results", RESULTS_VERSION)

    def damaged(what: str) -> RecordingError:
        return RecordingError(f"{path}: damaged {RESULTS_METADATA} metadata ({what})")

    def field(name: str, default: str | None = None) -> Any:
        text = doc.get(name, default)
        if text is None:
            raise damaged(f"no {name!r}")
        try:
            return json.loads(text)
        except ValueError:
            raise damaged(f"{name!r} is not JSON") from None

    logs, rooms, settings = field("logs"), field("rooms"), field("settings")
    digests = field("log_sha256", "[]")
    if not _strings(logs) or not logs:
        raise damaged("'logs' is not a list of file names")
    if not _strings(rooms) or not rooms or len(set(rooms)) != len(rooms):
        raise damaged("'rooms' is not a list of distinct room names")
    if not isinstance(settings, dict):
        raise damaged("'settings' is not a JSON object")
    if not _strings(digests) or (digests and len(digests) != len(logs)):
        raise damaged(f"'log_sha256' is not one digest per log ({len(logs)})")
    if not all(d == "" or (len(d) == 64 and set(d) <= _HEX) for d in digests):
        raise damaged("'log_sha256' holds a value that is not a SHA-256")
    try:
        summary = json.loads(meta.get(SUMMARY_METADATA, {}).get("json", "{}"))
    except ValueError:
        summary = None
    if not isinstance(summary, dict):
        raise RecordingError(f"{path}: damaged {SUMMARY_METADATA} metadata (not a JSON object)")
    info = ReplayInfo(
        logs=tuple(logs),
        rooms=tuple(rooms),
        model_sha256=str(doc.get("model_sha256", "")),
        settings=dict(settings),
        frames=None,
        log_sha256=tuple(digests),
    )
    return ResultsLog(Path(path), info, summary)


def _strings(value: object) -> bool:
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


def read_messages(results: ResultsLog) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """Every message of the results log as (topic, frame, JSON object), each checked
    against its topic's schema; the frame is the message's, which its ``frame`` field must
    repeat."""
    path = results.path
    rooms, logs = len(results.info.rooms), len(results.info.logs)
    with path.open("rb") as f:
        try:
            reader = make_reader(f)
            for _, channel, message in reader.iter_messages(topics=list(TOPICS)):
                topic, frame = channel.topic, message.sequence
                where = f"{path}: {topic} frame {frame}"
                try:
                    doc = json.loads(message.data)
                except (ValueError, UnicodeDecodeError):
                    raise RecordingError(f"{where}: the message is not JSON") from None
                problem = message_problem(topic, doc, rooms, logs)
                if problem is None and doc["frame"] != frame:
                    problem = f"field 'frame' is {doc['frame']}, not the message's frame"
                if problem is not None:
                    raise RecordingError(f"{where}: {problem}")
                yield topic, frame, doc
        except (McapError, ValueError, OSError, KeyError, AssertionError) as exc:
            raise RecordingError(
                f"{path}: cannot read the results ({type(exc).__name__}: {exc})"
            ) from None


def check_logs_match(results: ResultsLog, logs: Sequence[Path]) -> None:
    """Refuse a log whose bytes are not those of the log the results were replayed from."""
    for named, log, expected in zip(results.info.logs, logs, results.info.log_sha256, strict=False):
        if not expected:
            continue
        try:
            actual = file_sha256(log)
        except OSError as exc:
            raise RecordingError(f"{log}: cannot read it ({exc.strerror or exc})") from None
        if actual != expected:
            raise RecordingError(
                f"{results.path}: {log} is not the log it was replayed from ({named}): "
                f"its SHA-256 is {actual[:16]}..., the results name {expected[:16]}..."
            )


_PER_FRAME = ("/place/posterior", "/place/decision", "/place/belief")


@dataclass(frozen=True)
class Messages:
    """A results log's messages by frame, checked to fit together."""

    per_frame: dict[int, dict[str, dict[str, Any]]]  #: frame -> topic -> message
    lagged: list[dict[str, Any]]  #: in frame order
    smoothed: list[dict[str, Any]]  #: in frame order
    wanted: dict[tuple[int, int], int]  #: (log, frame index in the log) -> frame


def collect(results: ResultsLog) -> Messages:
    """Every message of ``results`` (:func:`read_messages`), refusing a frame that lacks a
    per-frame topic or has one twice, a lagged or smoothed answer for a frame the log does
    not hold, and two frames that name the same frame of an input log."""
    path = results.path
    per_frame: dict[int, dict[str, dict[str, Any]]] = {}
    later: dict[str, dict[int, dict[str, Any]]] = {"/place/lagged": {}, "/place/smoothed": {}}
    for topic, frame, doc in read_messages(results):
        if topic in later:
            twice = frame in later[topic]
            later[topic][frame] = doc
        else:
            docs = per_frame.setdefault(frame, {})
            twice = topic in docs
            docs[topic] = doc
        if twice:
            raise RecordingError(f"{path}: {topic} frame {frame}: the frame's message is twice")
    if not per_frame:
        raise RecordingError(f"{path}: the results log has no frames")
    wanted: dict[tuple[int, int], int] = {}
    for frame, found in sorted(per_frame.items()):
        for topic in _PER_FRAME:
            if topic not in found:
                raise RecordingError(f"{path}: {topic} frame {frame}: no message for the frame")
        key = (found["/place/posterior"]["log"], found["/place/posterior"]["log_index"])
        if key in wanted:
            raise RecordingError(
                f"{path}: /place/posterior frame {frame}: log {key[0]} frame {key[1]} is "
                f"already frame {wanted[key]}"
            )
        wanted[key] = frame
    for topic, answers in later.items():
        for frame in answers:
            if frame not in per_frame:
                raise RecordingError(f"{path}: {topic} frame {frame}: no such frame replayed")
    return Messages(
        per_frame,
        [later["/place/lagged"][i] for i in sorted(later["/place/lagged"])],
        [later["/place/smoothed"][i] for i in sorted(later["/place/smoothed"])],
        wanted,
    )
