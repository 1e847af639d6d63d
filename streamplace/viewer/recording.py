"""The Rerun recording of a replay: :class:`RerunSink`, a replay sink
(:class:`streamplace.replay.Sink`) that logs every frame.

Its parts: where the recording goes (:mod:`.stream`: the ``.rrd`` file, a viewer spawned
or reached), the static layout logged once at the start (:mod:`.scene`: styles, colours,
tracks, the floor plans of :attr:`ReplayInfo.metadata`), and here the per-frame logger.
Everything the viewer shows is keyed by message time on two timelines, ``frame`` and
``capture_time``; the per-frame values go out in columns (:mod:`.columns`), the path on the
map through :mod:`.trajectory`, the layout from :mod:`.blueprint` and the summary from
:mod:`.summary`. ``StateChange`` (unstable in Rerun 0.41) is used in :meth:`RerunSink.smoothed`
and the columns of :mod:`.columns` only.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from streamplace.classifier.features import local_normalize
from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.errors import StreamplaceWarning
from streamplace.replay.frames import UNKNOWN, FrameResult, LaggedResult, ReplayInfo, SmoothedResult
from streamplace.replay.outputs import ReplayOutputs
from streamplace.viewer import paths as P  # noqa: N812
from streamplace.viewer.blueprint import blueprint, route_bounds
from streamplace.viewer.colours import NO_LABEL, NOT_A_ROOM, REJECTED, SKIPPED, rgba
from streamplace.viewer.columns import COLUMN_FRAMES, Columns, set_time
from streamplace.viewer.events import Event, EventTracker
from streamplace.viewer.floorplan import Outline, floor_plans_of
from streamplace.viewer.outputs import RerunOutputs
from streamplace.viewer.scene import log_floor_plans, log_scene
from streamplace.viewer.stream import RerunStream, recording_id
from streamplace.viewer.summary import summary_markdown
from streamplace.viewer.trajectory import Trajectory

__all__ = ["RerunSink", "blueprint", "recording_id"]

_LEVELS = {
    "INFO": rr.TextLogLevel.INFO,
    "WARN": rr.TextLogLevel.WARN,
    "ERROR": rr.TextLogLevel.ERROR,
}


def _state(rooms: tuple[str, ...], index: int | None, *, none: str) -> str:
    """The state name of a decision: a room, or ``none`` for UNKNOWN."""
    if index is None:
        return NO_LABEL
    if index == UNKNOWN or not 0 <= index < len(rooms):
        return none
    return rooms[index]


def _tiny_pixels(tiny: NDArray[np.float32]) -> NDArray[np.uint8]:
    """The tiny image locally normalized, as the model saw it (thesis §3.3.2: mean 0, std
    1), in grey levels: +-3 std spans 0..255."""
    normalized = local_normalize(tiny.reshape(1, -1)).reshape(tiny.shape)
    out: NDArray[np.uint8] = np.clip(128.0 + 42.0 * normalized, 0, 255).astype(np.uint8)
    return out


class RerunSink:
    """A replay sink that logs to Rerun. Use as a context manager around the replay; the
    outputs are checked when it is made, before any frame."""

    def __init__(
        self,
        outputs: RerunOutputs,
        *,
        recording_name: str | None = None,
        on_warning: Callable[[str], None] | None = None,
    ) -> None:
        """The floor plans drawn are those of the replay info's metadata (a replay's, or
        ``view``'s of the logs it opened): no log is read again. ``on_warning`` hears each
        warning once (a damaged floor plan); without it, each is a
        :class:`~streamplace.errors.StreamplaceWarning`."""
        self.stream = RerunStream(outputs)
        self.outputs = outputs
        self.recording_name = recording_name
        self._rec: rr.RecordingStream | None = None
        self._rooms: tuple[str, ...] = ()
        self._threshold = REJECT_THRESHOLD
        self._events: EventTracker | None = None
        self._started_time = False
        self._last: tuple[int, int] | None = None
        self._info: ReplayInfo | None = None
        self._columns: Columns | None = None
        self._trajectory: Trajectory | None = None
        self._on_warning = on_warning
        self._said: set[str] = set()

    # context manager: the .rrd appears only when the replay finished
    def __enter__(self) -> RerunSink:
        self.stream.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stream.__exit__(*exc)

    def close(self) -> None:
        """Disconnect: writes the file's footer and flushes a viewer connection."""
        self.stream.close()

    @property
    def rec(self) -> rr.RecordingStream:
        assert self._rec is not None, "the replay has not started"
        return self._rec

    # ---------------------------------------------------------------- the Sink protocol

    def start(self, info: ReplayInfo) -> None:
        self._rooms = info.rooms
        self._info = info
        threshold = info.settings.get("threshold", REJECT_THRESHOLD)
        self._threshold = (
            float(threshold) if isinstance(threshold, (int, float)) else REJECT_THRESHOLD
        )
        self._events = EventTracker(info.rooms, self._threshold)
        self._rec = self.stream.open(info)
        # a file takes the per-frame values in columns of many frames (fast); a viewer
        # watching the replay gets every frame as it is replayed
        self._columns = Columns(self._rec, 1 if self.stream.live else COLUMN_FRAMES)
        self._trajectory = Trajectory(self._rec)
        name = self.recording_name or " + ".join(Path(p).name for p in info.logs)
        self.rec.send_recording_name(name)
        log_scene(self.rec, info.rooms, self._threshold)
        log_floor_plans(self.rec, self._floor_plans(info), info.rooms)

    def _floor_plans(self, info: ReplayInfo) -> list[Outline]:
        """The twin's floor plans the inputs hold, each distinct plan once, of their
        metadata as the replay read them (none when the info carries none). A damaged plan
        is not drawn and is said (:func:`~streamplace.viewer.floorplan.floor_plans_of`)."""
        if not info.metadata:
            return []
        return floor_plans_of(zip(info.logs, info.metadata, strict=True), self._warn)

    def _warn(self, text: str) -> None:
        """Say ``text`` once: to ``on_warning``, else as a StreamplaceWarning."""
        if text in self._said:
            return
        self._said.add(text)
        if self._on_warning is not None:
            self._on_warning(text)
        else:
            warnings.warn(StreamplaceWarning(text), stacklevel=2)

    def _time(self, frame: int, log_time_ns: int) -> None:
        set_time(self.rec, frame, log_time_ns)

    def frame(self, r: FrameResult) -> None:
        self.stream.check()  # a full disk stops the replay at once
        rec = self.rec
        rooms = self._rooms
        cols = self._columns
        assert cols is not None
        at = (r.frame, r.log_time_ns)
        if not self._started_time:
            rec.send_recording_start_time_nanos(r.log_time_ns)
            self._time(*at)
            rec.log(P.THRESHOLD, rr.Scalars(self._threshold))
            self._started_time = True
        self._last = at
        cols.add(P.CAMERA, at, r.jpeg)
        belief = _rounded(r.belief)
        cols.add(P.BELIEF_BARS, at, belief)
        cols.add(P.BELIEF_SERIES, at, belief)
        if r.posterior is not None:
            post = _rounded(r.posterior)
            cols.add(P.POSTERIOR_BARS, at, post)
            cols.add(P.POSTERIOR_SERIES, at, post)
            cols.add(P.CONFIDENCE, at, float(post.max()))
            cols.add(P.ENTROPY, at, _entropy(post))
        else:  # a skipped frame: no posterior (a gap in the series, no bars)
            cols.add(P.POSTERIOR_SERIES, at, np.full(len(rooms), math.nan))
            cols.add(P.CONFIDENCE, at, math.nan)
            cols.add(P.ENTROPY, at, math.nan)
            self._time(*at)
            rec.log(P.POSTERIOR_BARS, rr.Clear(recursive=False))
        skipped = SKIPPED if r.skipped is not None else None
        truth = NOT_A_ROOM if r.truth == UNKNOWN else _state(rooms, r.truth, none=NOT_A_ROOM)
        cols.add(P.track("truth"), at, truth)
        cols.add(P.track("per_frame"), at, _state(rooms, r.decision, none=skipped or REJECTED))
        cols.add(
            P.track("accepted"), at, _state(rooms, r.accepted_decision, none=skipped or REJECTED)
        )
        cols.add(P.track("filtered"), at, _state(rooms, r.filtered, none=REJECTED))
        self._time(*at)
        if r.tiny is not None:
            rec.log(P.TINY, rr.Image(_tiny_pixels(r.tiny), color_model="L"))
        else:
            rec.log(P.TINY, rr.Clear(recursive=False))
        self._map(r, at)
        assert self._events is not None
        self._log_events(self._events.frame(r))
        cols.flush_if_full()

    def _map(self, r: FrameResult, at: tuple[int, int]) -> None:
        point = (float(r.pose.x), -float(r.pose.y))  # the map's y points up, the view's down
        cls = int(r.filtered)
        assert self._trajectory is not None
        self._trajectory.add(point, cls, at, new_drive=r.new_drive)
        yaw = float(r.pose.yaw)
        assert self._columns is not None
        self._columns.add(P.POSE, at, (point, cls))
        self._columns.add(P.HEADING, at, (point, (0.9 * math.cos(yaw), -0.9 * math.sin(yaw)), cls))

    def _log_events(self, events: Sequence[Event]) -> None:
        rec = self.rec
        for event in events:
            self._time(event.frame, event.log_time_ns)
            rec.log(P.EVENTS, rr.TextLog(event.text, level=_LEVELS[event.level]))

    def lagged(self, r: LaggedResult) -> None:
        assert self._columns is not None
        state = _state(self._rooms, r.decision, none=REJECTED)
        self._columns.add(P.track("lagged"), (r.frame, r.log_time_ns), state)

    def smoothed(self, r: SmoothedResult) -> None:
        indexes = [
            rr.TimeColumn(P.FRAME_TIMELINE, sequence=r.indices),
            rr.TimeColumn(P.TIME_TIMELINE, timestamp=r.log_times_ns.astype("datetime64[ns]")),
        ]
        for name, values in (("smoothed", r.decisions), ("viterbi", r.viterbi)):
            states = [_state(self._rooms, int(v), none=REJECTED) for v in values]
            self.rec.send_columns(
                P.track(name), indexes=indexes, columns=rr.StateChange.columns(state=states)
            )

    def finish(self, summary: dict[str, object]) -> None:
        assert self._events is not None
        assert self._columns is not None
        assert self._trajectory is not None
        route = self._trajectory.route
        self._columns.flush()
        self._trajectory.log_piece()
        self._log_events(self._events.flush())
        if self._last is not None:
            # a static scalar is not drawn in a time series view: the threshold line runs
            # from the first frame to the last
            self._time(*self._last)
            self.rec.log(P.THRESHOLD, rr.Scalars(self._threshold))
        if route:
            self.rec.log(
                P.ROUTE,
                rr.LineStrips2D(
                    self._trajectory.drives(),
                    colors=rgba((90, 90, 90)),
                    radii=0.03,
                    draw_order=-1.0,
                ),
                static=True,
            )
        self.rec.log(
            P.SUMMARY,
            rr.TextDocument(summary_markdown(self._info, summary), media_type="text/markdown"),
            static=True,
        )
        # the layout, its map framed on the whole route (the viewer would frame the first
        # frames only); a live viewer got it at the start already, without the framing
        box = route_bounds(route) if route else None
        self.rec.send_blueprint(blueprint(self._rooms, bounds=box))
        self.close()


def _rounded(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """To 9 decimals, as the results log stores them: ``view`` then logs the same values."""
    return np.array([round(float(v), 9) for v in values], dtype=np.float64)


def _entropy(p: NDArray[np.float64]) -> float:
    """The posterior's entropy over log(rooms): 0 certain, 1 uniform."""
    q = p[p > 0]
    if len(p) < 2:
        return 0.0
    return float(-(q * np.log(q)).sum() / math.log(len(p)))


def open_rerun(outputs: ReplayOutputs, on_warning: Callable[[str], None] | None) -> RerunSink:
    """A replay's Rerun recording (its ``rrd``, ``spawn`` and ``connect``), as the sink the
    replay opens (:class:`~streamplace.replay.outputs.ReplayOutputs`'s ``open_rerun``)."""
    where = RerunOutputs(
        rrd=outputs.rrd, spawn=outputs.spawn, connect=outputs.connect, force=outputs.force
    )
    return RerunSink(where, on_warning=on_warning)
