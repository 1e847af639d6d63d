"""The Rerun recording of a replay: the one module of streamplace that imports ``rerun``.

:class:`RerunSink` is a replay sink (:class:`streamplace.replay.Sink`) that logs every
frame to a :class:`rerun.RecordingStream` (never the global one): to an ``.rrd`` file
(atomic: a temporary file renamed into place after ``disconnect`` wrote its footer), to a
viewer it spawns, or to a running viewer by URL. :func:`blueprint` is the default layout
sent with the recording. Everything the viewer shows is keyed by message time on two
timelines, ``frame`` and ``capture_time``; Rerun's own ``log_time``/``log_tick`` are off,
and the recording id is derived from the inputs, so the same replay gives the same data.

``StateChange`` and ``StateConfiguration`` are marked unstable in Rerun 0.41; they are used
here only (:meth:`RerunSink._tracks_static`, :meth:`RerunSink._state`).

Size: over 400 lines because every call into ``rerun`` (an unstable API in 0.41:
``StateChange``, ``StateConfiguration``, column sends) is kept in this one module, so that
an upgrade of rerun touches one file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import socket
import sys
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any
from urllib.parse import urlparse

import numpy as np
import pyarrow as pa  # type: ignore[import-untyped]  # comes with rerun-sdk
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

from streamplace.atomic import atomic_file, check_output
from streamplace.classifier.features import local_normalize
from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.cold import PlaceLabel
from streamplace.errors import StreamplaceError, UsageError
from streamplace.logs import FLOORPLAN_METADATA, read_metadata
from streamplace.replay.frames import UNKNOWN, FrameResult, LaggedResult, ReplayInfo, SmoothedResult
from streamplace.viewer import paths as P  # noqa: N812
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
from streamplace.viewer.events import Event, EventTracker

APPLICATION_ID = "streamplace"
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"
DEFAULT_PORT = 9876
_LEVELS = {
    "INFO": rr.TextLogLevel.INFO,
    "WARN": rr.TextLogLevel.WARN,
    "ERROR": rr.TextLogLevel.ERROR,
}
_CONNECT_TIMEOUT_S = 2.0


# ------------------------------------------------------------------------ the outputs


@dataclass(frozen=True)
class RerunOutputs:
    """Where a recording goes: a file, a spawned viewer, a running viewer (any of them)."""

    rrd: Path | None = None
    spawn: bool = False
    connect: str | None = None
    force: bool = False

    @property
    def any(self) -> bool:
        return self.rrd is not None or self.spawn or self.connect is not None

    def check(self) -> None:
        """Refuse, before any frame is replayed, an output that cannot work: an ``.rrd``
        that cannot be written, ``--spawn`` without a display or without the viewer, an
        address no viewer listens on. Each is a one-line :class:`UsageError`."""
        if self.rrd is not None:
            check_output(self.rrd, force=self.force)
            if not os.access(self.rrd.parent, os.W_OK | os.X_OK):
                raise UsageError(f"{self.rrd}: cannot write here: permission denied")
        if self.spawn:
            if sys.platform.startswith("linux") and not (
                os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
            ):
                raise UsageError(
                    "--spawn needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); "
                    "write a file with --rrd and open it with `rerun FILE.rrd`"
                )
            if viewer_executable() is None:
                raise UsageError("--spawn needs the rerun viewer; install rerun-sdk")
        if self.connect is not None:
            check_reachable(self.connect)


def viewer_executable() -> str | None:
    """The ``rerun`` viewer: on PATH, or beside this Python (a venv not activated)."""
    found = shutil.which("rerun")
    if found is not None:
        return found
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.exists() else None


def check_reachable(url: str) -> None:
    """A one-line :class:`UsageError` unless a server accepts TCP connections at ``url``."""
    parsed = urlparse(url)
    if not parsed.scheme.startswith("rerun") or parsed.hostname is None:
        raise UsageError(f"--connect {url}: not a Rerun address; give one like {DEFAULT_URL}")
    port = parsed.port or DEFAULT_PORT
    try:
        with socket.create_connection((parsed.hostname, port), timeout=_CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise UsageError(
            f"--connect {url}: no Rerun viewer at {parsed.hostname}:{port} ({reason}); "
            "start one with `rerun` first"
        ) from None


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


# ------------------------------------------------------------------------ the blueprint


def blueprint(
    rooms: Sequence[str] = (),
    *,
    focus: tuple[int, int] | None = None,
    bounds: tuple[float, float, float, float] | None = None,
) -> rrb.Blueprint:
    """The default layout, for a person looking for a doorway mistake: the camera, what
    the model saw and the map on the left; the decision tracks (truth on top, the filter
    below it), the belief over time and the confidence on the right; the bar charts and
    the events below. The time panel is collapsed to its controls.

    ``focus`` (first, last frame) loops the playback over those frames, so a screenshot
    (:file:`tools/screenshot.py`) shows the camera and the bars at that moment.
    ``bounds`` (x0, x1, y0, y1, view coordinates) frames the map on the whole route.
    """
    map_bounds = (
        None if bounds is None else rrb.VisualBounds2D(x_range=bounds[:2], y_range=bounds[2:])
    )
    order = " ".join(f"{i} {room}" for i, room in enumerate(rooms))
    # the camera beside the map (on top) and the model input; the screenshot harness
    # hovers at a quarter of the window, which falls on the map: no tooltip hides a view
    left = rrb.Horizontal(
        rrb.Spatial2DView(name="camera", origin="camera"),
        rrb.Vertical(
            rrb.Spatial2DView(
                name="map: path by filtered room", origin=P.MAP, visual_bounds=map_bounds
            ),
            rrb.Spatial2DView(name="model input (32x24)", origin="model"),
            row_shares=[3, 2],
        ),
        column_shares=[3, 2],
    )
    right = rrb.Vertical(
        rrb.StateTimelineView(name="decisions (truth on top; filter below it)", origin=P.TRACKS),
        rrb.Tabs(
            rrb.TimeSeriesView(name="filtered belief per room", origin=P.BELIEF_SERIES),
            rrb.TimeSeriesView(name="posterior per room", origin=P.POSTERIOR_SERIES),
        ),
        rrb.TimeSeriesView(
            name="confidence (max posterior), threshold, entropy",
            origin="confidence",
            axis_y=rrb.ScalarAxis(range=(0.0, 1.0)),
        ),
        row_shares=[6, 3, 2],
    )
    below = rrb.Horizontal(
        rrb.BarChartView(name=f"posterior: {order}", origin=P.POSTERIOR_BARS),
        rrb.BarChartView(name=f"filtered belief: {order}", origin=P.BELIEF_BARS),
        rrb.Tabs(
            rrb.TextLogView(name="events", origin=P.EVENTS),
            rrb.TextDocumentView(name="summary", origin=P.SUMMARY),
        ),
        column_shares=[1, 1, 2],
    )
    if focus is None:
        panel = rrb.TimePanel(timeline=P.FRAME_TIMELINE, state="collapsed")
    else:
        panel = rrb.TimePanel(
            timeline=P.FRAME_TIMELINE,
            state="collapsed",
            time_selection=rrb.components.AbsoluteTimeRange(min=focus[0], max=focus[1]),
            loop_mode="selection",
            play_state="playing",
            fps=5000.0,  # runs to the selection at once, then loops over it
        )
    return rrb.Blueprint(
        rrb.Vertical(rrb.Horizontal(left, right, column_shares=[2, 3]), below, row_shares=[5, 2]),
        panel,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        auto_views=False,
    )


def route_bounds(points: Sequence[tuple[float, float]]) -> tuple[float, float, float, float]:
    """The map's view bounds (x0, x1, y0, y1) around a route, with a margin."""
    xs = [p[0] for p in points]
    ys = [p[1] for p in points]
    pad = 0.1 * max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
    return (min(xs) - pad, max(xs) + pad, min(ys) - pad, max(ys) + pad)


