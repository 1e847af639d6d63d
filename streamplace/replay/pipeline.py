"""The replay: every frame of some logs through the classifier, the rejection and the Bayes
filter, in log order, into sinks.

Map: :func:`replay` (prepare, read each input, the result); the settings and the filter's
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

With ``jobs`` above 1 or a Dask scheduler (:class:`~.parallel.Parallel`), each input is read
by a worker and its answers are played into the sinks here, in log order, renumbered and
with the frame budget the serial replay gives it: every output is the serial replay's.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from streamplace.atomic import file_sha256
from streamplace.classifier.modelfile import load_model
from streamplace.errors import RecordingError, UsageError
from streamplace.replay.config import ReplayConfig, TransitionKind, transitions_for
from streamplace.replay.drive import Pacer
from streamplace.replay.frames import FrameResult, LaggedResult, ReplayInfo, Sink, SmoothedResult
from streamplace.replay.inputs import check_distinct, check_rooms
from streamplace.replay.parallel import Parallel, Plan, Workers, portable
from streamplace.replay.reader import Recorded, Setup, read_input
from streamplace.replay.source import (
    Clip,
    LogStatus,
    RecordingInput,
    ReplayInput,
    input_path,
    open_input,
)
from streamplace.replay.summary import Summary

__all__ = [
    "Parallel",
    "ReplayConfig",
    "ReplayReport",
    "TransitionKind",
    "replay",
    "transitions_for",
]


@dataclass(frozen=True)
class ReplayReport:
    """What a replay did, beyond what its sinks received."""

    frames: int
    skipped: int  #: frames whose JPEG could not be decoded
    logs: tuple[LogStatus, ...]
    warnings: tuple[str, ...]
    #: the summary's figures (:class:`~.summary.Summary`), as every sink's ``finish`` got them
    figures: dict[str, object] = field(default_factory=dict)


def replay(
    logs: Sequence[Path | ReplayInput],
    model_path: Path,
    sinks: Sequence[Sink],
    config: ReplayConfig | None = None,
    clip: Clip | None = None,
    *,
    on_frame: Callable[[FrameResult], None] | None = None,
    on_warning: Callable[[str], None] | None = None,
    sleep: Callable[[float], None] = time.sleep,
    clock: Callable[[], float] = time.monotonic,
    parallel: Parallel | None = None,
    images: bool = True,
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
    ``on_warning`` every warning line. ``config``: None is the defaults. ``parallel``: the
    inputs read by workers (:mod:`.parallel`; None: here, one after another); then without
    ``images`` the sinks get the frames without their JPEG (``b""``) and tiny image (None),
    which no results log or summary needs.
    """
    if not logs:
        raise UsageError("give at least one log to replay")
    config = config or ReplayConfig()
    parallel = parallel or Parallel()
    parallel.check(config)
    check_distinct([input_path(x) for x in logs])
    inputs: list[ReplayInput] = []
    try:
        for x in logs:
            inputs.append(open_input(x))
        pace = Pacer(config.rate, sleep, clock)
        run = _Run.prepare(
            inputs, model_path, sinks, config, clip or Clip(), pace, on_frame, on_warning
        )
        if parallel.serial:
            for number, source in enumerate(inputs):
                if not run.read(number, source):
                    break
            return run.result()
        plan = Plan(
            model_path,
            run.model_sha256,
            config,
            run.setup.clip,
            images,
            _torch_threads(),
        )
        with Workers(parallel, plan, [portable(x) for x in inputs], run.unknown_said) as pool:
            for number, source in enumerate(inputs):
                if not run.read(number, source, pool.recorded):
                    break
            return run.result()
    finally:
        for source in inputs:  # a recording is open until read: one never read is closed
            source.close()


def _torch_threads() -> int:
    import torch

    return int(torch.get_num_threads())


@dataclass
class _Run:
    """One replay as it goes: what :func:`replay` prepared, and what it has met so far; the
    :class:`~.reader.Feed` of every input, read here or played from a worker's record."""

    inputs: Sequence[ReplayInput]
    sinks: list[Sink]  #: the summary's first, then the caller's
    summary: Summary
    setup: Setup
    model_sha256: str
    pace: Pacer  #: message time to the output's pace (``rate``)
    on_frame: Callable[[FrameResult], None] | None = None
    on_warning: Callable[[str], None] | None = None
    #: per input, the rooms the model does not know, said
    unknown_said: list[set[str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    statuses: list[LogStatus] = field(default_factory=list)
    total: int = 0
    seen_labels: set[str] = field(default_factory=set)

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
        setup = Setup.of(load_model(model_path), config, clip)
        lik = setup.likelihood
        obs = lik.observation
        counts = [source.frames_stated for source in inputs]
        digest = file_sha256(model_path)
        info = ReplayInfo(
            logs=tuple(source.name for source in inputs),
            rooms=setup.model.labels,
            model_sha256=digest,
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
            setup=setup,
            model_sha256=digest,
            pace=pace,
            on_frame=on_frame,
            on_warning=on_warning,
        )
        run.unknown_said = check_rooms(inputs, setup.model.labels, run.warn)
        for sink in run.sinks:
            sink.start(info)
        return run

    # ---------------------------------------------------------------- the Feed

    def warn(self, text: str) -> None:
        self.warnings.append(text)
        if self.on_warning is not None:
            self.on_warning(text)

    def frame(self, result: FrameResult, lagged: Sequence[LaggedResult]) -> None:
        self.pace.wait(result.log_time_ns)
        for sink in self.sinks:
            sink.frame(result)
            for done in lagged:
                sink.lagged(done)
        if self.on_frame is not None:
            self.on_frame(result)
        if result.truth_label is not None:
            self.seen_labels.add(result.truth_label)
        self.total += 1

    def drive_end(self, lagged: Sequence[LaggedResult], smoothed: SmoothedResult | None) -> None:
        for sink in self.sinks:
            for result in lagged:
                sink.lagged(result)
            if smoothed is not None:
                sink.smoothed(smoothed)

    # ---------------------------------------------------------------- the steps

    def read(
        self,
        number: int,
        source: ReplayInput,
        recorded: Callable[[int, int | None], Recorded] | None = None,
    ) -> bool:
        """Replay the frames of input ``number``: read here, or (``recorded``) as a worker
        read them with the same frame budget. False when the frame budget was spent before
        it (no input after it is read either)."""
        status = LogStatus(Path(source.name))
        self.statuses.append(status)
        max_frames = self.setup.clip.max_frames
        budget = None if max_frames is None else max_frames - self.total
        if budget is not None and budget <= 0:
            return False
        if recorded is None:
            read_input(
                self.setup,
                number,
                source,
                status,
                self,
                first=self.total,
                budget=budget,
                unknown=self.unknown_said[number],
            )
        else:
            done = recorded(number, budget)
            self.statuses[-1] = done.status
            done.play(self, self.total)
        return True

    def result(self) -> ReplayReport:
        """The summary's figures to every sink's ``finish``."""
        first = self.inputs[0].name
        if self.total == 0:
            clip = self.setup.clip
            raise RecordingError(
                f"{first}: no frames to replay"
                + (" in the --start/--end window" if clip.start or clip.end else "")
            )
        rooms = self.setup.model.labels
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
