"""The replay: every frame of some logs through the classifier, the rejection and the Bayes
filter, in log order, into sinks.

Map: :class:`ReplayConfig` (the settings), :func:`transitions_for` (the filter's transition
model and likelihood settings from the model file) and :func:`replay` (the loop); the
classifier's batches are in :mod:`.classify`, the drive's filter state in :mod:`.drive`,
what a replay accepts as input in :mod:`.inputs` (frames out of time order are refused,
not re-sorted with the filter reset; a log of which fewer than 10% of the frames decode is
refused once read; the same log twice, a newer log format and a results log are refused
before any frame).

Per frame (thesis §5.4-5.5, and eq. 2.7 for the filter):

1. the JPEG is decoded straight into its 32x24 tiny image (a corrupt JPEG is *skipped*: a
   warning line, counted, and the filter only predicts);
2. the DBN and softmax give the posterior p(r | I_t); the frame is *accepted* when its
   largest posterior reaches the threshold (0.55);
3. the filter predicts with the transition model for the interval since the previous frame
   (its time gap and, where the log has odometry, the distance driven) and, for an accepted
   frame, updates with the likelihood p_T(r | I_t) / p(r)^b: the posterior tempered by the
   model's calibrated temperature T, divided by the class prior to its calibrated power b;
4. the fixed-lag smoother answers for the frames ``lag`` seconds back; at the end of each
   drive, with ``smooth``, forward-backward and Viterbi answer for the whole drive.

The belief resets at each drive (sequence) boundary. Frames are batched through the DBN
(each frame's posterior is the same alone or in a batch: the DBN and softmax act row by
row); so are the decisions, the rejection and the likelihoods (in fixed blocks, the same
for any batch). The filter runs frame by frame. Message time drives every computation;
with ``rate`` the wall clock only paces the output.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from streamplace.atomic import file_sha256
from streamplace.classifier.model import PlaceModel
from streamplace.classifier.modelfile import load_model
from streamplace.classifier.scoring import REJECT_THRESHOLD, UNKNOWN
from streamplace.errors import RecordingError, UsageError
from streamplace.logs import IMAGE_TOPIC, LABEL_TOPIC, ODOM_TOPIC, POSE_TOPIC, LogFrame
from streamplace.replay.classify import Likelihood, batches, classify, likelihoods, spread
from streamplace.replay.drive import Drive, Pacer
from streamplace.replay.frames import FrameResult, ReplayInfo, Sink
from streamplace.replay.inputs import check_decoded, check_distinct, check_rooms
from streamplace.replay.source import (
    Clip,
    LogInput,
    LogStatus,
    RecordingInput,
    ReplayInput,
    clipped,
    input_path,
    open_input,
)
from streamplace.replay.summary import Summary
from streamplace.temporal import COLD_STEP_SECONDS, Transitions, uniform_stay
from streamplace.temporal.observation import HMM, ObservationModel

TransitionKind = Literal["learned", "stay"]


#: The frame topics of a log that are not its camera, by what they hold.
_FRAME_TOPICS = {LABEL_TOPIC: "label", POSE_TOPIC: "pose", ODOM_TOPIC: "odometry"}


@dataclass(frozen=True)
class ReplayConfig:
    """How a replay classifies and filters; every default is the documented one."""

    threshold: float = REJECT_THRESHOLD  # reject below this max posterior (thesis §5.5)
    transitions: TransitionKind = "learned"  # from the model file's training labels, or "stay"
    stay: float = 0.95  # P(same room next frame) for "stay" (Wu et al. 2009: 0.9-0.99)
    temperature: float | None = None  # None: the model's calibrated temperature
    prior_exponent: float | None = None  # None: the model's calibrated one (b in p_T / pi^b)
    relax_seconds: float = 30.0  # after a gap, the belief relaxes to the room prior this fast
    odometry: bool = True  # a robot that has not moved does not change room
    lag: float = 1.0  # fixed-lag smoother: the answer at t uses frames up to t + lag seconds
    smooth: bool = False  # offline forward-backward and Viterbi at the end of each drive
    batch: int = 64  # frames per DBN batch (results are the same for any batch)
    rate: float | None = None  # 1.0 = recorded speed; None = as fast as possible
    image_topic: str = IMAGE_TOPIC  # the camera topic to classify
    # the filter's observation model; None: the one ``train`` fitted and stored in the model
    # file (the plain HMM for files before format 4)
    observation: ObservationModel | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.threshold <= 1.0:
            raise UsageError(f"--threshold must be in [0, 1], got {self.threshold}")
        if not 0.0 < self.stay <= 1.0:
            raise UsageError(f"--stay must be in (0, 1], got {self.stay}")
        if self.temperature is not None and not (0.0 < self.temperature < math.inf):
            raise UsageError(f"--temperature must be positive, got {self.temperature}")
        if self.prior_exponent is not None and not (0.0 <= self.prior_exponent <= 1.0):
            raise UsageError(f"--prior-exponent must be in [0, 1], got {self.prior_exponent}")
        if not (0.0 < self.relax_seconds < math.inf):
            raise UsageError(f"relax_seconds must be positive, got {self.relax_seconds}")
        if not (0.0 <= self.lag < math.inf):
            raise UsageError(f"--lag must be a finite number of seconds >= 0, got {self.lag}")
        if self.batch < 1:
            raise UsageError(f"--batch must be at least 1, got {self.batch}")
        if self.rate is not None and not (0.0 < self.rate < math.inf):
            raise UsageError(f"--rate must be positive, got {self.rate}")
        other = _FRAME_TOPICS.get(self.image_topic)
        if other is not None:
            raise UsageError(
                f"--image-topic {self.image_topic}: that is the log's {other} topic, not a "
                f"camera's (the camera of a log pack wrote is {IMAGE_TOPIC})"
            )

    def settings(self) -> dict[str, object]:
        """The settings that change results (JSON values), for the results' metadata."""
        out = asdict(self)
        for key in ("batch", "rate"):  # speed only
            out.pop(key)
        out.pop("observation")
        if self.observation is not None:  # asked for; what was used is in the results too
            out["observation_model"] = self.observation.name
            out["observation_parameters"] = self.observation.parameters()
        return out


