"""The replay: every frame of some logs through the classifier, the rejection and the Bayes
filter, in log order, into sinks.

Map: :func:`replay` (prepare, read each input, the result; how it runs, beside what it
computes: :class:`ReplayRun`; where it writes: :class:`~.outputs.ReplayOutputs`); the
settings and the filter's
transition model and likelihood settings from the model file are in :mod:`.config`
(:class:`ReplayConfig`, :func:`transitions_for`), the loop over one input's frames in
:mod:`.reader` (the same whether the input is read here or by a worker of a parallel
replay, :mod:`.parallel`), the classifier's batches in :mod:`.classify`, the drive's filter
state in :mod:`.drive`,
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
   (its time gap and, where the log has odometry, the distance driven) and updates with the
   likelihood p_T(r | I_t) / p(r)^b: the posterior tempered by the model's calibrated
   temperature T (a rejected frame's by the model's ``rejected_temperature_factor`` times
   T: weak evidence; a model calibrated before it: none), divided by the class prior to its
   calibrated power b;
4. the fixed-lag smoother answers for the frames ``lag`` seconds back; at the end of each
   drive, with ``smooth``, forward-backward and Viterbi answer for the whole drive.

The belief resets at each drive (sequence) boundary. Frames are batched through the DBN
(each frame's posterior is the same alone or in a batch: the DBN and softmax act row by
row); so are the decisions, the rejection and the likelihoods (in fixed blocks, the same
for any batch). The filter runs frame by frame. Message time drives every computation;
with ``rate`` the wall clock only paces the output.

A replay reads each input once: the inputs are opened (their metadata read) once, in
the prepare step, and :class:`~.frames.ReplayInfo` hands every sink what it needs of them;
the digests of the inputs are read only when a sink states them (a results log, an
output or a caller's: :func:`~.frames.needs_digests`).

With ``jobs`` above 1 or a Dask scheduler (:class:`~.parallel.Parallel`), each input is read
by a worker and its answers are played into the sinks here, in log order, renumbered and
with the frame budget the serial replay gives it: every output is the serial replay's.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from streamplace.atomic import file_sha256, input_sha256
from streamplace.classifier.modelfile import load_model
from streamplace.errors import RecordingError, UsageError
from streamplace.replay.config import ReplayConfig
from streamplace.replay.drive import Pacer
from streamplace.replay.frames import (
    FrameResult,
    LaggedResult,
    ReplayInfo,
    Sink,
    SmoothedResult,
    needs_digests,
)
from streamplace.replay.inputs import check_distinct, check_rooms
from streamplace.replay.outputs import ReplayOutputs
from streamplace.replay.parallel import Parallel, Plan, Workers, portable
from streamplace.replay.reader import Recorded, Setup, read_input
from streamplace.replay.source import (
    Clip,
    LogStatus,
    RecordingInput,
    ReplayInput,
    input_path,
    opened_inputs,
)
from streamplace.replay.summary import Summary

__all__ = ["ReplayReport", "ReplayRun", "replay"]


@dataclass(frozen=True)
class ReplayReport:
    """What a replay did, beyond what its sinks received."""

    frames: int
    skipped: int  #: frames whose JPEG could not be decoded
    logs: tuple[LogStatus, ...]
    warnings: tuple[str, ...]
    #: the summary's figures (:class:`~.summary.Summary`), as every sink's ``finish`` got them
    figures: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class ReplayRun:
    """How a replay runs, which changes none of its answers: where its inputs are read, and
    who hears of it as it goes."""

    #: the inputs read here, one after another, or by workers (:mod:`.parallel`)
    parallel: Parallel = field(default_factory=Parallel)
    #: the caller's sinks get the frames' JPEG and tiny image; without, a parallel replay's
    #: frames come without them (``b""``, None), which no results log or summary needs. A
    #: Rerun output (:class:`~.outputs.ReplayOutputs`) gets them always
    images: bool = True
    on_frame: Callable[[FrameResult], None] | None = None  #: sees every result (a progress bar)
    on_warning: Callable[[str], None] | None = None  #: hears every warning line
    sleep: Callable[[float], None] = time.sleep  #: how ``rate`` holds frames back
    clock: Callable[[], float] = time.monotonic  #: the wall clock ``rate`` paces by


def replay(
    logs: Sequence[Path | ReplayInput],
    model_path: Path,
    sinks: Sequence[Sink],
    config: ReplayConfig | None = None,
    clip: Clip | None = None,
    *,
    outputs: ReplayOutputs | None = None,
    run: ReplayRun | None = None,
) -> ReplayReport:
    """Replay ``logs`` (in order) through the model at ``model_path`` into ``sinks`` and
    ``outputs``, in three steps: prepare (the paths checked, the outputs opened, the inputs,
    the model, the filter, every sink's ``start``), each input's drives (``frame``,
    ``lagged``, ``smoothed``), the result (the summary's figures, every sink's ``finish``
    with them, in the order given, the outputs closed: each file appears now).

    Each of ``logs`` is a streamplace log, a recording (read as ``config.recording`` says:
    None, its only image topic and no labels) or an input :func:`~.source.open_input`
    opened. Raises a :class:`~streamplace.errors.StreamplaceError` for a missing or
    unreadable log or model, a model whose rooms the log does not share, a log with no
    frames, every input :mod:`.inputs` refuses and every output :mod:`.outputs` refuses.
    ``config``: None is the defaults; ``run``: how it runs (None: here, one input after
    another, as fast as it can).
    """
    config = config or ReplayConfig()
    outputs = outputs or ReplayOutputs()
    run = run or ReplayRun()
    _check_paths(logs, model_path, config, outputs, run)
    with ExitStack() as stack:
        every = [*sinks, *outputs.open(stack, run.on_warning)]
        inputs = stack.enter_context(opened_inputs(logs, config.recording))
        digests = any(needs_digests(sink) for sink in every)  # a results log states them
        replaying = _Replay.prepare(inputs, model_path, every, config, clip or Clip(), run)
        replaying.start(digests)
        replaying.read(images=run.images or outputs.rerun)
        return replaying.result()


def _check_paths(
    logs: Sequence[Path | ReplayInput],
    model_path: Path,
    config: ReplayConfig,
    outputs: ReplayOutputs,
    run: ReplayRun,
) -> None:
    """Before any work: the settings that go together, the outputs' guard (no output is a
    log, the model or a recording's rooms), each log once."""
    if not logs:
        raise UsageError("give at least one log to replay")
    run.parallel.check(config)
    paths = [input_path(x) for x in logs]
    labels = config.recording.labels if config.recording is not None else None
    read = [*paths, model_path, *([labels] if labels is not None else [])]
    outputs.check(len(paths), read, config.smooth)
    check_distinct(paths)


def _torch_threads() -> int:
    import torch

    return int(torch.get_num_threads())


@dataclass
class _Replay:
    """One replay as it goes: what :func:`replay` prepared, and what it has met so far; the
    :class:`~.reader.Feed` of every input, read here or played from a worker's record."""

    inputs: Sequence[ReplayInput]
    model_path: Path
    model_sha256: str
    sinks: list[Sink]  #: the summary's first, then the caller's, then the outputs
    summary: Summary
    setup: Setup
    run: ReplayRun
    pace: Pacer  #: message time to the output's pace (``rate``)
    #: per input, the rooms the model does not know, said
    unknown_said: list[set[str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    statuses: list[LogStatus] = field(default_factory=list)
    total: int = 0
    seen_labels: set[str] = field(default_factory=set)

    # ---------------------------------------------------------------- the steps

    @staticmethod
    def prepare(
        inputs: Sequence[ReplayInput],
        model_path: Path,
        sinks: Sequence[Sink],
        config: ReplayConfig,
        clip: Clip,
        run: ReplayRun,
    ) -> _Replay:
        """The model, the filter and the settings; the inputs' rooms against the model's."""
        summary = Summary()
        setup = Setup.of(load_model(model_path), config, clip)
        replaying = _Replay(
            inputs=inputs,
            model_path=model_path,
            model_sha256=file_sha256(model_path),
            sinks=[summary, *sinks],
            summary=summary,
            setup=setup,
            run=run,
            pace=Pacer(config.rate, run.sleep, run.clock),
        )
        replaying.unknown_said = check_rooms(inputs, replaying.setup.model.labels, replaying.warn)
        return replaying

    def start(self, digests: bool) -> None:
        """Every sink started with the replay's info (``digests``: with the inputs')."""
        info = _info(self.inputs, self.setup, self.model_sha256, digests)
        for sink in self.sinks:
            sink.start(info)

    def read(self, images: bool) -> None:
        """Every input's drives, here or by the workers (``images``: the frames' JPEG and
        tiny image come back from them), until the frame budget is spent."""
        parallel = self.run.parallel
        if parallel.serial:
            self._each(None)
            return
        setup = self.setup
        plan = Plan(
            self.model_path, self.model_sha256, setup.config, setup.clip, images, _torch_threads()
        )
        sources = [portable(x) for x in self.inputs]
        with Workers(parallel, plan, sources, self.unknown_said) as pool:
            self._each(pool.recorded)

    def result(self) -> ReplayReport:
        """The summary's figures to every sink's ``finish``."""
        first = self.inputs[0].name
        if self.total == 0:
            clip = self.setup.clip
            raise RecordingError(
                f"{first}: no frames to replay"
                + (" in the {start}/{end} window" if clip.start or clip.end else ""),
                "start",
                "end",
            )
        rooms = self.setup.model.labels
        if self.seen_labels and not self.seen_labels & set(rooms):
            raise UsageError(
                f"{first}: the log's rooms {sorted(self.seen_labels)} are none of the model's "
                f"rooms {list(rooms)}; was the model trained on another lab?"
            )
        figures = self.summary.figures()
        figures["truncated"] = [str(s.path) for s in self.statuses if s.truncated is not None]
        figures["filter"] = self.setup.likelihood.as_dict()
        loc = self.setup.config.localization
        figures["localization"] = {
            "settings": None if loc is None else loc.as_dict(),
            "maps": [m.lab for m in self.setup.model.place_maps],
            "drives": [d for s in self.statuses for d in s.localized],
        }
        for sink in self.sinks[1:]:
            sink.finish(figures)
        skipped = sum(s.skipped for s in self.statuses)
        return ReplayReport(
            self.total, skipped, tuple(self.statuses), tuple(self.warnings), figures
        )

    def _each(self, recorded: Callable[[int, int | None], Recorded] | None) -> None:
        """Replay the frames of each input: read here, or (``recorded``) as a worker read
        them with the same frame budget; none after the input that spent it."""
        for number, source in enumerate(self.inputs):
            status = LogStatus(Path(source.name))
            self.statuses.append(status)
            max_frames = self.setup.clip.max_frames
            budget = None if max_frames is None else max_frames - self.total
            if budget is not None and budget <= 0:
                return
            if recorded is None:
                unknown = self.unknown_said[number]
                read_input(
                    self.setup,
                    number,
                    source,
                    status,
                    self,
                    first=self.total,
                    budget=budget,
                    unknown=unknown,
                )
            else:
                done = recorded(number, budget)
                self.statuses[-1] = done.status
                done.play(self, self.total)

    # ---------------------------------------------------------------- the Feed

    def warn(self, text: str) -> None:
        self.warnings.append(text)
        if self.run.on_warning is not None:
            self.run.on_warning(text)

    def frame(self, result: FrameResult, lagged: Sequence[LaggedResult]) -> None:
        self.pace.wait(result.log_time_ns)
        for sink in self.sinks:
            sink.frame(result)
            for done in lagged:
                sink.lagged(done)
        if self.run.on_frame is not None:
            self.run.on_frame(result)
        if result.truth_label is not None:
            self.seen_labels.add(result.truth_label)
        self.total += 1

    def drive_end(self, lagged: Sequence[LaggedResult], smoothed: SmoothedResult | None) -> None:
        for sink in self.sinks:
            for result in lagged:
                sink.lagged(result)
            if smoothed is not None:
                sink.smoothed(smoothed)


def _info(
    inputs: Sequence[ReplayInput], setup: Setup, model_sha256: str, digests: bool
) -> ReplayInfo:
    """What the sinks are told of the replay: the inputs (their metadata, where each drive
    starts and, with ``digests``, the SHA-256 of each), the model's rooms and digest, and
    the settings, as the results log states them."""
    lik = setup.likelihood
    obs = lik.observation
    counts = [source.frames_stated for source in inputs]
    return ReplayInfo(
        logs=tuple(source.name for source in inputs),
        rooms=setup.model.labels,
        model_sha256=model_sha256,
        settings={
            **setup.config.settings(),
            "temperature_used": lik.temperature,
            "prior_exponent_used": lik.prior_exponent,
            "rejected_temperature_factor_used": lik.rejected_factor,
            "observation_model_used": obs.name,
            "observation_parameters_used": obs.parameters(),
            **_recording_settings(inputs),
        },
        frames=sum(c for c in counts if c is not None) if None not in counts else None,
        log_sha256=tuple(_sha256(Path(x.name)) for x in inputs) if digests else (),
        metadata=tuple(source.metadata for source in inputs),
        starts=tuple(source.drive_start() for source in inputs),
    )


def _sha256(path: Path) -> str:
    """An input's digest, for view to know it again; "" when it cannot be read (reading
    its frames says why)."""
    try:
        return input_sha256(path)
    except OSError:
        return ""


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