# ------------------------------------------------------------------------ the sink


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


#: Frames between two logs of the growing trajectory piece (each log sends the piece).
_PIECE_EVERY = 5


class RerunSink:
    """A replay sink that logs to Rerun. Use as a context manager around the replay; the
    outputs are checked when it is made, before any frame."""

    def __init__(self, outputs: RerunOutputs, *, recording_name: str | None = None) -> None:
        if not outputs.any:
            raise UsageError("give a Rerun output: --rrd FILE, --spawn or --connect URL")
        outputs.check()
        self.outputs = outputs
        self.recording_name = recording_name
        self._stack = ExitStack()
        self._stream: IO[bytes] | None = None
        self._buffer: Any = None
        self._rec: rr.RecordingStream | None = None
        self._rooms: tuple[str, ...] = ()
        self._threshold = REJECT_THRESHOLD
        self._events: EventTracker | None = None
        self._last_point: tuple[float, float] | None = None
        self._piece: list[tuple[tuple[float, float], tuple[float, float], int]] = []
        self._piece_path = ""
        self._piece_at: tuple[int, int] = (0, 0)  #: frame and time of its last segment
        self._piece_logged: tuple[str, int] = ("", 0)  #: the piece and length last logged
        self._started_time = False
        self._closed = False
        self._route: list[tuple[float, float]] = []
        self._drive_starts: list[int] = []
        self._last: tuple[int, int] | None = None
        self._info: ReplayInfo | None = None
        self._columns: _Columns | None = None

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
            fd_path = Path(f"/proc/self/fd/{self._stream.fileno()}")
            if fd_path.exists():  # stream straight into the atomic temporary file
                sinks.append(rr.FileSink(str(fd_path)))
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
        self._columns = _Columns(self._rec, 1 if live else _COLUMN_FRAMES)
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
        the trajectory; each distinct plan once."""
        index = {room: i for i, room in enumerate(info.rooms)}
        seen: set[str] = set()
        for log in info.logs:
            try:
                records = read_metadata(Path(log))
            except StreamplaceError:
                continue  # the replay reads its frames and says what is wrong with it
            for name, doc in records:
                text = doc.get("json", "")
                if name != FLOORPLAN_METADATA or text in seen:
                    continue
                seen.add(text)
                try:
                    plan = json.loads(text)
                    walls = [((x0, -y0), (x1, -y1)) for x0, y0, x1, y1 in plan["walls"]]
                    names = [(str(label), (x, -y)) for label, x, y in plan["rooms"]]
                    rooms = [index.get(PlaceLabel.parse(label).room, 0) for label, _ in names]
                except (ValueError, KeyError, TypeError, StreamplaceError):
                    continue  # a damaged outline: the map does without it
                path = f"{P.FLOOR_PLAN}/{len(seen) - 1}"
                self.rec.log(
                    f"{path}/walls",
                    rr.LineStrips2D(
                        walls, colors=rgba((170, 170, 170)), radii=0.05, draw_order=-2.0
                    ),
                    static=True,
                )
                self.rec.log(
                    f"{path}/rooms",
                    rr.Points2D(
                        [xy for _, xy in names],
                        labels=[label for label, _ in names],
                        class_ids=rooms,
                        radii=0.01,
                        show_labels=True,
                    ),
                    static=True,
                )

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
        self.rec.set_time(P.FRAME_TIMELINE, sequence=frame)
        self.rec.set_time(P.TIME_TIMELINE, timestamp=np.datetime64(log_time_ns, "ns"))

    def frame(self, r: FrameResult) -> None:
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
        path = P.piece(r.frame)
        if path != self._piece_path:
            self._log_piece()  # the previous piece, whole, at its last frame
            self._piece = []
            self._piece_path = path
        if r.new_drive:
            self._last_point = None
            self._drive_starts.append(len(self._route))
        if self._last_point is not None:
            self._piece.append((self._last_point, point, cls))
            self._piece_at = at
        self._last_point = point
        # the piece grows on the map every few frames (each log sends the whole piece)
        if len(self._piece) % _PIECE_EVERY == 0:
            self._log_piece()
        self._route.append(point)
        yaw = float(r.pose.yaw)
        assert self._columns is not None
        self._columns.add(P.POSE, at, (point, cls))
        self._columns.add(P.HEADING, at, (point, (0.9 * math.cos(yaw), -0.9 * math.sin(yaw)), cls))

    def _log_piece(self) -> None:
        """Log the current trajectory piece as it stands, at the frame of its last segment."""
        if not self._piece or self._piece_logged == (self._piece_path, len(self._piece)):
            return
        strips, classes = _runs(self._piece)
        self._time(*self._piece_at)
        self.rec.log(
            self._piece_path,
            rr.LineStrips2D(strips, class_ids=classes, radii=0.08, show_labels=False),
        )
        self._piece_logged = (self._piece_path, len(self._piece))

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
        self._columns.flush()
        self._log_piece()
        self._log_events(self._events.flush())
        if self._last is not None:
            # a static scalar is not drawn in a time series view: the threshold line runs
            # from the first frame to the last
            self._time(*self._last)
            self.rec.log(P.THRESHOLD, rr.Scalars(self._threshold))
        if self._route:
            bounds = [*self._drive_starts[1:], len(self._route)]
            starts = self._drive_starts or [0]
            strips = [self._route[a:b] for a, b in zip(starts, bounds, strict=True)]
            self.rec.log(
                P.ROUTE,
                rr.LineStrips2D(strips, colors=rgba((90, 90, 90)), radii=0.03, draw_order=-1.0),
                static=True,
            )
        self.rec.log(
            P.SUMMARY,
            rr.TextDocument(_summary_markdown(self._info, summary), media_type="text/markdown"),
            static=True,
        )
        # the layout, its map framed on the whole route (the viewer would frame the first
        # frames only); a live viewer got it at the start already, without the framing
        box = route_bounds(self._route) if self._route else None
        self.rec.send_blueprint(blueprint(self._rooms, bounds=box))
        self.close()


def _runs(
    segments: Sequence[tuple[tuple[float, float], tuple[float, float], int]],
) -> tuple[list[list[tuple[float, float]]], list[int]]:
    """Consecutive segments of one class joined into one strip (few strips: cheap to log)."""
    strips: list[list[tuple[float, float]]] = []
    classes: list[int] = []
    for a, b, cls in segments:
        if strips and classes[-1] == cls and strips[-1][-1] == a:
            strips[-1].append(b)
        else:
            strips.append([a, b])
            classes.append(cls)
    return strips, classes


#: Frames per column batch when writing a file (the sink's speed; the data are the same).
_COLUMN_FRAMES = 64


class _ArrowBatch:
    """A component batch of ready Arrow data, for :class:`rerun.ComponentColumn`."""

    def __init__(self, array: pa.Array) -> None:
        self.array = array

    def as_arrow_array(self) -> pa.Array:
        return self.array


_TENSOR_TYPE: pa.DataType | None = None


def _bar_rows(values: NDArray[np.float64]) -> _ArrowBatch:
    """Rows of 1-D float64 bar chart values as one Arrow TensorData array.

    ``rr.BarChart`` converts one tensor at a time (about 0.3 ms each) and its ``columns``
    takes no batch of tensors; this builds the same Arrow data for many rows at once.
    """
    global _TENSOR_TYPE
    if _TENSOR_TYPE is None:
        template = rr.components.TensorDataBatch(rr.encodings.TensorData(array=np.zeros(2)))
        _TENSOR_TYPE = template.as_arrow_array().type
    typ = _TENSOR_TYPE
    n, k = values.shape
    union = typ.field("buffer").type
    members = [union.field(i).name for i in range(union.num_fields)]
    f64 = members.index("F64")
    children = [
        pa.ListArray.from_arrays(
            pa.array(np.arange(0, n * k + 1, k, dtype=np.int32)),
            pa.array(values.ravel()),
            type=union.field(i).type,
        )
        if i == f64
        else pa.array([], type=union.field(i).type)
        for i in range(union.num_fields)
    ]
    codes = pa.py_buffer(np.full(n, union.type_codes[f64], dtype=np.int8).tobytes())
    offsets = pa.py_buffer(np.arange(n, dtype=np.int32).tobytes())
    buffer = pa.Array.from_buffers(union, n, [None, codes, offsets], children=children)
    shape = pa.ListArray.from_arrays(
        pa.array(np.arange(n + 1, dtype=np.int32)),
        pa.array(np.full(n, k, dtype=np.uint64)),
        type=typ.field("shape").type,
    )
    names = pa.nulls(n, typ.field("names").type)
    return _ArrowBatch(pa.StructArray.from_arrays([shape, names, buffer], fields=list(typ)))


class _Columns:
    """The per-frame values of each entity, sent with ``send_columns`` every ``size``
    frames (and at the end): one call per entity instead of one per frame."""

    def __init__(self, rec: rr.RecordingStream, size: int) -> None:
        self.rec = rec
        self.size = size
        self.rows: dict[str, tuple[list[int], list[int], list[Any]]] = {}
        self.pending = 0

    def add(self, entity: str, at: tuple[int, int], value: Any) -> None:
        frames, times, values = self.rows.setdefault(entity, ([], [], []))
        frames.append(at[0])
        times.append(at[1])
        values.append(value)
        if entity == P.CAMERA:
            self.pending += 1

    def flush_if_full(self) -> None:
        if self.pending >= self.size:
            self.flush()

    def flush(self) -> None:
        for entity, (frames, times, values) in self.rows.items():
            if not frames:
                continue
            indexes = [
                rr.TimeColumn(P.FRAME_TIMELINE, sequence=frames),
                rr.TimeColumn(P.TIME_TIMELINE, timestamp=np.array(times, dtype="datetime64[ns]")),
            ]
            self.rec.send_columns(entity, indexes=indexes, columns=_columns_of(entity, values))
        self.rows = {}
        self.pending = 0


def _columns_of(entity: str, values: list[Any]) -> Any:
    if entity == P.CAMERA:
        return rr.EncodedImage.columns(blob=values, media_type=["image/jpeg"] * len(values))
    if entity in (P.POSTERIOR_BARS, P.BELIEF_BARS):
        return [rr.ComponentColumn(rr.BarChart.descriptor_values(), _bar_rows(np.array(values)))]
    if entity in (P.POSTERIOR_SERIES, P.BELIEF_SERIES, P.CONFIDENCE, P.ENTROPY):
        return rr.Scalars.columns(scalars=np.array(values, dtype=np.float64))
    if entity == P.POSE:
        return rr.Points2D.columns(
            positions=np.array([p for p, _ in values]), class_ids=[c for _, c in values]
        )
    if entity == P.HEADING:
        return rr.Arrows2D.columns(
            origins=np.array([o for o, _, _ in values]),
            vectors=np.array([v for _, v, _ in values]),
            class_ids=[c for _, _, c in values],
        )
    if entity.startswith(P.TRACKS + "/"):
        return rr.StateChange.columns(state=values)
    raise AssertionError(f"no columns for {entity}")


def _rounded(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """To 9 decimals, as the results log stores them: ``view`` then logs the same values."""
    return np.array([round(float(v), 9) for v in values], dtype=np.float64)


def _entropy(p: NDArray[np.float64]) -> float:
    """The posterior's entropy over log(rooms): 0 certain, 1 uniform."""
    q = p[p > 0]
    if len(p) < 2:
        return 0.0
    return float(-(q * np.log(q)).sum() / math.log(len(p)))