@dataclass(frozen=True)
class ReplayReport:
    """What a replay did, beyond what its sinks received."""

    frames: int
    skipped: int  #: frames whose JPEG could not be decoded
    logs: tuple[LogStatus, ...]
    warnings: tuple[str, ...]
    #: the summary's figures (:class:`~.summary.Summary`), as every sink's ``finish`` got them
    figures: dict[str, object] = field(default_factory=dict)


def transitions_for(model: PlaceModel, config: ReplayConfig) -> tuple[Transitions, Likelihood]:
    """The transition model and the likelihood settings a replay uses.

    ``learned`` takes the transitions, room prior, temperature and prior exponent stored by
    ``train``; ``stay`` a uniform stay probability with the stored prior (uniform for a
    model without calibration, as format version 1 files are: then T = 1 and b = 1). An explicit
    temperature or prior exponent wins.
    """
    n = len(model.labels)
    cal = model.calibration
    if config.transitions == "learned" and cal is None:
        raise UsageError(
            "the model file holds no learned transitions (no calibration: a file of format "
            "version 1, or a model trained without it); retrain it, or pass --transitions stay"
        )
    step_metres = cal.step_metres if cal is not None and config.odometry else None
    if config.transitions == "learned":
        assert cal is not None
        trans = Transitions(
            matrix=cal.transitions,
            prior=cal.prior,
            step_seconds=cal.step_seconds,
            relax_seconds=config.relax_seconds,
            step_metres=step_metres,
        )
    else:
        trans = uniform_stay(
            n,
            config.stay,
            prior=cal.prior if cal is not None else None,  # None: uniform
            step_seconds=cal.step_seconds if cal is not None else COLD_STEP_SECONDS,
            relax_seconds=config.relax_seconds,
            step_metres=step_metres,
        )
    fit = cal.observation if cal is not None else None
    obs: ObservationModel = HMM()
    stored_t, stored_b = (cal.temperature, cal.prior_exponent) if cal is not None else (1.0, 1.0)
    if config.observation is not None:
        obs = config.observation
        if fit is not None and fit.model() == obs:  # the fitted one, asked for by name
            stored_t, stored_b = fit.temperature, fit.prior_exponent
    elif fit is not None:
        obs, stored_t, stored_b = fit.model(), fit.temperature, fit.prior_exponent
    temperature = stored_t if config.temperature is None else config.temperature
    exponent = stored_b if config.prior_exponent is None else config.prior_exponent
    return trans, Likelihood(temperature, exponent, obs)


