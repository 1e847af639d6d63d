"""``ROOMS.csv``: the rooms of a robot's own recording (a ROS bag), by time interval.

A recording of one's own has no per-frame labels. A drive is labelled instead by the
intervals of time the robot spent in each room, in a small text file, ``ROOMS.csv``, that a
person writes (or corrects, starting from what ``replay`` decided: :func:`segments`,
:func:`write_rooms`). This docstring is the format's contract.

The format
----------

::

    start_s,end_s,room
    0.0,12.5,CR-A
    12.5,31.25,1PO1-A
    40.0,52.0,CR-A

- UTF-8 text (a byte order mark at the start is accepted), lines ending in ``\\n`` or
  ``\\r\\n``, the last one with or without its line ending; no line longer than
  :data:`~streamplace.cold.names.MAX_LINE_BYTES` bytes.
- **Blank lines** (nothing, or only whitespace) and **comment lines** (whose first
  character that is not whitespace is ``#``) are skipped, anywhere in the file, before the
  header too. A comment takes a whole line: ``0,1,CR-A  # note`` is not a comment.
- The first other line is the **header**: ``start_s,end_s,room``, those three names in that
  order (spaces or tabs around a name are allowed).
- Every line after it is one **interval**: three fields separated by commas, each of which
  may have spaces or tabs around it. No quoting: no field ever holds a comma.

  - ``start_s``, ``end_s``: seconds from the recording's first message (of any topic),
    written as decimal numbers in ASCII: ``12``, ``12.5``, ``.5``, ``1e-05``, an optional
    sign; not ``nan``, ``inf``, ``0x1p3``, ``1_000`` or other scripts' digits. The interval
    is half-open, ``[start_s, end_s)``: a time ``t`` is in it when
    ``start_s <= t < end_s``. ``0 <= start_s < end_s <=`` :data:`MAX_SECONDS`
    (2**63 - 1 ns, the latest time a log holds: a larger number is a time in nanoseconds,
    say, not in seconds).
  - ``room``: a COLD room label (:meth:`streamplace.cold.names.PlaceLabel.parse`):
    ``<category><instance>[-<part>]``, the category one of COLD's codes
    (:data:`~streamplace.cold.names.CATEGORIES`: ``CR`` corridor, ``PA`` printer area,
    ``1PO`` one-person office, ``2PO`` two-person office, ``LO`` large office, ``ST`` stairs
    area, ``TL`` toilet, ``KT`` kitchen, ``LAB`` lab, ``TR`` terminal room, ``RL`` robotics
    lab, ``CNR`` conference room, ``BO`` book room, ``MR`` meeting room), e.g. ``CR``,
    ``CR-A``, ``1PO1-B``, ``KT1``. A building of one's own names its rooms so too: its
    kitchen is ``KT`` (``KT1``, ``KT2`` for two); the model's classes are such labels, and
    names of another form (``kitchen``) are refused, with the code to use when the name is
    the name of a category. The label is kept as written (``CR-A`` stays ``CR-A``).

- Intervals are listed in order of ``start_s`` and do not overlap: each starts at or after
  the end of the one before (touching, ``end_s`` equal to the next ``start_s``, is fine).
  Time not covered by any interval (before the first, between two, after the last) is
  unlabelled: the room there is unknown.
- A file holds at least one interval: an empty file, or a header with nothing after it, is
  refused (most likely the wrong or a truncated file, and it would label nothing).

Anything else is refused with one :class:`~streamplace.errors.DatasetError` line naming the
file and line (``ROOMS.csv:4: ...``) and what is wrong; an unsorted or overlapping
interval names the line of the one it collides with. The rules an interval keeps are
checked by :mod:`.intervals`, alike in reading, writing and :class:`Rooms`.

What is written
---------------

:func:`write_rooms` writes the header and one line an interval, ``\\n`` line endings, no
byte order mark, no comments, each time as Python's :func:`repr` of the float (the
shortest decimal that reads back as the same float: ``read_rooms(write_rooms(x)) == x``
exactly). A time that is a whole number of nanoseconds (``stamp_ns / 1e9``) is so written
with at most nine decimals (``12.345678901``); very small or very large ones take an
exponent (``5e-05``). ``-0.0`` is written (and read) as ``0.0``.

Looking up a room
-----------------

:func:`room_at` (and :class:`Rooms`, which checks the intervals once) gives the room at a
time by bisection, O(log n): the room of the interval holding the time, or None.
"""

