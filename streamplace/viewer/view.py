"""``view``: the Rerun recording of a replay rebuilt from its results log and its input
logs, without running the model again.

The results log (:mod:`streamplace.replay.results`) holds every frame's posterior,
decisions and beliefs, and names its input logs; the input logs hold the JPEGs, poses and
labels. :func:`view` joins them on (log, frame index in the log) and feeds a
:class:`~streamplace.viewer.recording.RerunSink` the same results a replay would, so the
recording holds the same data as ``replay --rrd`` (the tiny image is recomputed from the
JPEG exactly as the replay computes it).

What it refuses and what it says (:mod:`.reading`): results whose room names the summary or
a frame contradicts (a labelled frame whose truth index names another room than its label
in the log: refused as the frame is read, before it is drawn); a fixed-lag or smoothed
stream that the settings say was replayed and that the messages hold for some frames only
(refused before any frame), or for none (a warning: its tracks stay empty); a damaged floor
plan in a log (a warning; the map is drawn without it).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from streamplace.classifier.features import tiny_image
from streamplace.errors import (
    DatasetError,
    RecordingError,
    StreamplaceError,
    StreamplaceWarning,
    UsageError,
)
from streamplace.logs import IMAGE_TOPIC, LogFrame
from streamplace.replay.frames import (
    FrameAnswers,
    FrameResult,
    LaggedResult,
    SmoothedResult,
    frame_result,
)
from streamplace.replay.source import LogStatus, RecordingInput, ReplayInput, open_input
from streamplace.viewer.outputs import RerunOutputs
from streamplace.viewer.reading import (
    Messages,
    ResultsLog,
    check_answers,
    check_logs_match,
    collect,
    is_results,
    read_results_info,
    truth_problem,
)
from streamplace.viewer.recording import RerunSink

if TYPE_CHECKING:
    from streamplace.bags.importer import ImportConfig


@dataclass(frozen=True)
class ViewReport:
    frames: int
    logs: tuple[Path, ...]


def _find_log(results: Path, named: str) -> Path:
    """An input log named by the results: as written, else beside the results log."""
    candidates = [Path(named), results.parent / named, results.parent / Path(named).name]
    for candidate in candidates:
        if candidate.is_file() or candidate.is_dir():  # a log, or a recording
            return candidate
    raise UsageError(
        f"{results}: its input log {named} is not found (also not beside it); "
        "give the log before the results: streamplace view LOG.mcap RESULTS.mcap"
    )


def split_inputs(inputs: Sequence[Path]) -> tuple[Path, list[Path]]:
    """The results log among ``inputs`` and the logs given with it."""
    results = [p for p in inputs if is_results(Path(p))]
    if len(results) != 1:
        raise UsageError(
            "give one results log (from replay -o), optionally after its input logs; "
            f"found {len(results)} results logs among {[str(p) for p in inputs]}"
        )
    logs = [Path(p) for p in inputs if Path(p) != results[0]]
    return Path(results[0]), logs


def view(
    inputs: Sequence[Path],
    outputs: RerunOutputs,
    *,
    on_frame: Callable[[FrameResult], None] | None = None,
    on_warning: Callable[[str], None] | None = None,
) -> ViewReport:
    """Build the Rerun recording of the replay in the results log among ``inputs``.

    ``on_warning`` hears, once each, what is drawn but incomplete (a stream the settings
    say was replayed and the results do not hold, a damaged floor plan); without it, each
    is a :class:`~streamplace.errors.StreamplaceWarning`.
    """
    warn = _once(on_warning)
    results_path, given = split_inputs(inputs)
    results = read_results_info(results_path)
    logs = _input_logs(results_path, results.info.logs, given)
    # cheapest first: the outputs, each log's metadata, then the logs' digests, then every
    # message of the results
    sink = RerunSink(
        replace(outputs, inputs=(*outputs.inputs, results_path, *map(Path, logs))),
        on_warning=warn,
    )
    sources = _open_inputs(results_path, results.info.settings, logs)
    check_logs_match(results, logs)
    messages = collect(results)
    check_answers(results, messages, warn)
    per_frame = messages.per_frame
    times: dict[int, int] = {}
    drives: dict[int, tuple[int, str]] = {}
    count = 0
    with sink:
        # the logs' metadata as opened here (their floor plans): no log is read again
        sink.start(replace(results.info, metadata=tuple(s.metadata for s in sources)))
        for result, drive in _replayed_frames(results_path, results, messages, logs, sources):
            times[result.frame] = result.log_time_ns
            drives[result.frame] = drive
            sink.frame(result)
            count += 1
            if on_frame is not None:
                on_frame(result)
        if count != len(per_frame):
            raise RecordingError(
                f"{results_path}: {len(per_frame) - count} of its frames are not in the logs "
                f"{[str(p) for p in logs]}; are these the logs it was replayed from?"
            )
        for doc in messages.lagged:
            i = int(doc["frame"])
            sink.lagged(LaggedResult(i, times[i], np.array(doc["belief"]), int(doc["decision"])))
        for smoothed in _smoothed(messages.smoothed, times, drives):
            sink.smoothed(smoothed)
        sink.finish(results.summary)
    return ViewReport(count, tuple(Path(p) for p in logs))


def _once(on_warning: Callable[[str], None] | None) -> Callable[[str], None]:
    """A warning's teller that tells each text once: to ``on_warning``, or as a
    :class:`~streamplace.errors.StreamplaceWarning`."""
    said: set[str] = set()

    def warn(text: str) -> None:
        if text in said:
            return
        said.add(text)
        if on_warning is not None:
            on_warning(text)
        else:
            warnings.warn(StreamplaceWarning(text), stacklevel=3)

    return warn


def _input_logs(results: Path, named: Sequence[str], given: list[Path]) -> list[Path]:
    """The input logs of the replay: those given, one per log the results name, else the
    named ones where they are (:func:`_find_log`)."""
    if given and len(given) != len(named):
        raise UsageError(
            f"{results}: the replay read {len(named)} logs ({', '.join(named)}); got {len(given)}"
        )
    return given or [_find_log(results, n) for n in named]


def _open_inputs(
    results: Path, settings: dict[str, object], logs: Sequence[Path]
) -> list[ReplayInput]:
    """Each input log opened as the replay read it (a recording as its settings state);
    an input of another kind than the one replayed (a log for a recording, or the other
    way) is refused. A results log, or a newer log format, is refused as it is opened."""
    recorded = _recordings(results, settings, len(logs))
    sources = [open_input(Path(log), config) for log, config in zip(logs, recorded, strict=True)]
    for log, source, config in zip(logs, sources, recorded, strict=True):
        if isinstance(source, RecordingInput) != (config is not None):
            what = "a recording" if config is not None else "a streamplace log"
            raise RecordingError(f"{results}: {log} is not what was replayed ({what})")
    return sources


def _replayed_frames(
    results_path: Path,
    results: ResultsLog,
    messages: Messages,
    logs: Sequence[Path],
    sources: Sequence[ReplayInput],
) -> Iterator[tuple[FrameResult, tuple[int, str]]]:
    """Each frame the results hold, log by log in the logs' order, as the replay gave it
    (its input frame joined with its messages), with its drive (log number, sequence); a
    frame whose truth contradicts the results' rooms is refused."""
    per_frame, wanted = messages.per_frame, messages.wanted
    rooms = results.info.rooms
    image_topic = str(results.info.settings.get("image_topic", IMAGE_TOPIC))
    last: dict[tuple[int, str], int] = {}
    key: tuple[int, str] | None = None
    for log_number, log in enumerate(logs):
        status = LogStatus(Path(log))
        for frame in sources[log_number].frames(image_topic, status):
            index = wanted.get((log_number, frame.index))
            if index is None:
                continue
            here = (log_number, frame.sequence)
            new_drive = here != key
            key = here
            gap = 0.0 if new_drive else (frame.log_time_ns - last[here]) / 1e9
            last[here] = frame.log_time_ns
            result = _frame_result(index, log_number, frame, per_frame[index], new_drive, gap)
            problem = truth_problem(rooms, result.truth, result.truth_label)
            if problem is not None:
                raise RecordingError(
                    f"{results_path}: its rooms {list(rooms)} contradict its messages: "
                    f"frame {index} ({log} frame {frame.index}) {problem}"
                )
            yield result, here


