"""One colour per room, the same in every view: the decision tracks, the series, the bar
charts' legend series and the map. Rooms take the palette in the model's room order;
the states that are no room (a rejected frame, a skipped frame, a room the model does not
know, a frame without a label) are greys."""

from __future__ import annotations

#: A qualitative palette (Okabe-Ito, then Tableau), distinct for colour-blind readers first.
PALETTE: tuple[tuple[int, int, int], ...] = (
    (0, 114, 178),  # blue
    (230, 159, 0),  # orange
    (0, 158, 115),  # green
    (204, 121, 167),  # pink
    (86, 180, 233),  # sky
    (213, 94, 0),  # vermillion
    (240, 228, 66),  # yellow
    (148, 103, 189),  # purple
    (140, 86, 75),  # brown
    (188, 189, 34),  # olive
    (23, 190, 207),  # cyan
    (227, 119, 194),  # magenta
)

REJECTED = "rejected"  #: accepted track: the max posterior is below the threshold
SKIPPED = "skipped"  #: the frame's JPEG could not be decoded
NOT_A_ROOM = "other room"  #: truth: a room the model does not know
NO_LABEL = "no label"  #: truth: the log has no label for the frame

NON_ROOM_COLOURS: dict[str, tuple[int, int, int]] = {
    REJECTED: (170, 170, 170),
    SKIPPED: (40, 40, 40),
    NOT_A_ROOM: (110, 110, 110),
    NO_LABEL: (215, 215, 215),
}


def room_colour(index: int) -> tuple[int, int, int]:
    """The colour of room ``index`` (model order); the palette repeats past 12 rooms."""
    return PALETTE[index % len(PALETTE)]


def rgba(rgb: tuple[int, int, int], alpha: int = 255) -> int:
    """``0xRRGGBBAA`` as Rerun's colour components take it."""
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | alpha


def state_colours(rooms: tuple[str, ...]) -> dict[str, tuple[int, int, int]]:
    """Every state a decision track can take, with its colour: the rooms, then the greys."""
    out = {room: room_colour(i) for i, room in enumerate(rooms)}
    for name, colour in NON_ROOM_COLOURS.items():
        if name in out:
            raise ValueError(f"a room is named {name!r}, which is a reserved state name")
        out[name] = colour
    return out
