"""The events of a replay, as text lines on its timeline: a drive starting, a gap in the
log, a skipped frame, a run of rejected frames, and each room change of the filter.

Pure Python (no Rerun here): :class:`EventTracker` sees the frames in order and returns
the events each one completes. A rejection run is reported when it ends, at the time of
its first frame, so the line sits where the run starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from streamplace.replay.frames import UNKNOWN, FrameResult

Level = Literal["INFO", "WARN", "ERROR"]

#: A pause between two frames of a drive longer than this is a gap in the log (COLD frames
#: come about 0.2 s apart; its logs have gaps of up to minutes).
GAP_SECONDS = 1.0


@dataclass(frozen=True)
class Event:
    frame: int  #: the replay frame the event is shown at
    log_time_ns: int
    level: Level
    text: str


@dataclass
class _Run:
    first: FrameResult
    last: FrameResult
    count: int
    low: float
    high: float


class EventTracker:
    """Turns the frames of a replay, in order, into :class:`Event` lines."""

    def __init__(
        self, rooms: tuple[str, ...], threshold: float, gap_seconds: float = GAP_SECONDS
    ) -> None:
        self.rooms = rooms
        self.threshold = threshold
        self.gap_seconds = gap_seconds
        self._run: _Run | None = None
        self._filtered: int | None = None

    def name(self, index: int | None) -> str:
        if index is None:
            return "no label"
        if index == UNKNOWN or not 0 <= index < len(self.rooms):
            return "a room the model does not know"
        return self.rooms[index]

    def frame(self, r: FrameResult) -> list[Event]:
        out: list[Event] = []
        if r.new_drive:
            out += self.flush()
            self._filtered = None
            out.append(Event(r.frame, r.log_time_ns, "INFO", f"drive {r.sequence} starts"))
        elif r.gap_s > self.gap_seconds:
            out.append(
                Event(
                    r.frame,
                    r.log_time_ns,
                    "WARN",
                    f"gap in the log: {r.gap_s:.1f} s without frames before frame {r.frame}",
                )
            )
        if r.skipped is not None:
            out.append(
                Event(r.frame, r.log_time_ns, "ERROR", f"frame {r.frame} skipped: {r.skipped}")
            )
        rejected = r.posterior is not None and not r.accepted
        if rejected:
            assert r.posterior is not None
            top = float(r.posterior.max())
            if self._run is None:
                self._run = _Run(r, r, 1, top, top)
            else:
                run = self._run
                run.last, run.count = r, run.count + 1
                run.low, run.high = min(run.low, top), max(run.high, top)
        else:
            out += self.flush()
        if self._filtered is not None and r.filtered != self._filtered:
            wrong = r.truth is not None and r.truth != r.filtered
            out.append(
                Event(
                    r.frame,
                    r.log_time_ns,
                    "WARN" if wrong else "INFO",
                    f"filtered room {self.name(self._filtered)} -> {self.name(r.filtered)} "
                    f"at frame {r.frame}; truth {self.name(r.truth)}"
                    + (" (wrong)" if wrong else ""),
                )
            )
        self._filtered = r.filtered
        return out

    def flush(self) -> list[Event]:
        """The events still open (a rejection run at the end of a drive or of the replay)."""
        run, self._run = self._run, None
        if run is None:
            return []
        span = (
            f"frame {run.first.frame}"
            if run.count == 1
            else f"frames {run.first.frame}-{run.last.frame} ({run.count} frames)"
        )
        t = self.threshold
        conf = (
            _below(run.high, t) if run.count == 1 else f"{_below(run.low, t)}-{_below(run.high, t)}"
        )
        return [
            Event(
                run.first.frame,
                run.first.log_time_ns,
                "WARN",
                f"rejected {span}: max posterior {conf} < threshold {self.threshold:.2f}",
            )
        ]


def _below(confidence: float, threshold: float) -> str:
    """``confidence``, a rejected frame's (below ``threshold``), to two decimals, rounded
    down and never shown as the threshold itself (0.549 is "0.54 < threshold 0.55", not
    "0.55 < 0.55"; 1e-9 keeps 0.29 from reading as 0.28)."""
    shown = math.floor(confidence * 100 + 1e-9) / 100
    if shown >= threshold:
        shown = math.ceil(threshold * 100 - 1e-9) / 100 - 0.01
    return f"{shown:.2f}"
