"""The evaluation's test unit: one column's model on the column's test runs, run alike in
this process, in a worker process (``--jobs N``) or on a cluster's worker, like the
training units of :mod:`.work`: it takes its models as bytes and returns its records.

- :func:`test_column`: each test run replayed through the rejection and the Bayes filter by
  :func:`streamplace.replay.run_replay` (so ``evaluate`` and ``replay`` cannot disagree), plus
  the baselines and the thesis's frozen-code model, fitted on the same training rows
  (:func:`fit_rows`);
- :class:`RunSink`: the replay sink that keeps one run of a log that may hold several.

A *test record* is the JSON document :func:`test_column` returns for one test run (this
process stores it in the cache, :class:`~.work.Done`): the cell's ``meta`` (column, model,
settings), the replay's figures, each classifier's accuracy, and two per-frame arrays for
the figures only, :data:`ARRAY_FIELDS` (``sweep``: confidence and correctness per
classifier, thesis §5.5; ``timeline``: thesis Fig. 5.8).
:func:`without_arrays` is the record as ``results.json`` and
:attr:`~streamplace.evaluate.EvaluateReport.records` hold it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from streamplace.classifier.baselines import (
    PIXEL_BASELINES,
    BaselineConfig,
    FittedBaseline,
    fit_baseline,
    unfit_reason,
)
from streamplace.classifier.calibrate import held_out
from streamplace.classifier.features import TINY_PIXELS
from streamplace.classifier.model import PlaceModel
from streamplace.classifier.modelfile import load_model
from streamplace.classifier.scoring import UNKNOWN, score_frames
from streamplace.classifier.trainingset import TrainingSet
from streamplace.errors import ModelError, RecordingError
from streamplace.evaluate.cache import json_bytes
from streamplace.evaluate.hindsight import hindsight_hmm, map_ceiling
from streamplace.evaluate.runs import Run
from streamplace.evaluate.work import Done, Entry, one_thread, read_run, scratch_files
from streamplace.logs import iter_frames
from streamplace.replay import (
    FrameResult,
    LaggedResult,
    ReplayConfig,
    ReplayInfo,
    SmoothedResult,
    Summary,
    run_replay,
)

#: A test record's per-frame arrays, drawn in the figures and left out of the report's JSON.
ARRAY_FIELDS = ("sweep", "timeline")


def without_arrays(record: Mapping[str, Any]) -> dict[str, Any]:
    """``record`` without its per-frame arrays (:data:`ARRAY_FIELDS`)."""
    return {k: v for k, v in record.items() if k not in ARRAY_FIELDS}


def fit_rows(data: TrainingSet, model: PlaceModel, where: Path) -> NDArray[np.int64]:
    """The rows of the training run that ``model``'s softmax was fitted on (all of them for a
    refit model): the baselines are fitted on the same ones. :class:`ModelError` when the
    model's calibration does not say the same number of held-out frames (a model trained on
    other frames)."""
    held = held_out(data)
    cal = model.calibration
    if cal is None:
        raise ModelError(
            f"{where}: model has no calibration for the Bayes filter; train it with "
            "`streamplace train` (model format 2 or later)"
        )
    if cal.held_out == 0 or (model.training is not None and model.training.refit):
        held[:] = False
    elif int(held.sum()) != cal.held_out:
        raise ModelError(
            f"{where}: model held out {cal.held_out} frames, but the training run's "
            f"{len(data.rooms)} frames give {int(held.sum())}; was it trained on this run?"
        )
    return np.flatnonzero(~held).astype(np.int64)


class RunSink:
    """A replay sink that keeps one run of the replayed log: its own
    :class:`~streamplace.replay.Summary` (the replay's figures, for this run only: frame
    indices are renumbered from 0) and, per frame, what the plots and the baselines need.
    Frames of other runs in the same log are ignored."""

    def __init__(self, run: str) -> None:
        self.run = run
        self.summary = Summary()
        self.rooms: tuple[str, ...] = ()
        self.local: dict[int, int] = {}  #: replay frame index -> index in the run
        self.lagged_at: dict[int, int] = {}  #: replay frame index -> lagged decision
        self.times_ns: list[int] = []
        self.posteriors: list[list[float] | None] = []
        self.decisions: list[int] = []
        self.accepted: list[int] = []
        self.filtered: list[int] = []
        self.truth: list[int | None] = []
        self.smoothed_at: dict[int, int] = {}  #: index in the run -> smoothed decision
        self.pixels: list[NDArray[np.float32] | None] = []  #: tiny images (labelled frames)

    def start(self, info: ReplayInfo) -> None:
        self.rooms = info.rooms
        self.summary.start(info)

    def frame(self, result: FrameResult) -> None:
        if result.sequence != self.run:
            return
        i = len(self.local)
        self.local[result.frame] = i
        self.summary.frame(result._replace(frame=i))
        self.times_ns.append(result.log_time_ns)
        post = result.posterior
        self.posteriors.append(None if post is None else [float(p) for p in post])
        self.decisions.append(result.decision)
        self.accepted.append(result.accepted_decision)
        self.filtered.append(result.filtered)
        self.truth.append(result.truth)
        if result.truth is not None:  # the tiny image the replay decoded, None if skipped
            self.pixels.append(None if result.tiny is None else result.tiny.reshape(TINY_PIXELS))

    def lagged(self, result: LaggedResult) -> None:
        # a lagged answer may come before its frame (lag 0): resolved in finish()
        self.lagged_at[result.frame] = result.decision

    def smoothed(self, result: SmoothedResult) -> None:
        if result.sequence != self.run:
            return
        local = np.array([self.local[int(i)] for i in result.indices], dtype=np.int64)
        self.summary.smoothed(result._replace(indices=local))
        for i, d in zip(local, result.decisions, strict=True):
            self.smoothed_at[int(i)] = int(d)

    def finish(self, summary: dict[str, object]) -> None:
        for frame, decision in sorted(self.lagged_at.items()):
            if frame in self.local:
                self.summary.lagged(LaggedResult(self.local[frame], 0, np.zeros(0), decision))

    def lagged_decisions(self) -> list[int]:
        out = [UNKNOWN] * len(self.local)
        for frame, decision in self.lagged_at.items():
            if frame in self.local:
                out[self.local[frame]] = decision
        return out


@dataclass(frozen=True)
class TestTask:
    """Score one column's model on the column's test runs that the cache lacks."""

    model: Entry
    #: the thesis's frozen-code model of the same pretraining (None: no thesis row)
    frozen: Entry | None
    train: Run
    #: (test run, the SHA-256 of its log, cache/tests/<key>.json where it is stored)
    tests: tuple[tuple[Run, str, Path], ...]
    baselines: tuple[str, ...]
    baseline_config: BaselineConfig
    replay: ReplayConfig
    meta: dict[str, Any]  #: written into every record (column, settings, keys)


def confidence_and_correct(
    posterior: NDArray[np.float64], truth: NDArray[np.int64]
) -> tuple[list[float], list[int]]:
    """Per frame, the largest posterior and whether the most probable room is right: what
    the accuracy-against-acceptance sweep needs (thesis §5.5)."""
    return (
        [float(v) for v in posterior.max(axis=1)],
        [int(v) for v in posterior.argmax(axis=1) == truth],
    )


def test_column(task: TestTask) -> Done:
    """Replay each missing test run through the model (rejection, filter, 1 s lag,
    smoothing) and score the baselines, fitted once on the training run's codes; one cache
    record per test run."""
    started = time.perf_counter()
    given = [task.model] if task.frozen is None else [task.model, task.frozen]
    with one_thread(), scratch_files(given) as paths:
        scorers = _fit_scorers(task, paths)
        records = [
            Entry(out, json_bytes(_test_record(task, scorers, test, test_sha256, out)))
            for test, test_sha256, out in task.tests
        ]
    return Done(tuple(records), time.perf_counter() - started)


@dataclass(frozen=True)
class Scorers:
    """What every test run of a column is scored with: the model (its softmax, and the
    rejection and Bayes filter of the replay; thesis §5.4-5.5), the thesis's frozen-code
    model, and the baselines (the review's, Shkurti) fitted on the rows of the training run
    the softmax was fitted on (:func:`fit_rows`)."""

    model: PlaceModel
    model_path: Path  #: the model's scratch file, which the replay reads
    frozen: PlaceModel | None  #: None: no thesis row
    fitted: tuple[FittedBaseline, ...]
    unfit: dict[str, str]  #: the baselines not fitted, and why

    @property
    def rooms(self) -> int:
        return len(self.model.labels)


def _fit_scorers(task: TestTask, paths: Sequence[Path]) -> Scorers:
    """Load the model (and its frozen twin) from the scratch ``paths`` and fit the
    baselines on the training run: on the model's codes, or on the tiny images for the
    pixel baselines."""
    model = load_model(paths[0])
    train = read_run(task.train)
    rows = fit_rows(train, model, task.model.path)
    index = {room: i for i, room in enumerate(model.labels)}
    codes = model.codes(train.pixels[rows])
    y = np.array([index[train.rooms[i]] for i in rows], dtype=np.int64)
    unfit = {
        name: reason
        for name in task.baselines
        if (reason := unfit_reason(name, y, model.labels, task.baseline_config)) is not None
    }
    fitted = tuple(
        fit_baseline(
            name,
            train.pixels[rows] if name in PIXEL_BASELINES else codes,
            y,
            len(model.labels),
            task.baseline_config,
        )
        for name in task.baselines
        if name not in unfit
    )
    frozen = load_model(paths[1], model.labels) if task.frozen is not None else None
    return Scorers(model, paths[0], frozen, fitted, unfit)


def _test_record(
    task: TestTask, scorers: Scorers, test: Run, test_sha256: str, out: Path
) -> dict[str, Any]:
    """The test record of one test run (the module's docstring), stored at ``out``."""
    began = time.perf_counter()
    sink = RunSink(test.key)
    report, replayed = run_replay([test.log], scorers.model_path, task.replay, sinks=[sink])
    figures = sink.summary.figures()
    if not figures.get("labelled"):
        raise RecordingError(f"{test.log}: run {test.key} has no labelled frames")
    acc = figures["accuracy"]
    assert isinstance(acc, dict)
    sweep, classifiers = _score_classifiers(scorers, sink, task.replay.threshold)
    classifiers = {
        "softmax": {
            "accuracy": acc["per_frame"],
            "accuracy_accepted": acc["accepted"],
            "accepted": _float(figures.get("acceptance")),
        },
        **classifiers,
    }
    model, cal = scorers.model, scorers.model.calibration
    said = [f"{name} not fitted on {task.train.key}: {why}" for name, why in scorers.unfit.items()]
    return {
        **task.meta,
        "key": out.stem,
        "test_run": test.key,
        "test_condition": test.condition,
        "test_log": str(test.log),
        "test_log_sha256": test_sha256,
        "frames": int(figures["frames"]),  # type: ignore[call-overload]
        "labelled": int(figures["labelled"]),  # type: ignore[call-overload]
        "rooms": list(model.labels),
        "temperature": cal.temperature if cal else None,
        "prior_exponent": cal.prior_exponent if cal else None,
        "streams": acc,
        "acceptance": figures.get("acceptance"),
        "classifiers": classifiers,
        "room_changes_per_100_frames": figures["room_changes_per_100_frames"],
        "error_runs": figures.get("error_runs", {}),
        "hindsight": hindsight_hmm(
            sink.posteriors,
            sink.truth,
            cal.prior if cal is not None else np.full(scorers.rooms, 1.0 / scorers.rooms),
        ),
        "localized": test.key in replayed["localization"]["drives"],  # type: ignore[index]
        "map_ceiling": map_ceiling(
            (f for f in iter_frames(test.log) if f.sequence == test.key), scorers.model
        ),
        "confusion": figures["confusion"],
        "recall": figures["recall"],
        "baselines_not_fitted": scorers.unfit,
        "warnings": [*report.warnings, *said],
        "seconds": time.perf_counter() - began,
        "sweep": sweep,
        "timeline": _timeline(sink),
    }


def _score_classifiers(
    scorers: Scorers, sink: RunSink, threshold: float
) -> tuple[dict[str, dict[str, list[Any]]], dict[str, dict[str, float | None]]]:
    """Per classifier, the points of the accuracy-against-acceptance sweep of the run's
    labelled frames (thesis §5.5: the softmax's from the replay's posteriors, a frame
    without one at zero); and per classifier but the softmax (whose figures are the
    replay's), its accuracy, accuracy of the accepted frames and acceptance at
    ``threshold``. A labelled frame the replay skipped is wrong for every classifier."""
    labelled = [i for i, t in enumerate(sink.truth) if t is not None]
    truth = np.array([sink.truth[i] for i in labelled], dtype=np.int64)
    ok = np.array([p is not None for p in sink.pixels], dtype=bool)
    soft = np.array(
        [sink.posteriors[i] or [0.0] * scorers.rooms for i in labelled],
        dtype=np.float64,
    )
    sweep = {"softmax": _sweep_points(soft, truth, ok)}
    classifiers: dict[str, dict[str, float | None]] = {}
    for name, scored in _other_posteriors(scorers, sink.pixels, ok):
        post = np.zeros((len(truth), scorers.rooms), dtype=np.float64)
        post[ok] = scored
        scores = score_frames(post, truth, threshold)
        sweep[name] = _sweep_points(post, truth, ok)
        classifiers[name] = {
            "accuracy": scores.accuracy,
            "accuracy_accepted": _float(scores.accuracy_accepted),
            "accepted": scores.accepted,
        }
    return sweep, classifiers


def _other_posteriors(
    scorers: Scorers, pixels: Sequence[NDArray[np.float32] | None], ok: NDArray[np.bool_]
) -> list[tuple[str, NDArray[np.float64]]]:
    """The posteriors of the frozen-code model and of each fitted baseline on the tiny
    images the replay decoded (``ok``), in that order; none when it decoded none."""
    if not ok.any():
        return []
    good = np.stack([p for p in pixels if p is not None])
    others: list[tuple[str, NDArray[np.float64]]] = []
    if scorers.frozen is not None:
        others.append(("thesis", scorers.frozen.posterior(good)))
    on_codes = any(b.name not in PIXEL_BASELINES for b in scorers.fitted)
    test_codes = scorers.model.codes(good) if on_codes else good
    for b in scorers.fitted:
        others.append((b.name, b.posterior(good if b.name in PIXEL_BASELINES else test_codes)))
    return others


def _sweep_points(
    posterior: NDArray[np.float64], truth: NDArray[np.int64], ok: NDArray[np.bool_]
) -> dict[str, list[Any]]:
    """:func:`confidence_and_correct` of the labelled frames, a frame not ``ok`` (skipped
    by the replay) at confidence -1 and wrong."""
    conf, correct = confidence_and_correct(posterior, truth)
    return {
        "confidence": [c if ok[k] else -1.0 for k, c in enumerate(conf)],
        "correct": [c if ok[k] else 0 for k, c in enumerate(correct)],
    }


def _timeline(sink: RunSink) -> dict[str, list[Any]]:
    """The run frame by frame, as thesis Fig. 5.8 draws it: seconds from its first frame,
    the truth (and whether labelled), the posterior and each stream's decision."""
    start_ns = sink.times_ns[0] if sink.times_ns else 0
    return {
        "t": [(t - start_ns) / 1e9 for t in sink.times_ns],
        "truth": [UNKNOWN if t is None else t for t in sink.truth],
        "labelled": [int(t is not None) for t in sink.truth],
        "posterior": sink.posteriors,
        "per_frame": sink.decisions,
        "accepted": sink.accepted,
        "filtered": sink.filtered,
        "lagged": sink.lagged_decisions(),
        "smoothed": [sink.smoothed_at.get(i, UNKNOWN) for i in range(len(sink.local))],
    }


def _float(value: object) -> float | None:
    return float(value) if isinstance(value, float) and math.isfinite(value) else None
