"""The window cut from a recording's frames as they are read
(:func:`.importer.read_recording`, for ``pack`` and for a recording read directly):
``--start`` and ``--end``, seconds from the recording's first message (``[start, end)``:
a frame at ``--end`` is out), and ``--max-frames``, at most that many of the frames inside.

:class:`Window` passes on the frames inside it, in order, and stops reading at the first
frame at or after ``--end``, or at the first after ``--max-frames`` kept. Each frame it
keeps is checked as ``pack`` checks a COLD frame (a complete JPEG, at least the tiny image),
naming its topic, index and time, unless it is left to the reader (``checked=False``). It
counts what it kept (the share of :class:`~.frames.JoinCounts` the frames kept hold) and
where the frames read were, so that a window that holds no frame is refused in one line
naming where the frames are (:meth:`Window.nothing_packed`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Protocol

from streamplace.bags.frames import BagFrame, JoinCounts
from streamplace.errors import RecordingError, StreamplaceError, UsageError
from streamplace.jpeg import check_frame_size, check_jpeg


class WindowConfig(Protocol):
    """What a window is cut by: the fields of :class:`~.importer.ImportConfig` it reads."""

    @property
    def start(self) -> float | None: ...

    @property
    def end(self) -> float | None: ...

    @property
    def max_frames(self) -> int | None: ...


def window_text(config: WindowConfig) -> tuple[str, tuple[str, ...]]:
    """The window as given, for a message: its text naming the fields ``{start}`` and
    ``{end}`` that are set (``{start} 2 s to {end} 5 s``; the command line shows their
    flags), and those fields, to list after the message
    (:class:`~streamplace.errors.StreamplaceError`)."""
    given = [(f, v) for f, v in (("start", config.start), ("end", config.end)) if v is not None]
    text = " to ".join(f"{{{f}}} {v:g} s" for f, v in given) or "(the whole recording)"
    return text, tuple(f for f, _ in given)


@dataclass
class Window:
    """``--start``/``--end`` (seconds from the recording's first message) and
    ``--max-frames`` over a recording's frames: what was kept, and where the frames read
    were (for the line that says why none was kept)."""

    name: str
    topic: str
    config: WindowConfig
    start_ns: int
    end_ns: int
    checked: bool = True  #: each frame's JPEG checked as pack checks it (else left to the reader)
    kept: JoinCounts = field(default_factory=JoinCounts)  #: of the frames kept only
    seen: int = 0  #: frames read
    first_s: float = 0.0  #: the first frame's time read, seconds from the start
    last_s: float = 0.0  #: the last one's
    before_s: float | None = None  #: the last frame's before the window
    after_s: float | None = None  #: the first frame's at or after its end

    def clipped(self, frames: Iterator[BagFrame], counts: JoinCounts) -> Iterator[BagFrame]:
        """The frames inside the window, at most ``--max-frames``; each one kept is
        checked as pack checks a COLD frame (a complete JPEG, at least the tiny image)
        when :attr:`checked`.
        ``counts``: what :func:`.frames.iter_bag_frames` fills in, of every frame read;
        :attr:`kept` gets the share of the frames kept (a frame's share is what ``counts``
        gained while it was read)."""
        config, kept = self.config, 0
        if config.start is None and config.end is None and config.max_frames is None:
            yield from self._all(frames, counts)
            return
        before = _tally(counts)
        for frame in frames:
            now = _tally(counts)
            gained, before = _gain(before, now), now
            t = (frame.time_ns - self.start_ns) / 1e9
            self.first_s = t if self.seen == 0 else self.first_s
            self.last_s = t
            self.seen += 1
            if config.start is not None and t < config.start:
                self.before_s = t
                continue
            if config.end is not None and t >= config.end:
                self.after_s = t
                return
            if config.max_frames is not None and kept >= config.max_frames:
                return
            where = f"{self.name}: {self.topic} frame {frame.index} (at {t:.3f} s)"
            if self.checked:
                check_jpeg(frame.jpeg, where)
                check_frame_size(frame.jpeg, where)
            kept += 1
            self._count(frame, gained)
            yield frame

    def _all(self, frames: Iterator[BagFrame], counts: JoinCounts) -> Iterator[BagFrame]:
        """:meth:`clipped` without a window: every frame is kept, and so is what
        ``counts`` holds of them (no share to find)."""
        for frame in frames:
            if self.seen == 0:
                self.first_s = (frame.time_ns - self.start_ns) / 1e9
            self.seen += 1
            if self.checked:
                t = (frame.time_ns - self.start_ns) / 1e9
                where = f"{self.name}: {self.topic} frame {frame.index} (at {t:.3f} s)"
                check_jpeg(frame.jpeg, where)
                check_frame_size(frame.jpeg, where)
            yield frame
        self.kept = counts
        if self.seen:
            self.last_s = (frame.time_ns - self.start_ns) / 1e9

    def _count(self, frame: BagFrame, gained: _Tally) -> None:
        no_pose, from_odometry, unknown = gained
        self.kept.frames += 1
        self.kept.labelled += frame.label is not None
        self.kept.no_pose += no_pose
        self.kept.pose_from_odometry += from_odometry
        for text, n in unknown.items():
            self.kept.unknown_labels[text] = self.kept.unknown_labels.get(text, 0) + n

    def nothing_packed(self) -> StreamplaceError:
        """Why no frame was packed, in one line: the topic holds none, or the window holds
        none (naming where the frames are)."""
        if self.seen == 0:
            return RecordingError(f"{self.name}: no frames on {self.topic} to pack")
        span = (self.end_ns - self.start_ns) / 1e9
        window, fields = window_text(self.config)
        text = f"{self.name}: the window {window} holds no frame: "
        if self.before_s is not None and self.after_s is not None:
            text += (
                f"the frames on {self.topic} nearest it are at {self.before_s:.3f} s and "
                f"{self.after_s:.3f} s"
            )
        elif self.after_s is not None:
            text += f"the first frame on {self.topic} is at {self.after_s:.3f} s"
        else:
            text += (
                f"its {self.seen} frames on {self.topic} are at {self.first_s:.3f} s to "
                f"{self.last_s:.3f} s"
            )
        return UsageError(
            f"{text} (seconds from the recording's first message; it spans {span:.1f} s)",
            *fields,
        )


#: What :class:`JoinCounts` holds of frames besides their count and labels: those without
#: a pose, those whose pose is the odometry's, and the unknown labels.
_Tally = tuple[int, int, dict[str, int]]


def _tally(counts: JoinCounts) -> _Tally:
    return counts.no_pose, counts.pose_from_odometry, dict(counts.unknown_labels)


def _gain(before: _Tally, now: _Tally) -> _Tally:
    """What ``now`` holds more than ``before``."""
    unknown = {k: n - before[2].get(k, 0) for k, n in now[2].items() if n != before[2].get(k, 0)}
    return now[0] - before[0], now[1] - before[1], unknown