from __future__ import annotations

import bisect
import itertools
import math
import re
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from streamplace.atomic import atomic_file, check_output
from streamplace.bags.intervals import (
    HEADER,
    HEADER_LINE,
    MAX_SECONDS,
    RoomInterval,
    _check_intervals,
    _fmt,
    _interval_problem,
    _order_problem,
    _quote,
    _room_problem,
)
from streamplace.cold.names import open_text, text_lines
from streamplace.errors import DatasetError, where

#: The usual name of a rooms file.
ROOMS_FILE = "ROOMS.csv"

# A decimal number in ASCII (\d is 0-9 only under re.ASCII), ending at \Z (not before a
# final newline, as "$" would).
_NUMBER_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\Z", re.ASCII)
_NON_FINITE_RE = re.compile(r"[+-]?(?:nan|inf|infinity)\Z", re.ASCII | re.IGNORECASE)
_BOM = "\ufeff"
_FIELD_SPACE = " \t"


def room_at(intervals: Sequence[RoomInterval], t_s: float) -> str | None:
    """The room of the interval of ``intervals`` that holds ``t_s``
    (``start_s <= t_s < end_s``), or None when none does (a gap, before the first, at or
    after the last end, NaN). ``intervals`` must be sorted and not overlap, as
    :func:`read_rooms` and :func:`segments` give them (:class:`Rooms` checks); a bisection,
    O(log n)."""
    i = bisect.bisect_right(intervals, t_s, key=_start) - 1
    if i < 0:
        return None
    interval = intervals[i]
    return interval.room if interval.start_s <= t_s < interval.end_s else None


def _start(interval: RoomInterval) -> float:
    return interval.start_s


@dataclass(frozen=True)
class Rooms:
    """A drive's labelling, checked once (:class:`ValueError` on intervals that
    :func:`write_rooms` would refuse), for looking up the room at many times: ``at``
    bisects, O(log n) a time."""

    intervals: tuple[RoomInterval, ...]
    _starts: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        intervals = tuple(RoomInterval(*iv) for iv in self.intervals)
        _check_intervals(intervals, allow_empty=True)
        object.__setattr__(self, "intervals", intervals)
        object.__setattr__(self, "_starts", tuple(iv.start_s for iv in intervals))

    @classmethod
    def read(cls, path: Path) -> Rooms:
        """The labelling in the rooms file ``path`` (:func:`read_rooms`)."""
        return cls(read_rooms(path))

    def at(self, t_s: float) -> str | None:
        """The room at ``t_s``, None when no interval holds it (see :func:`room_at`)."""
        i = bisect.bisect_right(self._starts, t_s) - 1
        if i < 0:
            return None
        interval = self.intervals[i]
        return interval.room if t_s < interval.end_s else None

    def __len__(self) -> int:
        return len(self.intervals)


# --- reading ---------------------------------------------------------------------------


