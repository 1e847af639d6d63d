"""The Rerun recording of a replay: :class:`RerunSink`, a replay sink
(:class:`streamplace.replay.Sink`) that logs every frame to a :class:`rerun.RecordingStream`
(never the global one).

The recording goes to an ``.rrd`` file (atomic: a temporary file renamed into place after
``disconnect`` wrote its footer; Rerun writes it through :mod:`.rrdpipe`, so that a full
disk is one line naming the file), to a viewer it spawns, or to a running viewer by URL
(:mod:`.outputs`). Everything the viewer shows is keyed by message time on two timelines,
``frame`` and ``capture_time``; Rerun's own ``log_time``/``log_tick`` are off, and the
recording id is derived from the inputs (:func:`recording_id`), so the same replay gives
the same data. The sink logs the static styles, the floor plans and each frame; the
per-frame values go out in columns (:mod:`.columns`), the path on the map through
:mod:`.trajectory`, the layout from :mod:`.blueprint` and the summary from :mod:`.summary`.

``StateChange`` and ``StateConfiguration`` are marked unstable in Rerun 0.41; the viewer
uses them in :meth:`RerunSink._tracks_static`, :meth:`RerunSink.smoothed` and the columns
of :mod:`.columns` only.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import IO, Any

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from streamplace.atomic import atomic_file
from streamplace.classifier.features import local_normalize
from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.errors import StreamplaceWarning, UsageError
from streamplace.replay.frames import UNKNOWN, FrameResult, LaggedResult, ReplayInfo, SmoothedResult
from streamplace.viewer import paths as P  # noqa: N812
from streamplace.viewer.blueprint import blueprint, route_bounds
from streamplace.viewer.colours import (
    NO_LABEL,
    NON_ROOM_COLOURS,
    NOT_A_ROOM,
    REJECTED,
    SKIPPED,
    rgba,
    room_colour,
    state_colours,
)
from streamplace.viewer.columns import COLUMN_FRAMES, Columns, set_time
from streamplace.viewer.events import Event, EventTracker
from streamplace.viewer.floorplan import floor_plans_of, read_floor_plans
from streamplace.viewer.outputs import DEFAULT_PORT, RerunOutputs, viewer_executable
from streamplace.viewer.rrdpipe import RrdPipe
from streamplace.viewer.summary import summary_markdown
from streamplace.viewer.trajectory import Trajectory

APPLICATION_ID = "streamplace"
_LEVELS = {
    "INFO": rr.TextLogLevel.INFO,
    "WARN": rr.TextLogLevel.WARN,
    "ERROR": rr.TextLogLevel.ERROR,
}


def recording_id(info: ReplayInfo) -> str:
    """A recording id derived from the inputs (log names, model digest, settings): the
    same replay, or its ``view``, gives the same id."""
    doc = {
        "logs": [Path(p).name for p in info.logs],
        "model": info.model_sha256,
        "rooms": list(info.rooms),
        "settings": info.settings,
    }
    digest = hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()
    return f"streamplace-{digest[:32]}"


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
        logs: Sequence[Path] | None = None,
        on_warning: Callable[[str], None] | None = None,
    ) -> None:
        """``logs``: where the input logs are read (their floor plans), when not at the
        paths the replay info names (``view`` finds them beside the results, or is given
        them). ``on_warning`` hears each warning once (a damaged floor plan); without it,
        each is a :class:`~streamplace.errors.StreamplaceWarning`."""
        if not outputs.any:
            raise UsageError("give a Rerun output: --rrd FILE, --spawn or --connect URL")
        outputs.check()
        self.outputs = outputs
        self.recording_name = recording_name
        self._stack = ExitStack()
        self._stream: IO[bytes] | None = None
        self._buffer: Any = None
        self._pipe: RrdPipe | None = None
        self._rec: rr.RecordingStream | None = None
        self._rooms: tuple[str, ...] = ()
        self._threshold = REJECT_THRESHOLD
        self._events: EventTracker | None = None
        self._started_time = False
        self._closed = False
        self._last: tuple[int, int] | None = None
        self._info: ReplayInfo | None = None
        self._columns: Columns | None = None
        self._trajectory: Trajectory | None = None
        self._logs = None if logs is None else tuple(Path(p) for p in logs)
        self._on_warning = on_warning
        self._said: set[str] = set()

    # context manager: the .rrd appears only when the replay finished
    def __enter__(self) -> RerunSink:
        if self.outputs.rrd is not None:
            self._stream = self._stack.enter_context(atomic_file(self.outputs.rrd))
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.close()
        finally:
            self._stack.__exit__(*exc)  # type: ignore[arg-type]

    def close(self) -> None:
        """Disconnect: writes the file's footer and flushes a viewer connection."""
        if self._closed:
            return
        self._closed = True
        if self._rec is not None:
            self._rec.flush()
            self._rec.disconnect()
            if self._pipe is not None:  # a failed write of the .rrd raises here
                self._pipe.close()
            if self._buffer is not None and self._stream is not None:
                data = self._buffer.read(flush=True)
                if data:
                    self._stream.write(data)

    @property
    def rec(self) -> rr.RecordingStream:
        assert self._rec is not None, "the replay has not started"
        return self._rec

    def _open(self, info: ReplayInfo) -> rr.RecordingStream:
        rec = rr.RecordingStream(
            APPLICATION_ID, recording_id=recording_id(info), send_properties=False
        )
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        sinks: list[Any] = []
        if self._stream is not None:
            if Path("/proc/self/fd").is_dir():  # into the temporary file through a pipe
                assert self.outputs.rrd is not None
                self._pipe = RrdPipe(self._stream, self.outputs.rrd)
                sinks.append(rr.FileSink(self._pipe.sink_path))
            else:  # elsewhere: buffer in memory, written at the end
                self._buffer = rr.binary_stream(recording=rec)
        if self.outputs.spawn:
            exe = viewer_executable()
            rr.spawn(port=DEFAULT_PORT, connect=False, executable_path=exe, recording=rec)
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"))
        if self.outputs.connect is not None:
            sinks.append(rr.GrpcSink(self.outputs.connect))
        # a viewer watching gets the layout now; a file only at the end, with the map framed
        live = blueprint(info.rooms) if self.outputs.spawn or self.outputs.connect else None
        if self._buffer is None:
            rec.set_sinks(*sinks, default_blueprint=live)
        elif sinks:
            raise UsageError("--rrd with a viewer needs /proc on this system; use one output")
        return rec

    # ---------------------------------------------------------------- the Sink protocol

    def start(self, info: ReplayInfo) -> None:
        self._rooms = info.rooms
        self._info = info
        threshold = info.settings.get("threshold", REJECT_THRESHOLD)
        self._threshold = (
            float(threshold) if isinstance(threshold, (int, float)) else REJECT_THRESHOLD
        )
        self._events = EventTracker(info.rooms, self._threshold)
        self._rec = self._open(info)
        # a file takes the per-frame values in columns of many frames (fast); a viewer
        # watching the replay gets every frame as it is replayed
        live = self.outputs.spawn or self.outputs.connect is not None
        self._columns = Columns(self._rec, 1 if live else COLUMN_FRAMES)
        self._trajectory = Trajectory(self._rec)
        self._static_styles()
        name = self.recording_name or " + ".join(Path(p).name for p in info.logs)
        self.rec.send_recording_name(name)
        self._log_static(info)

    def _log_static(self, info: ReplayInfo) -> None:
        rec = self.rec
        rooms = info.rooms
        n = len(rooms)
        extra = [REJECTED, SKIPPED, NOT_A_ROOM, NO_LABEL]
        rec.log(
            "/",
            rr.AnnotationContext(
                [(i, room, room_colour(i)) for i, room in enumerate(rooms)]
                + [(n + k, name, NON_ROOM_COLOURS[name]) for k, name in enumerate(extra)]
            ),
            static=True,
        )
        self._tracks_static(rooms)
        colours = np.array([rgba(room_colour(i)) for i in range(n)], dtype=np.uint32)
        for path in (P.POSTERIOR_SERIES, P.BELIEF_SERIES):
            rec.log(
                path, rr.SeriesLines(names=list(rooms), colors=colours, widths=2.0), static=True
            )
        rec.log(
            P.CONFIDENCE,
            rr.SeriesLines(names="max posterior", colors=rgba((235, 235, 235)), widths=1.5),
            static=True,
        )
        rec.log(
            P.ENTROPY,
            rr.SeriesLines(names="entropy / log(rooms)", colors=rgba((120, 120, 220)), widths=1.0),
            static=True,
        )
        rec.log(
            P.THRESHOLD,
            rr.SeriesLines(
                names=f"rejection threshold {self._threshold:.2f}",
                colors=rgba((220, 30, 30)),
                widths=1.5,
            ),
            static=True,
        )
        self._floor_plans(info)

    def _floor_plans(self, info: ReplayInfo) -> None:
        """The twin's floor plans the input logs hold (walls and room names), static, under
        the trajectory; each distinct plan once. A damaged plan is not drawn and is said
        (:func:`~streamplace.viewer.floorplan.read_floor_plans`)."""
        index = {room: i for i, room in enumerate(info.rooms)}
        if self._logs is None and info.metadata:  # as the replay read them
            plans = floor_plans_of(zip(info.logs, info.metadata, strict=True), self._warn)
        else:
            logs = self._logs if self._logs is not None else tuple(Path(p) for p in info.logs)
            plans = read_floor_plans(logs, self._warn)
        for k, plan in enumerate(plans):
            path = f"{P.FLOOR_PLAN}/{k}"
            self.rec.log(
                f"{path}/walls",
                rr.LineStrips2D(
                    list(plan.walls), colors=rgba((170, 170, 170)), radii=0.05, draw_order=-2.0
                ),
                static=True,
            )
            self.rec.log(
                f"{path}/rooms",
                rr.Points2D(
                    [xy for _, xy in plan.names],
                    labels=[label for label, _ in plan.names],
                    class_ids=[index.get(room, 0) for room in plan.rooms()],
                    radii=0.01,
                    show_labels=True,
                ),
                static=True,
            )

    def _warn(self, text: str) -> None:
        """Say ``text`` once: to ``on_warning``, else as a StreamplaceWarning."""
        if text in self._said:
            return
        self._said.add(text)
        if self._on_warning is not None:
            self._on_warning(text)
        else:
            warnings.warn(StreamplaceWarning(text), stacklevel=2)

    def _static_styles(self) -> None:
        """The pose's and heading's sizes, once: the per-frame rows hold positions only."""
        self.rec.log(P.POSE, rr.Points2D.from_fields(radii=0.3, show_labels=False), static=True)
        self.rec.log(P.HEADING, rr.Arrows2D.from_fields(radii=0.08, show_labels=False), static=True)

    def _tracks_static(self, rooms: tuple[str, ...]) -> None:
        """Each track's StateConfiguration (unstable in Rerun 0.41): a room's colour is
        the same on every track, and in every other view."""
        states = state_colours(rooms)
        config = rr.StateConfiguration(
            values=list(states),
            labels=list(states),
            colors=np.array([rgba(c) for c in states.values()], dtype=np.uint32),
        )
        for name in P.TRACK_NAMES:
            self.rec.log(P.track(name), config, static=True)

    def _time(self, frame: int, log_time_ns: int) -> None:
        set_time(self.rec, frame, log_time_ns)

    def frame(self, r: FrameResult) -> None:
        if self._pipe is not None:  # a full disk stops the replay at once
            self._pipe.check()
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