def replay(
    logs: Sequence[Path | ReplayInput],
    model_path: Path,
    sinks: Sequence[Sink],
    config: ReplayConfig = ReplayConfig(),  # frozen, so one shared default is safe
    clip: Clip | None = None,
    *,
    on_frame: Callable[[FrameResult], None] | None = None,
    on_warning: Callable[[str], None] | None = None,
    sleep: Callable[[float], None] = time.sleep,
    clock: Callable[[], float] = time.monotonic,
) -> ReplayReport:
    """Replay ``logs`` (in order) through the model at ``model_path`` into ``sinks``, in
    three steps: prepare (the inputs, the model, the filter, every sink's ``start``), each
    input's drives (``frame``, ``lagged``, ``smoothed``), the result (the summary's figures,
    every sink's ``finish`` with them, in the order given).

    Each of ``logs`` is a streamplace log, a recording (read with its only image topic and
    no labels) or an input :func:`~.source.open_input` opened (a recording read as its
    :class:`~streamplace.bags.importer.ImportConfig` says). Raises a
    :class:`~streamplace.errors.StreamplaceError` for a missing or unreadable log or model,
    a model whose rooms the log does not share, a log with no frames, and every input
    :mod:`.inputs` refuses. ``on_frame`` sees every result (a progress bar);
    ``on_warning`` every warning line.
    """
    if not logs:
        raise UsageError("give at least one log to replay")
    check_distinct([input_path(x) for x in logs])
    inputs: list[ReplayInput] = []
    try:
        for x in logs:
            inputs.append(open_input(x))
        pace = Pacer(config.rate, sleep, clock)
        run = _Run.prepare(
            inputs, model_path, sinks, config, clip or Clip(), pace, on_frame, on_warning
        )
        for number, source in enumerate(inputs):
            if not run.read(number, source):
                break
        return run.result()
    finally:
        for source in inputs:  # a recording is open until read: one never read is closed
            source.close()