def read_rooms(path: Path) -> tuple[RoomInterval, ...]:
    """The intervals of the rooms file ``path``, in file order (see the module docstring
    for the format). Anything that is not a rooms file is one :class:`DatasetError` line
    naming ``path`` (and the line, ``path:line``) and what is wrong: a folder, a device or
    a file that cannot be opened or read; a line that is not UTF-8 or is too long; a wrong
    header; a line without three fields; a time that is not a number, not finite, negative
    or beyond :data:`MAX_SECONDS`; an end not after its start; an interval that starts
    before the one above it or overlaps it (naming that line too); a room that is not a
    COLD label; no intervals."""
    path = Path(path)
    handle = open_text(path, "rooms file", f" ({HEADER_LINE} lines)")
    intervals: list[RoomInterval] = []
    header_line = 0
    previous_line = 0
    with handle:
        for lineno, raw in text_lines(handle, path, "rooms file", f"a {HEADER_LINE} line"):
            line = raw.rstrip("\r\n")
            if lineno == 1:
                line = line.removeprefix(_BOM)
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            at = where(path, lineno)
            fields = [f.strip(_FIELD_SPACE) for f in line.split(",")]
            if not header_line:
                if tuple(fields) != HEADER:
                    raise DatasetError(
                        f"{at}: expected the header {HEADER_LINE!r}, got {_quote(line)}"
                        + (" (the first line is the header)" if _looks_like_data(fields) else "")
                    )
                header_line = lineno
                continue
            interval = _parse_line(at, line, fields)
            if intervals:
                problem = _order_problem(intervals[-1], interval, f"line {previous_line}")
                if problem:
                    raise DatasetError(f"{at}: {problem}")
            intervals.append(interval)
            previous_line = lineno
    if not header_line:
        raise DatasetError(
            f"{path}: empty rooms file; expected the header {HEADER_LINE!r}, then one "
            "interval a line (e.g. '0.0,12.5,CR-A')"
        )
    if not intervals:
        raise DatasetError(
            f"{where(path, header_line)}: the header but no intervals after it; a rooms file "
            "lists at least one (e.g. '0.0,12.5,CR-A')"
        )
    return tuple(intervals)


def _parse_line(at: str, line: str, fields: list[str]) -> RoomInterval:
    if len(fields) != len(HEADER):
        raise DatasetError(
            f"{at}: expected {len(HEADER)} fields, {HEADER_LINE}, got {len(fields)}: {_quote(line)}"
        )
    if tuple(fields) == HEADER:
        raise DatasetError(f"{at}: a second header (two rooms files joined?)")
    start = _number(at, HEADER[0], fields[0])
    end = _number(at, HEADER[1], fields[1])
    interval = RoomInterval(start, end, fields[2])
    problem = _interval_problem(interval)
    if problem:
        raise DatasetError(f"{at}: {problem}")
    return interval


def _number(at: str, name: str, text: str) -> float:
    if _NON_FINITE_RE.match(text):
        raise DatasetError(
            f"{at}: {name} {_quote(text)} is not finite; give seconds from the recording's "
            "first message"
        )
    if not _NUMBER_RE.match(text):
        what = "is empty" if not text else f"{_quote(text)} is not a number"
        raise DatasetError(
            f"{at}: {name} {what}; give seconds from the recording's first message (e.g. 12.5)"
        )
    value = float(text)
    if not math.isfinite(value):  # 1e999
        raise DatasetError(
            f"{at}: {name} {_quote(text)} is beyond the latest time of a recording "
            f"({_fmt(MAX_SECONDS)} s); times are in seconds"
        )
    return value + 0.0  # -0.0 is 0.0


def _looks_like_data(fields: list[str]) -> bool:
    return len(fields) == len(HEADER) and bool(_NUMBER_RE.match(fields[0]))


# --- writing ---------------------------------------------------------------------------


def format_rooms(intervals: Sequence[RoomInterval]) -> str:
    """The text of a rooms file holding ``intervals`` (:class:`ValueError` on intervals the
    format cannot hold: none, unsorted, overlapping, a bad time or room)."""
    intervals = [RoomInterval(*iv) for iv in intervals]
    _check_intervals(intervals, allow_empty=False)
    lines = [HEADER_LINE]
    lines += [f"{_fmt(iv.start_s)},{_fmt(iv.end_s)},{iv.room}" for iv in intervals]
    return "\n".join(lines) + "\n"


