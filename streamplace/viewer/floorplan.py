"""The twin's floor plans as the map draws them, read from the input logs' metadata.

A log ``pack`` made of a twin sequence holds one ``streamplace.floorplan`` record per
sequence (:mod:`streamplace.twin.plans.outline`): ``{"walls": [[x0, y0, x1, y1], ...],
"rooms": [[label, x, y], ...]}`` in metres in the map frame. A replay (and
``view``) hands the :class:`~.recording.RerunSink` the metadata it read
(:func:`floor_plans_of`); :func:`parse_outline` checks one. A plan that is not
that shape, or holds a coordinate that is not a finite number of metres a map can hold
(NaN, an infinity, beyond :data:`MAX_METRES`), is not drawn and said in one warning line
naming the log, its sequence and the first thing wrong: a map without it, never a map
drawn from part of it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from streamplace.cold import PlaceLabel
from streamplace.logs import FLOORPLAN_METADATA

#: The largest coordinate a floor plan may hold, in metres: 10,000 km, far beyond a
#: building's map frame, and far inside the float32 Rerun stores, so that no value
#: overflows (a numpy RuntimeWarning) when it is drawn.
MAX_METRES = 1e7

Point = tuple[float, float]
_ENDS = ("x0", "y0", "x1", "y1")


@dataclass(frozen=True)
class Outline:
    """A floor plan in view coordinates (the map's y turned down, as the poses are)."""

    walls: tuple[tuple[Point, Point], ...]
    names: tuple[tuple[str, Point], ...]  #: (COLD label, where its name stands)

    def rooms(self) -> tuple[str, ...]:
        """Each name's room (the label without its part, as the model's rooms are)."""
        return tuple(PlaceLabel.parse(label).room for label, _ in self.names)


class OutlineError(ValueError):
    """What is wrong with a floor plan record (the message says it, without the log)."""


def _coordinate(value: object, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise OutlineError(f"{what} is not a number (got {_shown(value)})")
    try:
        number = float(value)
    except OverflowError:  # an integer of hundreds of digits
        number = math.inf
    if not math.isfinite(number):
        raise OutlineError(f"{what} is not a finite number (got {_shown(value)})")
    if abs(number) > MAX_METRES:
        raise OutlineError(f"{what} is {number:g} m, beyond the {MAX_METRES:g} m a map can hold")
    return number


def _shown(value: object) -> str:
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def parse_outline(text: str) -> Outline:
    """The floor plan in the JSON ``text`` of a ``streamplace.floorplan`` record; raises
    :class:`OutlineError` naming the first thing wrong with it."""
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError):
        raise OutlineError("its 'json' field is not JSON") from None
    if not isinstance(doc, dict):
        raise OutlineError(f"not a JSON object ({type(doc).__name__})")
    walls_doc, rooms_doc = doc.get("walls"), doc.get("rooms")
    if not isinstance(walls_doc, list):
        raise OutlineError("'walls' is not a list of [x0, y0, x1, y1]")
    if not isinstance(rooms_doc, list):
        raise OutlineError("'rooms' is not a list of [label, x, y]")
    walls: list[tuple[Point, Point]] = []
    for i, wall in enumerate(walls_doc):
        if not isinstance(wall, list) or len(wall) != 4:
            raise OutlineError(f"wall {i} is not [x0, y0, x1, y1] (got {_shown(wall)})")
        x0, y0, x1, y1 = (
            _coordinate(v, f"wall {i}'s {end}") for v, end in zip(wall, _ENDS, strict=True)
        )
        walls.append(((x0, -y0), (x1, -y1)))
    names: list[tuple[str, Point]] = []
    for i, room in enumerate(rooms_doc):
        if not isinstance(room, list) or len(room) != 3:
            raise OutlineError(f"room {i} is not [label, x, y] (got {_shown(room)})")
        label, x, y = room
        if not isinstance(label, str):
            raise OutlineError(f"room {i}'s label is not a string (got {_shown(label)})")
        try:
            PlaceLabel.parse(label)
        except ValueError as exc:
            raise OutlineError(f"room {i}: {exc}") from None
        names.append((label, (_coordinate(x, f"room {i}'s x"), -_coordinate(y, f"room {i}'s y"))))
    return Outline(tuple(walls), tuple(names))


def floor_plans_of(
    named: Iterable[tuple[Path | str, Sequence[tuple[str, Mapping[str, str]]]]],
    warn: Callable[[str], None],
) -> list[Outline]:
    """The distinct floor plans of inputs whose metadata records were read already, each
    ``(its name, its records)``, in order. A damaged one is left out and said with
    ``warn``, once per input and record text."""
    plans: list[Outline] = []
    seen: set[str] = set()
    said: set[tuple[str, str]] = set()
    for log, records in named:
        for name, doc in records:
            if name != FLOORPLAN_METADATA:
                continue
            text = doc.get("json")
            key = text if text is not None else ""
            if key in seen or (str(log), key) in said:
                continue
            try:
                if text is None:
                    raise OutlineError("no 'json' field")
                plan = parse_outline(text)
            except OutlineError as exc:
                said.add((str(log), key))
                sequence = doc.get("sequence")
                of = f" of {sequence}" if sequence else ""
                warn(
                    f"{log}: its floor plan ({FLOORPLAN_METADATA}{of}) is damaged: {exc}; "
                    "the map is drawn without it"
                )
                continue
            seen.add(key)
            plans.append(plan)
    return plans
