"""One input of a replay: its frames through the classifier, the rejection and the filter,
drive by drive, told to a :class:`Feed`. The one loop of both replays: a serial replay's
feed is its run, which hands every answer to the sinks at once; a parallel replay's is a
:class:`Recorder` on a worker, whose :class:`Recorded` events the client plays into its run
later, in log order (:mod:`.parallel`).

Contract of :func:`read_input`:

- the input's frames (clipped to the time window, at most ``budget`` of them) are numbered
  from ``first``, in log order; each frame is told with the fixed-lag answers that became
  due with it (:meth:`Feed.frame`), each warning line as it is met (:meth:`Feed.warn`);
- a drive (a sequence of the input) is ended at the next sequence or, after the input's
  checks, at the input's end (:meth:`Feed.drive_end`: its last lagged answers and, with
  ``smooth``, its smoothed ones): no drive spans two inputs, as the belief resets at each;
- what the input is refused for (:mod:`.inputs`) is raised where it is met, before its
  last drive is ended;
- nothing in it reads the wall clock or anything of another input: the same input, setup,
  ``first`` and ``budget`` tell the same events in any process (on one machine, bit for bit:
  :mod:`.classify`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from streamplace.classifier.model import PlaceModel
from streamplace.classifier.scoring import UNKNOWN
from streamplace.errors import RecordingError, StreamplaceError
from streamplace.logs import IMAGE_TOPIC, POSE_TOPIC, LogFrame
from streamplace.replay.classify import Likelihood, batches, classify, likelihoods, spread
from streamplace.replay.config import ReplayConfig, transitions_for
from streamplace.replay.drive import Drive, PlaceDrive
from streamplace.replay.frames import (
    FrameAnswers,
    FrameResult,
    LaggedResult,
    SmoothedResult,
    frame_result,
)
from streamplace.replay.inputs import check_decoded
from streamplace.replay.source import Clip, LogInput, LogStatus, ReplayInput, clipped
from streamplace.temporal import Transitions
from streamplace.temporal.observation import HMM

_R = TypeVar("_R", FrameResult, LaggedResult)


@dataclass(frozen=True)
class Setup:
    """What every input of a replay is read with: the settings, the model and its filter."""

    config: ReplayConfig
    clip: Clip
    model: PlaceModel
    transitions: Transitions
    likelihood: Likelihood
    expanded: Transitions | None  #: the observation model's expanded chain, if it has one

    @staticmethod
    def of(model: PlaceModel, config: ReplayConfig, clip: Clip) -> Setup:
        trans, lik = transitions_for(model, config)
        obs = lik.observation
        expanded = None if isinstance(obs, HMM) else obs.expand(trans)
        return Setup(config, clip, model, trans, lik, expanded)


class Feed(Protocol):
    """Where :func:`read_input` tells what it met (the module docstring gives the order)."""

    def frame(self, result: FrameResult, lagged: Sequence[LaggedResult]) -> None: ...

    def drive_end(
        self, lagged: Sequence[LaggedResult], smoothed: SmoothedResult | None
    ) -> None: ...

    def warn(self, text: str) -> None: ...


def read_input(
    setup: Setup,
    number: int,
    source: ReplayInput,
    status: LogStatus,
    feed: Feed,
    *,
    first: int,
    budget: int | None,
    unknown: set[str],
) -> None:
    """Replay the frames of input ``number`` into ``feed``; ``status`` is filled in as they
    are read, ``unknown`` (the rooms the model does not know that were said for this input)
    as more are met."""
    config = setup.config
    path = Path(source.name)
    reader = _Input(setup, number, path, status, feed, first, unknown)
    frames = clipped(source.frames(config.image_topic, status), setup.clip, budget)
    for batch in batches(frames, config.batch):
        reader.batch(batch)
    for note in source.notes():
        feed.warn(note)
    if isinstance(source, LogInput):
        _check_log_read(status, config.image_topic)
    else:  # a recording's topics were checked as it was opened
        check_decoded(status.path, status.frames, status.skipped, status.first_skipped)
    if status.truncated is not None:
        feed.warn(
            f"{path}: truncated log ({status.truncated}); "
            f"replayed its {status.frames} complete frames"
        )
    reader.end_drive()


class _Input:
    """One input as it is read: its drive's filter state, and where its answers go."""

    def __init__(
        self,
        setup: Setup,
        number: int,
        path: Path,
        status: LogStatus,
        feed: Feed,
        first: int,
        unknown: set[str],
    ) -> None:
        self.setup = setup
        self.number = number
        self.path = path
        self.status = status
        self.feed = feed
        self.first = first
        self.unknown = unknown
        self.drive: Drive | PlaceDrive | None = None

    def batch(self, batch: list[LogFrame]) -> None:
        """One DBN batch of frames through the classifier, then frame by frame through the
        filter."""
        s = self.setup
        post, good, tinies, problems = classify(s.model, self.path, batch)
        liks = likelihoods(post, s.transitions.prior, s.likelihood, s.config.threshold)
        posteriors = spread(list(post), good, len(batch), None)
        likes = spread(liks, good, len(batch), None)
        decisions = spread(post.argmax(axis=1).tolist(), good, len(batch), UNKNOWN)
        kept = spread((post.max(axis=1) >= s.config.threshold).tolist(), good, len(batch), False)
        for frame, posterior, lik, decision, accepted, tiny, problem in zip(
            batch, posteriors, likes, decisions, kept, tinies, problems, strict=True
        ):
            self.frame(frame, posterior, lik, decision, accepted, tiny, problem)

    def frame(
        self,
        frame: LogFrame,
        posterior: NDArray[np.float64] | None,
        lik: NDArray[np.float64] | None,
        decision: int,
        accepted: bool,
        tiny: NDArray[np.float32] | None,
        problem: str | None,
    ) -> None:
        s, path, status = self.setup, self.path, self.status
        new_drive = self.drive is None or self.drive.key != (self.number, frame.sequence)
        if new_drive:
            self.end_drive()
            c = s.config
            key = (self.number, frame.sequence)
            place_map = s.model.place_map(frame.sequence.split("/", 1)[0])
            if c.localization is not None and place_map is not None and frame.odom is not None:
                self.drive = PlaceDrive(
                    key, place_map, s.transitions.prior, c.lag, c.smooth, c.localization
                )
                status.localized.append(frame.sequence)
            else:
                self.drive = Drive(
                    key,
                    s.transitions,
                    c.lag,
                    c.smooth,
                    s.likelihood.observation,
                    s.expanded,
                )
        drive = self.drive
        assert drive is not None
        if problem is not None:
            status.skipped += 1
            if status.first_skipped is None:
                status.first_skipped = f"frame {frame.index}: {problem}"
            self.feed.warn(f"{path}: frame {frame.index}: skipped: {problem}")
        index = self.first + status.frames
        gap = drive.gap(frame)
        moved = drive.moved(frame) if s.config.odometry else None
        belief, lagged = drive.step(index, frame, lik, moved, tiny)
        label = frame.label.room if frame.label is not None else None
        rooms = s.model.labels
        if label is not None and label not in rooms and label not in self.unknown:
            self.unknown.add(label)
            self.feed.warn(
                f"{path}: frame {frame.index}: room {label!r} is not among the "
                f"model's rooms {list(rooms)}; its frames count as wrong"
            )
        truth = None if label is None else (rooms.index(label) if label in rooms else UNKNOWN)
        answers = FrameAnswers(
            new_drive=new_drive,
            gap_s=gap,
            tiny=tiny,
            moved_m=moved,
            posterior=posterior,
            accepted=accepted,
            decision=decision,
            accepted_decision=decision if accepted else UNKNOWN,
            belief=belief,
            filtered=int(belief.argmax()),
            truth=truth,
            skipped=problem,
        )
        result = frame_result(frame, index, self.number, answers)
        self.feed.frame(result, lagged)
        status.frames += 1

    def end_drive(self) -> None:
        """The fixed-lag answers the drive still owes, and its smoothed answers."""
        if self.drive is None:
            return
        lagged, smoothed = self.drive.finish()
        self.drive = None
        self.feed.drive_end(lagged, smoothed)


