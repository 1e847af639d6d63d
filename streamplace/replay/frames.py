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

Every time is message time (the log's ``log_time``, ns): a replay never reads the clock.
Room indices refer to :attr:`ReplayInfo.rooms`; :data:`UNKNOWN` (-1) is a rejected frame's
decision or a room the model does not know.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from streamplace.classifier.scoring import UNKNOWN
from streamplace.cold import Pose

__all__ = ["UNKNOWN", "FrameResult", "LaggedResult", "ReplayInfo", "Sink", "SmoothedResult"]


@dataclass(frozen=True)
class ReplayInfo:
    """What a replay runs with: sent to every sink before the first frame."""

    logs: tuple[str, ...]  #: the input logs, in order
    rooms: tuple[str, ...]  #: the model's label set, in posterior order
    model_sha256: str  #: digest of the model file's bytes
    settings: dict[str, object]  #: the filter settings (JSON values)
    frames: int | None  #: frames the logs hold, when their metadata says so
    #: digest of each input log's bytes, as a results log states them (empty: unknown; a
    #: replay leaves it empty, the results writer hashes the logs itself)
    log_sha256: tuple[str, ...] = ()
    #: each input's metadata records, as the replay read them (a recording's: none), so
    #: that no sink reads an input again (empty: not known, e.g. a view of old results)
    metadata: tuple[list[tuple[str, dict[str, str]]], ...] = ()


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
    """Receives a replay as it happens (see the module docstring for the order)."""

    def start(self, info: ReplayInfo) -> None: ...

    def frame(self, result: FrameResult) -> None: ...

    def lagged(self, result: LaggedResult) -> None: ...

    def smoothed(self, result: SmoothedResult) -> None: ...

    def finish(self, summary: dict[str, object]) -> None: ...
