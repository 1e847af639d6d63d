"""What a replay produces, frame by frame, and the sinks that receive it.

The contract between the replay (:mod:`streamplace.replay.pipeline`) and its outputs (the
results MCAP, the JSON summary, the Rerun timeline):

- :meth:`Sink.start` once, with the rooms and settings;
- :meth:`Sink.frame` once per frame of the log, in log order, as soon as the frame's
  per-frame and filtered answers are known (:class:`FrameResult`);
- :meth:`Sink.lagged` once per frame, later: the fixed-lag smoother's answer, which needs the
  frames up to ``lag`` seconds after it;
- :meth:`Sink.smoothed` once per drive (sequence), at its end, when ``--smooth`` is on:
  forward-backward marginals and the Viterbi room sequence;
- :meth:`Sink.finish` once, with the summary.

:func:`~streamplace.replay.pipeline.replay` makes every one of these calls (a sink that
writes a file is opened and closed around them by its caller, or by the replay for the
outputs it is given, :mod:`.outputs`). :class:`ReplayInfo` carries everything a sink needs
of the inputs (their names, metadata records, digests and where each drive starts), so that
no sink reads an input again. A :class:`FrameResult` is made by :func:`frame_result`, from
the log's frame and what the replay answered for it (:class:`FrameAnswers`): the replay's
reader and ``view`` (which reads the answers back from a results log) both build it so.

Every time is message time (the log's ``log_time``, ns): a replay never reads the clock.
Room indices refer to :attr:`ReplayInfo.rooms`; :data:`UNKNOWN` (-1) is a rejected frame's
decision or a room the model does not know.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from streamplace.classifier.scoring import UNKNOWN
from streamplace.cold import Pose

if TYPE_CHECKING:
    from streamplace.logs import LogFrame

__all__ = [
    "UNKNOWN",
    "DriveStart",
    "FrameAnswers",
    "FrameResult",
    "LaggedResult",
    "ReplayInfo",
    "Sink",
    "SmoothedResult",
    "frame_result",
]

#: An input's metadata records, (name, fields), as the log holds them.
Metadata = list[tuple[str, dict[str, str]]]


class DriveStart(NamedTuple):
    """Where an input's drive starts, for the rooms written of it (``--rooms-out``)."""

    start_ns: int | None  #: its recording's first message (None: the drive's first frame)
    part: str  #: the COLD part of its sequence (``A`` of ``CR-A``), "" when not one


@dataclass(frozen=True)
class ReplayInfo:
    """What a replay runs with: sent to every sink before the first frame."""

    logs: tuple[str, ...]  #: the input logs, in order
    rooms: tuple[str, ...]  #: the model's label set, in posterior order
    model_sha256: str  #: digest of the model file's bytes
    settings: dict[str, object]  #: the filter settings (JSON values)
    frames: int | None  #: frames the logs hold, when their metadata says so
    #: digest of each input's bytes (:func:`~streamplace.atomic.input_sha256`), as a
    #: results log states them; a replay reads them only for a sink that records them (the
    #: results log). Empty, or "" for one: unknown
    log_sha256: tuple[str, ...] = ()
    #: each input's metadata records, as the replay read them (a recording's: none), so
    #: that no sink reads an input again (empty: not known, e.g. a view of old results)
    metadata: tuple[Metadata, ...] = ()
    #: where each input's drive starts (empty: not known)
    starts: tuple[DriveStart, ...] = ()


class FrameResult(NamedTuple):
    """Everything known about one frame when it is replayed."""

    frame: int  #: frame index in the replay, from 0 over all logs
    log: int  #: which input log (index into ReplayInfo.logs)
    log_index: int  #: frame index in its log (the MCAP message sequence)
    log_time_ns: int  #: capture time
    sequence: str  #: "<lab>/<sequence>": the drive; the belief resets when it changes
    new_drive: bool  #: the first frame of a drive (belief reset)
    gap_s: float  #: seconds since the previous frame of the drive (0 at a reset)
    jpeg: bytes  #: the original JPEG bytes
    tiny: NDArray[np.float32] | None  #: the (24, 32) tiny image the model saw, 0..255
    pose: Pose  #: localization pose (map frame)
    moved_m: float | None  #: odometry distance since the previous frame, when known
    posterior: NDArray[np.float64] | None  #: p(room | image), None for a skipped frame
    accepted: bool  #: max posterior >= the threshold (False for a skipped frame)
    decision: int  #: argmax of the posterior, UNKNOWN when skipped
    accepted_decision: int  #: decision if accepted, else UNKNOWN
    belief: NDArray[np.float64]  #: the filtered belief after this frame
    filtered: int  #: argmax of the belief
    truth: int | None  #: index of the true room (UNKNOWN if not a model room), None: no label
    truth_label: str | None  #: the true room's name, None without a label
    skipped: str | None  #: why the frame could not be classified (a corrupt JPEG), or None


class FrameAnswers(NamedTuple):
    """What a replay answered for one frame: a :class:`FrameResult` less what the log's
    frame holds itself (see there)."""

    new_drive: bool
    gap_s: float
    tiny: NDArray[np.float32] | None
    moved_m: float | None
    posterior: NDArray[np.float64] | None
    accepted: bool
    decision: int
    accepted_decision: int
    belief: NDArray[np.float64]
    filtered: int
    truth: int | None
    skipped: str | None


def frame_result(frame: LogFrame, index: int, log: int, answers: FrameAnswers) -> FrameResult:
    """The result of ``frame``, frame ``index`` of the replay and of input ``log``: its
    place in the log, its time, drive, image, pose and label, with the ``answers``."""
    return FrameResult(
        frame=index,
        log=log,
        log_index=frame.index,
        log_time_ns=frame.log_time_ns,
        sequence=frame.sequence,
        jpeg=frame.jpeg,
        pose=frame.pose,
        truth_label=frame.label.room if frame.label is not None else None,
        **answers._asdict(),
    )


class LaggedResult(NamedTuple):
    """The fixed-lag smoother's answer for one frame (thesis eq. 2.7, smoothed over lag s)."""

    frame: int  #: the replay frame index
    log_time_ns: int
    belief: NDArray[np.float64]
    decision: int


class SmoothedResult(NamedTuple):
    """Offline answers for one whole drive: forward-backward marginals and Viterbi."""

    sequence: str
    indices: NDArray[np.int64]  #: replay frame indices of the drive, in order
    log_times_ns: NDArray[np.int64]
    beliefs: NDArray[np.float64]  #: (N, R) smoothed marginals
    decisions: NDArray[np.int64]  #: argmax of the marginals
    viterbi: NDArray[np.int64]  #: the most probable room sequence


class Sink(Protocol):
    """Receives a replay as it happens (see the module docstring for the order).

    A sink that states the inputs' digests (a results log: :class:`~.results.ResultsWriter`)
    says so with a true ``needs_digests`` attribute (:func:`needs_digests`); the replay
    reads them only then (:attr:`ReplayInfo.log_sha256`), for every sink."""

    def start(self, info: ReplayInfo) -> None: ...

    def frame(self, result: FrameResult) -> None: ...

    def lagged(self, result: LaggedResult) -> None: ...

    def smoothed(self, result: SmoothedResult) -> None: ...

    def finish(self, summary: dict[str, object]) -> None: ...


def needs_digests(sink: Sink) -> bool:
    """Whether ``sink`` states the inputs' digests: its ``needs_digests`` attribute, False
    when it has none (a sink of the protocol's five methods only)."""
    return bool(getattr(sink, "needs_digests", False))