def write_rooms(path: Path, intervals: Sequence[RoomInterval], *, force: bool = False) -> None:
    """Write ``intervals`` to the rooms file ``path``, atomically: a temporary file beside
    it, renamed into place when complete (:func:`streamplace.atomic.atomic_file`). The
    output is checked first as every output is (:func:`streamplace.atomic.check_output`:
    an existing ``path`` is a one-line UsageError unless ``force``; a folder, a link or a
    device never). Intervals the format cannot hold are a :class:`ValueError`, before the
    output is looked at: a labelling to write comes from :func:`segments` or
    :func:`read_rooms`, which give none such."""
    path = Path(path)
    data = format_rooms(intervals).encode("utf-8")
    check_output(path, force=force)
    with atomic_file(path) as stream:
        stream.write(data)


# --- from per-frame decisions ----------------------------------------------------------


def segments(
    times_s: Sequence[float], rooms: Sequence[str | None], *, end_s: float | None = None
) -> tuple[RoomInterval, ...]:
    """The intervals of a drive's per-frame decisions (a Viterbi path, say), ``rooms[k]``
    at ``times_s[k]`` (seconds from the recording's first message), ready for
    :func:`write_rooms`.

    - Consecutive frames of one room make one interval, from the time of its first frame
      to the time of the frame after its last (whatever that one's room, None included):
      a frame's room holds until the next frame, gaps in the recording included.
    - A None (unknown) frame ends the interval before it and is in none: from its time to
      the next decided frame's, the room is unknown. Two runs of one room with an unknown
      frame between are two intervals.
    - The interval of the last frame ends at ``end_s`` when given (the end of the
      recording, say; after the last frame), else one frame interval after the last frame:
      the median of the differences between consecutive frame times (at least the next
      float above the last time, at most :data:`MAX_SECONDS`). A single frame has no frame
      interval: ``end_s`` is then needed.

    So ``room_at(segments(times_s, rooms), times_s[k]) == rooms[k]`` for every frame.
    :class:`ValueError` when the lengths differ, when a time is not in
    ``[0, MAX_SECONDS]`` or does not increase strictly, when a room is not a COLD room
    label, or on a bad ``end_s``."""
    if len(times_s) != len(rooms):
        raise ValueError(f"{len(times_s)} times but {len(rooms)} rooms")
    times = [float(t) + 0.0 for t in times_s]
    for k, t in enumerate(times):
        if not 0 <= t <= MAX_SECONDS:  # NaN too
            raise ValueError(f"frame {k}: time {t} is not a time in [0, {MAX_SECONDS}] s")
        if k and t <= times[k - 1]:
            raise ValueError(
                f"frame {k}: time {_fmt(t)} is not after the frame before ({_fmt(times[k - 1])})"
            )
    for k, room in enumerate(rooms):
        if room is not None:
            problem = _room_problem(room) if isinstance(room, str) else "room is not a string"
            if problem:
                raise ValueError(f"frame {k}: {problem}")
    if not times:
        return ()
    last = times[-1]
    if end_s is not None:
        end = float(end_s)
        if not last < end <= MAX_SECONDS:
            raise ValueError(
                f"end_s {end_s} is not a time after the last frame ({last}), up to {MAX_SECONDS} s"
            )
    elif len(times) < 2:
        raise ValueError("one frame has no frame interval to end its interval: give end_s")
    else:
        step = statistics.median(b - a for a, b in itertools.pairwise(times))
        end = min(max(last + step, math.nextafter(last, math.inf)), MAX_SECONDS)
        if end <= last:
            raise ValueError(f"the last frame is at {MAX_SECONDS} s, the latest: give end_s")
    out: list[RoomInterval] = []
    k = 0
    n = len(times)
    while k < n:
        room = rooms[k]
        j = k
        while j + 1 < n and rooms[j + 1] == room:
            j += 1
        if room is not None:
            out.append(RoomInterval(times[k], times[j + 1] if j + 1 < n else end, room))
        k = j + 1
    return tuple(out)