def _recordings(results: Path, settings: dict[str, object], logs: int) -> list[ImportConfig | None]:
    """How the replay read each of its ``logs`` inputs that was a recording (None: a
    log), as its results' settings state it (:class:`ImportConfig`'s fields)."""
    from streamplace.bags.importer import ImportConfig

    stated = settings.get("recordings")
    if stated is None:
        return [None] * logs
    if not isinstance(stated, list) or len(stated) != logs:
        raise RecordingError(f"{results}: its settings' recordings are not one per input")
    out: list[ImportConfig | None] = []
    for doc in stated:
        if doc is None:
            out.append(None)
            continue
        try:
            assert isinstance(doc, dict)
            labels = doc.get("labels")
            out.append(ImportConfig(**{**doc, "labels": None if labels is None else Path(labels)}))
        except (AssertionError, TypeError, StreamplaceError) as exc:
            raise RecordingError(
                f"{results}: its settings' recordings hold {doc!r}, not how a recording was "
                f"read ({exc})"
            ) from None
    return out


def _frame_result(
    index: int,
    log_number: int,
    frame: LogFrame,
    docs: dict[str, dict[str, Any]],
    new_drive: bool,
    gap: float,
) -> FrameResult:
    post_doc, decision, belief = (
        docs["/place/posterior"],
        docs["/place/decision"],
        docs["/place/belief"],
    )
    posterior = None if post_doc["posterior"] is None else np.array(post_doc["posterior"])
    tiny = None
    if decision["skipped"] is None:
        try:
            tiny = tiny_image(frame.jpeg)
        except DatasetError:
            tiny = None
    truth = decision["truth"]
    answers = FrameAnswers(
        new_drive=new_drive,
        gap_s=gap,
        tiny=tiny,
        moved_m=None,
        posterior=posterior,
        accepted=bool(decision["accepted"]),
        decision=int(decision["decision"]),
        accepted_decision=int(decision["accepted_decision"]),
        belief=np.array(belief["belief"]),
        filtered=int(belief["decision"]),
        truth=None if truth is None else int(truth),
        skipped=decision["skipped"],
    )
    return frame_result(frame, index, log_number, answers)


def _smoothed(
    docs: list[dict[str, Any]], times: dict[int, int], drives: dict[int, tuple[int, str]]
) -> Iterator[SmoothedResult]:
    """The smoothed answers, one :class:`SmoothedResult` per drive, in frame order."""
    groups: dict[tuple[int, str], list[dict[str, Any]]] = {}
    for doc in sorted(docs, key=lambda d: int(d["frame"])):
        groups.setdefault(drives[int(doc["frame"])], []).append(doc)
    for (_, sequence), rows in groups.items():
        idx = np.array([int(d["frame"]) for d in rows], dtype=np.int64)
        yield SmoothedResult(
            sequence=sequence,
            indices=idx,
            log_times_ns=np.array([times[int(i)] for i in idx], dtype=np.int64),
            beliefs=np.array([d["belief"] for d in rows], dtype=np.float64),
            decisions=np.array([int(d["decision"]) for d in rows], dtype=np.int64),
            viterbi=np.array([int(d["viterbi"]) for d in rows], dtype=np.int64),
        )