# ---------------------------------------------------------------- recorded on a worker


class FrameEvent(NamedTuple):
    result: FrameResult
    lagged: tuple[LaggedResult, ...]


class DriveEndEvent(NamedTuple):
    lagged: tuple[LaggedResult, ...]
    smoothed: SmoothedResult | None


class WarningEvent(NamedTuple):
    text: str


Event = FrameEvent | DriveEndEvent | WarningEvent


class Recorder:
    """A :class:`Feed` that keeps what it is told, to be played later (:class:`Recorded`);
    without ``images``, a frame's JPEG (``b""``) and tiny image (None) are not kept."""

    def __init__(self, images: bool) -> None:
        self.images = images
        self.events: list[Event] = []

    def frame(self, result: FrameResult, lagged: Sequence[LaggedResult]) -> None:
        if not self.images:
            result = result._replace(jpeg=b"", tiny=None)
        self.events.append(FrameEvent(result, tuple(lagged)))

    def drive_end(self, lagged: Sequence[LaggedResult], smoothed: SmoothedResult | None) -> None:
        self.events.append(DriveEndEvent(tuple(lagged), smoothed))

    def warn(self, text: str) -> None:
        self.events.append(WarningEvent(text))


@dataclass(frozen=True)
class Recorded:
    """What reading one input told, numbered from 0, with its status and the error that
    stopped it (None: it was read to its end and passed every check)."""

    number: int
    events: tuple[Event, ...]
    status: LogStatus
    error: StreamplaceError | None = None

    def play(self, feed: Feed, first: int) -> None:
        """Tell ``feed`` the events in order, the frames numbered from ``first``; then raise
        the error, if any, where the input's own read would have raised it."""
        for event in self.events:
            if isinstance(event, FrameEvent):
                feed.frame(_shift(event.result, first), [_shift(x, first) for x in event.lagged])
            elif isinstance(event, DriveEndEvent):
                smoothed = event.smoothed
                if smoothed is not None and first:
                    smoothed = smoothed._replace(indices=smoothed.indices + first)
                feed.drive_end([_shift(x, first) for x in event.lagged], smoothed)
            else:
                feed.warn(event.text)
        if self.error is not None:
            raise self.error


def _shift(result: _R, first: int) -> _R:
    return result._replace(frame=result.frame + first) if first else result


def _check_log_read(status: LogStatus, image_topic: str) -> None:
    """Refuse a log that has messages but none on the image topic, images but no pose (a
    frame is both), damage before its first frame, and a log of whose frames too few decode
    (:func:`~streamplace.replay.inputs.check_decoded`)."""
    if status.messages and not status.images:
        hint = "" if image_topic != IMAGE_TOPIC else "; give its camera topic with {image_topic}"
        raise RecordingError(
            f"{status.path}: no messages on the image topic {image_topic}{hint}", "image_topic"
        )
    if status.images and not status.poses:
        raise RecordingError(
            f"{status.path}: no messages on the pose topic {POSE_TOPIC}, so none of its "
            f"{status.images} images on {image_topic} is a frame (a frame is an image and "
            "the map pose of its time)"
        )
    if status.truncated is not None and status.images == 0:
        raise RecordingError(
            f"{status.path}: truncated log ({status.truncated}): no frame before the damage"
        )
    check_decoded(status.path, status.frames, status.skipped, status.first_skipped)
