"""One interval of a rooms file (``ROOMS.csv``, whose format :mod:`.rooms` states),
:class:`RoomInterval`, and the rules every interval keeps, checked alike when a file is
read, when one is written and when a :class:`~.rooms.Rooms` is made.

On its own, an interval is a time span ``[start_s, end_s)`` with
``0 <= start_s < end_s <=`` :data:`MAX_SECONDS` and a COLD room label
(:func:`_interval_problem`, :func:`_room_problem`, with a hint for a label written in
another form: ``kitchen`` is ``KT``); after another, it starts at or after that one's end
(:func:`_order_problem`). Each of these gives what is wrong as a phrase (None when nothing
is), for its caller to place: after a rooms file's ``path:line``, or after ``interval 3``.
:func:`_check_intervals` applies them all to a labelling: the first interval that breaks
one (or whose room is not a string) is a :class:`ValueError` naming it, counted from 1.
A time in a message is written as a rooms file writes it (:func:`_fmt`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import NamedTuple

from streamplace.cold.names import CATEGORIES, MAX_STAMP_NS, PlaceLabel

#: The header line of a rooms file, the names of its three fields.
HEADER: tuple[str, str, str] = ("start_s", "end_s", "room")
HEADER_LINE = ",".join(HEADER)
#: The latest time a rooms file holds, in seconds: the latest a log can (2**63 - 1 ns).
MAX_SECONDS = MAX_STAMP_NS / 1e9

# Category names (lower case) -> code, for the hint on "kitchen" and the like.
_CODE_OF_NAME = {name: code for code, name in CATEGORIES.items()}
_QUOTE_MAX = 60


class RoomInterval(NamedTuple):
    """The robot was in ``room`` from ``start_s`` (included) to ``end_s`` (excluded),
    seconds from the recording's first message."""

    start_s: float
    end_s: float
    room: str  #: a COLD room label as written, e.g. ``CR-A``, ``1PO1``


def _quote(text: str) -> str:
    """``text`` quoted for a one-line message (control characters escaped), cut short."""
    if len(text) > _QUOTE_MAX:
        return repr(text[:_QUOTE_MAX]) + "..."
    return repr(text)


def _fmt(value: float) -> str:
    """A time as a rooms file writes it: the float's repr, the shortest decimal that reads
    back as the same float (``-0.0`` as ``0.0``)."""
    return repr(float(value) + 0.0)


def _interval_problem(interval: RoomInterval) -> str | None:
    """What is wrong with one interval on its own, None when nothing is."""
    start, end, room = interval
    for name, value in zip(HEADER[:2], (start, end), strict=True):
        if not math.isfinite(value):
            return f"{name} {value} is not finite"
    if end > MAX_SECONDS:  # start < end, below
        name, value = ("start_s", start) if start > MAX_SECONDS else ("end_s", end)
        return (
            f"{name} {_fmt(value)} is beyond the latest time of a recording "
            f"({_fmt(MAX_SECONDS)} s); times are in seconds"
        )
    if start < 0:
        return (
            f"start_s {_fmt(start)} is negative; times are seconds from the recording's "
            "first message, 0 or more"
        )
    if end <= start:
        return (
            f"end_s {_fmt(end)} is not after start_s {_fmt(start)}; an interval "
            "[start_s, end_s) needs end_s > start_s"
        )
    return _room_problem(room)


def _room_problem(room: str) -> str | None:
    try:
        PlaceLabel.parse(room)
    except ValueError:
        pass
    else:
        return None
    if not room:
        return "room is empty; give a COLD room label (e.g. CR-A, 1PO1-B, KT1)"
    return (
        f"room {_quote(room)} is not a COLD room label: <category><instance>[-<part>], "
        f"category one of {', '.join(CATEGORIES)} (e.g. CR-A, 1PO1-B, KT1)" + _room_hint(room)
    )


def _room_hint(room: str) -> str:
    """A suggestion for a room written in another form: the label in capitals, or the code
    of a category given by its name (``kitchen`` -> ``KT``)."""
    with_capitals = room.upper()
    if with_capitals != room:
        try:
            PlaceLabel.parse(with_capitals)
        except ValueError:
            pass
        else:
            return f"; codes are in capitals: {with_capitals}"
    m = re.match(r"(?P<name>.*?)[\s_-]*(?P<inst>\d*)\Z", room.strip(), re.ASCII)
    name = re.sub(r"[\s_-]+", " ", m["name"]).lower() if m else ""
    code = _CODE_OF_NAME.get(name)
    if code is None:
        return ""
    inst = m["inst"] if m else ""
    return f"; a {name} is {code} (e.g. {code}{inst or '1'})"


def _order_problem(previous: RoomInterval, interval: RoomInterval, previous_is: str) -> str | None:
    """What is wrong with ``interval`` coming after ``previous`` (``previous_is`` names it:
    "line 3", "interval 2"), None when nothing is."""
    if interval.start_s < previous.start_s:
        return (
            f"interval starts at {_fmt(interval.start_s)}, before the one on {previous_is} "
            f"(which starts at {_fmt(previous.start_s)}); list intervals in order of start_s"
        )
    if interval.start_s < previous.end_s:
        return (
            f"interval [{_fmt(interval.start_s)}, {_fmt(interval.end_s)}) overlaps the one on "
            f"{previous_is} ([{_fmt(previous.start_s)}, {_fmt(previous.end_s)})); an interval "
            "may start where the one before ends, not earlier"
        )
    return None


def _check_intervals(intervals: Sequence[RoomInterval], *, allow_empty: bool) -> None:
    """ValueError naming the first interval (counted from 1) a rooms file cannot hold."""
    if not intervals and not allow_empty:
        raise ValueError("no intervals: a rooms file holds at least one")
    for i, interval in enumerate(intervals):
        if not isinstance(interval.room, str):
            raise ValueError(f"interval {i + 1}: room {interval.room!r} is not a string")
        problem = _interval_problem(interval)
        if problem is None and i:
            problem = _order_problem(intervals[i - 1], interval, f"interval {i}")
        if problem:
            raise ValueError(f"interval {i + 1}: {problem}")