def _summary_markdown(info: ReplayInfo | None, figures: dict[str, object]) -> str:
    acc = figures.get("accuracy")
    changes = figures.get("room_changes_per_100_frames")
    lines = [
        "# streamplace replay",
        "",
        f"{figures.get('frames')} frames, {figures.get('skipped')} skipped, "
        f"acceptance {figures.get('acceptance', '-')}",
        "",
        "| decisions | accuracy | changes / 100 frames |",
        "|---|---|---|",
    ]
    accuracy = acc if isinstance(acc, dict) else {}
    flicker = changes if isinstance(changes, dict) else {}
    for key in P.TRACK_NAMES:
        if key not in flicker and key not in accuracy:
            continue
        a = accuracy.get(key)
        c = flicker.get(key)
        lines.append(
            f"| {key} | {f'{a:.1%}' if isinstance(a, float) else '-'} "
            f"| {f'{c:.1f}' if isinstance(c, float) else '-'} |"
        )
    if info is not None:
        lines += ["", "rooms, in bar order (model order):", ""]
        lines += [
            f"- **{room}**: class {i}, colour #{rgba(room_colour(i)) >> 8:06x}"
            for i, room in enumerate(info.rooms)
        ]
        lines += [
            "",
            f"logs: {', '.join(info.logs)}",
            "",
            f"model sha256: `{info.model_sha256[:16]}`",
            "",
            "settings:",
            "```",
            json.dumps(info.settings, sort_keys=True, indent=1),
            "```",
        ]
    return "\n".join(lines) + "\n"