@dataclass
class _Run:
    """One replay as it goes: what :func:`replay` prepared, and what it has met so far."""

    inputs: Sequence[ReplayInput]
    sinks: list[Sink]  #: the summary's first, then the caller's
    summary: Summary
    config: ReplayConfig
    clip: Clip
    model: PlaceModel
    transitions: Transitions
    likelihood: Likelihood
    expanded: Transitions | None  #: the observation model's expanded chain, if it has one
    pace: Pacer  #: message time to the output's pace (``rate``)
    on_frame: Callable[[FrameResult], None] | None = None
    on_warning: Callable[[str], None] | None = None
    #: per input, the rooms the model does not know, said
    unknown_said: list[set[str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    statuses: list[LogStatus] = field(default_factory=list)
    total: int = 0
    seen_labels: set[str] = field(default_factory=set)
    drive: Drive | None = None

    @staticmethod
    def prepare(
        inputs: Sequence[ReplayInput],
        model_path: Path,
        sinks: Sequence[Sink],
        config: ReplayConfig,
        clip: Clip,
        pace: Pacer,
        on_frame: Callable[[FrameResult], None] | None,
        on_warning: Callable[[str], None] | None,
    ) -> _Run:
        """The model, the filter and the settings; the inputs' rooms against the model's;
        every sink started."""
        model = load_model(model_path)
        trans, lik = transitions_for(model, config)
        obs = lik.observation
        counts = [source.frames_stated for source in inputs]
        info = ReplayInfo(
            logs=tuple(source.name for source in inputs),
            rooms=model.labels,
            model_sha256=file_sha256(model_path),
            settings={
                **config.settings(),
                "temperature_used": lik.temperature,
                "prior_exponent_used": lik.prior_exponent,
                "observation_model_used": obs.name,
                "observation_parameters_used": obs.parameters(),
                **_recording_settings(inputs),
            },
            frames=sum(c for c in counts if c is not None) if None not in counts else None,
            metadata=tuple(source.metadata for source in inputs),
        )
        summary = Summary()
        run = _Run(
            inputs=inputs,
            sinks=[summary, *sinks],
            summary=summary,
            config=config,
            clip=clip,
            model=model,
            transitions=trans,
            likelihood=lik,
            expanded=None if isinstance(obs, HMM) else obs.expand(trans),
            pace=pace,
            on_frame=on_frame,
            on_warning=on_warning,
        )
        run.unknown_said = check_rooms(inputs, model.labels, run.warn)
        for sink in run.sinks:
            sink.start(info)
        return run

    def warn(self, text: str) -> None:
        self.warnings.append(text)
        if self.on_warning is not None:
            self.on_warning(text)

    def read(self, number: int, source: ReplayInput) -> bool:
        """Replay the frames of input ``number``; False when the frame budget was spent
        before it (no input after it is read either)."""
        config, clip = self.config, self.clip
        path = Path(source.name)
        status = LogStatus(path)
        self.statuses.append(status)
        budget = None if clip.max_frames is None else clip.max_frames - self.total
        if budget is not None and budget <= 0:
            return False
        frames = clipped(source.frames(config.image_topic, status), clip, budget)
        for batch in batches(frames, config.batch):
            self._batch(number, path, status, batch)
        for note in source.notes():
            self.warn(note)
        if isinstance(source, LogInput):
            _check_log_read(status, config.image_topic)
        else:  # a recording's topics were checked as it was opened
            check_decoded(status.path, status.frames, status.skipped, status.first_skipped)
        if status.truncated is not None:
            self.warn(
                f"{path}: truncated log ({status.truncated}); "
                f"replayed its {status.frames} complete frames"
            )
        return True

    def _batch(self, number: int, path: Path, status: LogStatus, batch: list[LogFrame]) -> None:
        """One DBN batch of frames through the classifier, then frame by frame through the
        filter, into the sinks."""
        post, good, tinies, problems = classify(self.model, path, batch)
        liks = likelihoods(post, self.transitions.prior, self.likelihood, self.config.threshold)
        posteriors = spread(list(post), good, len(batch), None)
        likes = spread(liks, good, len(batch), None)
        decisions = spread(post.argmax(axis=1).tolist(), good, len(batch), UNKNOWN)
        for frame, posterior, lik, decision, tiny, problem in zip(
            batch, posteriors, likes, decisions, tinies, problems, strict=True
        ):
            self._frame(number, path, status, frame, posterior, lik, decision, tiny, problem)

    def _frame(
        self,
        number: int,
        path: Path,
        status: LogStatus,
        frame: LogFrame,
        posterior: NDArray[np.float64] | None,
        lik: NDArray[np.float64] | None,
        decision: int,
        tiny: NDArray[np.float32] | None,
        problem: str | None,
    ) -> None:
        new_drive = self.drive is None or self.drive.key != (number, frame.sequence)
        if new_drive:
            self._end_drive()
            c = self.config
            self.drive = Drive(
                (number, frame.sequence),
                self.transitions,
                c.lag,
                c.smooth,
                self.likelihood.observation,
                self.expanded,
            )
        drive = self.drive
        assert drive is not None
        if problem is not None:
            status.skipped += 1
            if status.first_skipped is None:
                status.first_skipped = f"frame {frame.index}: {problem}"
            self.warn(f"{path}: frame {frame.index}: skipped: {problem}")
        gap = drive.gap(frame)
        moved = drive.moved(frame) if self.config.odometry else None
        belief, lagged = drive.step(self.total, frame, lik, moved, tiny)
        label = frame.label.room if frame.label is not None else None
        rooms = self.model.labels
        if label is not None:
            self.seen_labels.add(label)
            if label not in rooms and label not in self.unknown_said[number]:
                self.unknown_said[number].add(label)
                self.warn(
                    f"{path}: frame {frame.index}: room {label!r} is not among the "
                    f"model's rooms {list(rooms)}; its frames count as wrong"
                )
        result = FrameResult(
            frame=self.total,
            log=number,
            log_index=frame.index,
            log_time_ns=frame.log_time_ns,
            sequence=frame.sequence,
            new_drive=new_drive,
            gap_s=gap,
            jpeg=frame.jpeg,
            tiny=tiny,
            pose=frame.pose,
            moved_m=moved,
            posterior=posterior,
            accepted=lik is not None,
            decision=decision,
            accepted_decision=decision if lik is not None else UNKNOWN,
            belief=belief,
            filtered=int(belief.argmax()),
            truth=None if label is None else (rooms.index(label) if label in rooms else UNKNOWN),
            truth_label=label,
            skipped=problem,
        )
        self.pace.wait(frame.log_time_ns)
        for sink in self.sinks:
            sink.frame(result)
            for done in lagged:
                sink.lagged(done)
        if self.on_frame is not None:
            self.on_frame(result)
        self.total += 1
        status.frames += 1

    def _end_drive(self) -> None:
        """The fixed-lag answers the drive still owes, and its smoothed answers."""
        if self.drive is None:
            return
        lagged, smoothed = self.drive.finish()
        for sink in self.sinks:
            for result in lagged:
                sink.lagged(result)
            if smoothed is not None:
                sink.smoothed(smoothed)

    def result(self) -> ReplayReport:
        """The last drive ended; the summary's figures to every sink's ``finish``."""
        self._end_drive()
        first = self.inputs[0].name
        if self.total == 0:
            clipped_by_time = self.clip.start or self.clip.end
            raise RecordingError(
                f"{first}: no frames to replay"
                + (" in the --start/--end window" if clipped_by_time else "")
            )
        rooms = self.model.labels
        if self.seen_labels and not self.seen_labels & set(rooms):
            raise UsageError(
                f"{first}: the log's rooms {sorted(self.seen_labels)} are none of the model's "
                f"rooms {list(rooms)}; was the model trained on another lab?"
            )
        figures = self.summary.figures()
        figures["truncated"] = [str(s.path) for s in self.statuses if s.truncated is not None]
        for sink in self.sinks[1:]:
            sink.finish(figures)
        skipped = sum(s.skipped for s in self.statuses)
        return ReplayReport(
            self.total, skipped, tuple(self.statuses), tuple(self.warnings), figures
        )


def _recording_settings(inputs: Sequence[ReplayInput]) -> dict[str, object]:
    """How each recording among ``inputs`` was read (its :class:`ImportConfig`, JSON
    values; None for a log), so that ``view`` reads its frames again as the replay did;
    nothing when every input is a log (results of logs are as they were)."""
    if not any(isinstance(x, RecordingInput) for x in inputs):
        return {}
    return {
        "recordings": [
            x.recording.config.settings() if isinstance(x, RecordingInput) else None for x in inputs
        ]
    }


def _check_log_read(status: LogStatus, image_topic: str) -> None:
    """Refuse a log that has messages but none on the image topic, images but no pose (a
    frame is both), damage before its first frame, and a log of whose frames too few decode
    (:func:`~streamplace.replay.inputs.check_decoded`)."""
    if status.messages and not status.images:
        hint = "" if image_topic != IMAGE_TOPIC else "; give its camera topic with --image-topic"
        raise RecordingError(f"{status.path}: no messages on the image topic {image_topic}{hint}")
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
