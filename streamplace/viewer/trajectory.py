"""The trajectory on the map: the growing piece of the path coloured by the filtered room
(:class:`Trajectory`), and the whole route, one strip per drive, at the end."""

from __future__ import annotations

from collections.abc import Sequence

import rerun as rr

from streamplace.viewer import paths as P  # noqa: N812
from streamplace.viewer.columns import set_time

#: Frames between two logs of the growing trajectory piece (each log sends the piece).
_PIECE_EVERY = 5

Point = tuple[float, float]


class Trajectory:
    """The path's bookkeeping: the segments of the current piece (one entity per span of
    frames, :func:`streamplace.viewer.paths.piece`), what of it was logged, and the route."""

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self._last_point: Point | None = None
        self._piece: list[tuple[Point, Point, int]] = []
        self._piece_path = ""
        self._piece_at: tuple[int, int] = (0, 0)  #: frame and time of its last segment
        self._piece_logged: tuple[str, int] = ("", 0)  #: the piece and length last logged
        self.route: list[Point] = []  #: every pose, in view coordinates
        self._drive_starts: list[int] = []

    def add(self, point: Point, cls: int, at: tuple[int, int], *, new_drive: bool) -> None:
        """The pose of the frame at ``at`` (frame, time), of filtered class ``cls``."""
        path = P.piece(at[0])
        if path != self._piece_path:
            self.log_piece()  # the previous piece, whole, at its last frame
            self._piece = []
            self._piece_path = path
        if new_drive:
            self._last_point = None
            self._drive_starts.append(len(self.route))
        if self._last_point is not None:
            self._piece.append((self._last_point, point, cls))
            self._piece_at = at
        self._last_point = point
        # the piece grows on the map every few frames (each log sends the whole piece)
        if len(self._piece) % _PIECE_EVERY == 0:
            self.log_piece()
        self.route.append(point)

    def log_piece(self) -> None:
        """Log the current trajectory piece as it stands, at the frame of its last segment."""
        if not self._piece or self._piece_logged == (self._piece_path, len(self._piece)):
            return
        strips, classes = _runs(self._piece)
        set_time(self.rec, *self._piece_at)
        self.rec.log(
            self._piece_path,
            rr.LineStrips2D(strips, class_ids=classes, radii=0.08, show_labels=False),
        )
        self._piece_logged = (self._piece_path, len(self._piece))

    def drives(self) -> list[list[Point]]:
        """The route, one strip per drive."""
        bounds = [*self._drive_starts[1:], len(self.route)]
        starts = self._drive_starts or [0]
        return [self.route[a:b] for a, b in zip(starts, bounds, strict=True)]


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
