"""The static layout of a replay's Rerun recording, logged once before its first frame:
the rooms' annotation context and colours (:mod:`.colours`), each track's states, the
series' names and styles, the pose's and heading's sizes, and the twin's floor plans the
inputs hold (:mod:`.floorplan`), under the trajectory.

``StateConfiguration`` is marked unstable in Rerun 0.41; the viewer uses it here and in
the tracks' columns (:mod:`.columns`, :mod:`.recording`) only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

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
from streamplace.viewer.floorplan import Outline


def log_scene(rec: rr.RecordingStream, rooms: tuple[str, ...], threshold: float) -> None:
    """Everything static but the floor plans, for ``rooms`` and the rejection ``threshold``."""
    n = len(rooms)
    extra = [REJECTED, SKIPPED, NOT_A_ROOM, NO_LABEL]
    rec.log(P.POSE, rr.Points2D.from_fields(radii=0.3, show_labels=False), static=True)
    rec.log(P.HEADING, rr.Arrows2D.from_fields(radii=0.08, show_labels=False), static=True)
    rec.log(
        "/",
        rr.AnnotationContext(
            [(i, room, room_colour(i)) for i, room in enumerate(rooms)]
            + [(n + k, name, NON_ROOM_COLOURS[name]) for k, name in enumerate(extra)]
        ),
        static=True,
    )
    _tracks(rec, rooms)
    colours = np.array([rgba(room_colour(i)) for i in range(n)], dtype=np.uint32)
    for path in (P.POSTERIOR_SERIES, P.BELIEF_SERIES):
        rec.log(path, rr.SeriesLines(names=list(rooms), colors=colours, widths=2.0), static=True)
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
            names=f"rejection threshold {threshold:.2f}", colors=rgba((220, 30, 30)), widths=1.5
        ),
        static=True,
    )


def _tracks(rec: rr.RecordingStream, rooms: tuple[str, ...]) -> None:
    """Each track's StateConfiguration: a room's colour is the same on every track, and in
    every other view."""
    states = state_colours(rooms)
    config = rr.StateConfiguration(
        values=list(states),
        labels=list(states),
        colors=np.array([rgba(c) for c in states.values()], dtype=np.uint32),
    )
    for name in P.TRACK_NAMES:
        rec.log(P.track(name), config, static=True)


def log_floor_plans(
    rec: rr.RecordingStream, plans: Sequence[Outline], rooms: tuple[str, ...]
) -> None:
    """The floor plans (walls and room names), static, under the trajectory."""
    index = {room: i for i, room in enumerate(rooms)}
    for k, plan in enumerate(plans):
        path = f"{P.FLOOR_PLAN}/{k}"
        rec.log(
            f"{path}/walls",
            rr.LineStrips2D(
                list(plan.walls), colors=rgba((170, 170, 170)), radii=0.05, draw_order=-2.0
            ),
            static=True,
        )
        rec.log(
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
