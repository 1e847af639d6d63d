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
- the room names: the record's ``rooms`` (the model's label set, in posterior order) are
  what every room index of the messages means. They are refused when the summary names
  other rooms (:func:`read_results_info`), and, frame by frame as :mod:`.view` reads the
  logs, when a frame's truth index names another room than its label in the log
  (:func:`truth_problem`): every track, bar and colour would be drawn under wrong names.
- :func:`check_answers`: what the settings say was replayed for every frame, the fixed-lag
  answers (``lag``) and the offline smoothing (``smooth``), is in the messages. None of
  them is a warning (their tracks stay empty; the rest is drawn right); some but not all
  is refused (a state track holds its last state over a missing frame, so it would show
  answers the replay never gave).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader

from streamplace.atomic import input_sha256
from streamplace.errors import RecordingError
from streamplace.logs import RESULTS_METADATA, read_metadata
from streamplace.replay.frames import UNKNOWN, ReplayInfo
from streamplace.replay.inputs import check_version
from streamplace.replay.results import (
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
    summary_rooms = summary.get("rooms", rooms)
    if summary_rooms != rooms:
        raise RecordingError(
            f"{path}: its {RESULTS_METADATA} metadata names the rooms {rooms}, its "
            f"{SUMMARY_METADATA} {_shown(summary_rooms)}; the room indices of its messages "
            "cannot be named"
        )
    info = ReplayInfo(
        logs=tuple(logs),
        rooms=tuple(rooms),
        model_sha256=str(doc.get("model_sha256", "")),
        settings=dict(settings),
        frames=None,
        log_sha256=tuple(digests),
    )
    return ResultsLog(Path(path), info, summary)


def _finite(value: float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer too large for a float
        return False


def _shown(value: object) -> str:
    text = json.dumps(value)
    return text if len(text) <= 80 else text[:77] + "..."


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
                try:
                    problem = message_problem(topic, doc, rooms, logs)
                except OverflowError:  # an integer of hundreds of digits where a number goes
                    problem = "a number in the message is too large for a float"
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
            actual = input_sha256(log)
        except OSError as exc:
            raise RecordingError(f"{log}: cannot read it ({exc.strerror or exc})") from None
        if actual != expected:
            raise RecordingError(
                f"{results.path}: {log} is not the log it was replayed from ({named}): "
                f"its SHA-256 is {actual[:16]}..., the results name {expected[:16]}..."
            )


def truth_problem(rooms: tuple[str, ...], truth: int | None, label: str | None) -> str | None:
    """What is wrong with a frame whose results give the true room index ``truth`` and
    whose log labels it ``label`` (its room), under the results' ``rooms``; None when they
    agree (the replay gives a room's index, or -1 for a room the model does not know)."""
    if truth is None or label is None:
        return None
    expected = rooms.index(label) if label in rooms else UNKNOWN
    if truth == expected:
        return None
    if 0 <= truth < len(rooms):
        said = f"room {truth}, which the rooms name {rooms[truth]!r}"
    else:
        said = f"{truth}, a room the model does not know"
    return f"is labelled {label!r} in its log, but its /place/decision truth is {said}"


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


def check_answers(results: ResultsLog, messages: Messages, warn: Callable[[str], None]) -> None:
    """The answers the settings say the replay gave every frame, there: the fixed-lag
    smoother's (``lag``, always) and, with ``smooth``, the forward-backward and Viterbi.
    None of a stream is ``warn``-ed (its tracks stay empty); a stream with some frames but
    not all is refused."""
    path, settings = results.path, results.info.settings
    frames = sorted(messages.per_frame)
    expected: list[tuple[str, list[dict[str, Any]], str, str]] = []
    lag = settings.get("lag")
    if isinstance(lag, float | int) and not isinstance(lag, bool) and _finite(lag):
        said = f"lag {lag:g} s: the fixed-lag smoother answered every frame"
        expected.append(("/place/lagged", messages.lagged, said, "the lagged track is"))
    if settings.get("smooth") is True:
        said = "smooth: every drive was smoothed (forward-backward, Viterbi)"
        expected.append(
            ("/place/smoothed", messages.smoothed, said, "the smoothed and Viterbi tracks are")
        )
    for topic, docs, said, tracks in expected:
        answered = {int(doc["frame"]) for doc in docs}
        if not answered:
            warn(f"{path}: its settings say {said}, but it holds no {topic}; {tracks} empty")
            continue
        missing = [frame for frame in frames if frame not in answered]
        if missing:
            raise RecordingError(
                f"{path}: {topic} frame {missing[0]}: no answer for the frame ({len(missing)} "
                f"of its {len(frames)} frames have none), though its settings say {said}"
            )
