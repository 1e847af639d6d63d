"""COLD's names: rooms, labels, image names, sequence folder names, poses (Ullah et al.
2007, "The COLD Database").

- :data:`CATEGORIES`, :data:`CONDITIONS`, :data:`PARTS`, :data:`LABS`: COLD's vocabulary;
- :class:`PlaceLabel`: a room label such as ``2PO1-A`` (category, instance, part);
- :func:`parse_image_name` / :func:`format_image_name`: ``t<sec>.<usec>_x<x>_y<y>_a<yaw>.jpeg``,
  the capture time (exact, in ns) and the localization pose;
- :data:`SEQUENCE_RE` / :func:`sequence_name`: ``seq<N>_<cond><K>``;
- :func:`format_places_line`: a line of ``places.lst``.
"""

from __future__ import annotations

import math
import re
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO, NamedTuple

from streamplace.errors import DatasetError, where

#: Room category codes of COLD, with their names.
CATEGORIES: dict[str, str] = {
    "CR": "corridor",
    "PA": "printer area",
    "1PO": "one-person office",
    "2PO": "two-person office",
    "LO": "large office",
    "ST": "stairs area",
    "TL": "toilet",
    "KT": "kitchen",
    "LAB": "lab",
    "TR": "terminal room",
    "RL": "robotics lab",
    "CNR": "conference room",
    "BO": "book room",
    "MR": "meeting room",
}

CONDITIONS: tuple[str, ...] = ("cloudy", "night", "sunny")
#: The parts of a COLD lab (``part_a``, ``part_b``); Ljubljana has none.
PARTS: tuple[str, ...] = ("A", "B")
#: The latest capture time a log can hold (MCAP times are unsigned 64-bit nanoseconds;
#: this keeps them inside a signed one too).
MAX_STAMP_NS = 2**63 - 1
LABS: tuple[str, ...] = ("saarbruecken", "freiburg", "ljubljana")

# Every pattern is ASCII (\d is 0-9 only, not every script's digits, which int() reads) and
# ends at \Z (a "$" also matches before a final newline, as in a folder name "seq1_cloudy1\n").
_NUM = r"-?\d+(?:\.\d*)?"
_IMAGE_RE = re.compile(
    rf"^t(?P<sec>\d+)\.(?P<usec>\d{{1,6}})_x(?P<x>{_NUM})_y(?P<y>{_NUM})_a(?P<a>{_NUM})\.jpe?g\Z",
    re.ASCII,
)
# Longest codes first so that "1PO" wins over a shorter prefix.
_LABEL_RE = re.compile(
    r"^(?P<cat>"
    + "|".join(sorted((re.escape(c) for c in CATEGORIES), key=len, reverse=True))
    + r")(?P<inst>\d*)(?:-(?P<part>[A-Z]))?\Z",
    re.ASCII,
)
#: The longest line read from ``places.lst`` or ``odom.tdf``: COLD's are under 100 bytes, so
#: a longer one is not a line of these files (and is not read whole, nor quoted whole).
MAX_LINE_BYTES = 4096
#: A sequence folder's name, ``seq<N>_<cond><K>`` (e.g. ``seq2_night1``).
SEQUENCE_RE = re.compile(r"^seq(?P<num>\d+)_(?P<cond>cloudy|night|sunny)(?P<k>\d+)\Z", re.ASCII)
#: The file that marks a sequence folder as rendered by the COLD twin.
TWIN_MARKER = "twin.json"


def sequence_name(number: int, condition: str, run: int) -> str:
    """The folder name of sequence ``number`` under ``condition``, run ``run``: the inverse
    of :data:`SEQUENCE_RE` (COLD: ``seq<N>_<cond><K>``)."""
    return f"seq{number}_{condition}{run}"


def path_kind(number: int) -> str:
    """COLD's odd sequences follow the standard path, even ones the extended path."""
    return "standard" if number % 2 == 1 else "extended"


class Pose(NamedTuple):
    """A planar pose: position in metres, heading in radians."""

    x: float
    y: float
    yaw: float


class PlaceLabel(NamedTuple):
    """A COLD room label such as ``2PO1-A``: category ``2PO``, instance ``1``, part ``A``.

    Ljubljana labels have no part; ``part`` is then ``""``.
    """

    text: str
    category: str
    instance: str
    part: str

    @property
    def room(self) -> str:
        """The room without the part suffix, e.g. ``2PO1``."""
        return self.category + self.instance

    @classmethod
    def parse(cls, text: str) -> PlaceLabel:
        """Parse a label; raise :class:`ValueError` on anything that is not a COLD label."""
        m = _LABEL_RE.match(text)
        if m is None:
            raise ValueError(f"{text!r} is not a COLD room label (<category><instance>-<part>)")
        return cls(text, m["cat"], m["inst"], m["part"] or "")


class ImageName(NamedTuple):
    """What an image name ``t<sec>.<usec>_x<x>_y<y>_a<yaw>.jpeg`` holds."""

    stamp_ns: int
    pose: Pose


def parse_image_name(name: str) -> ImageName:
    """Parse an image name; raise :class:`ValueError` when it does not match the COLD form.

    The timestamp is kept exact, as integer nanoseconds (``sec * 1e9 + usec * 1e3``).
    """
    m = _IMAGE_RE.match(name)
    if m is None:
        raise ValueError(f"{name!r} is not a COLD image name (t<sec>.<usec>_x<x>_y<y>_a<yaw>.jpeg)")
    usec = int(m["usec"].ljust(6, "0"))
    stamp_ns = int(m["sec"]) * 1_000_000_000 + usec * 1_000
    if stamp_ns > MAX_STAMP_NS:
        raise ValueError(f"{name!r}: time t{m['sec']} is out of range")
    pose = Pose(float(m["x"]), float(m["y"]), float(m["a"]))
    if not all(math.isfinite(v) for v in pose):
        raise ValueError(f"{name!r}: the pose in the image name is not finite")
    return ImageName(stamp_ns, pose)


def format_image_name(stamp_ns: int, pose: Pose, decimals: int = 6) -> str:
    """The COLD image name for a capture time and pose; the inverse of :func:`parse_image_name`.

    ``stamp_ns`` must be a whole number of microseconds, as in COLD.
    """
    if stamp_ns < 0 or stamp_ns % 1_000:
        raise ValueError(f"stamp {stamp_ns} ns is not a non-negative whole number of microseconds")
    sec, rest = divmod(stamp_ns, 1_000_000_000)
    x, y, a = (f"{v:.{decimals}f}" for v in pose)
    return f"t{sec}.{rest // 1_000:06d}_x{x}_y{y}_a{a}.jpeg"


def format_places_line(image_name: str, label: str) -> str:
    """One line of ``places.lst`` (without the newline)."""
    return f"{image_name} {label}"


def open_text(path: Path, kind: str, folder: str = "") -> BinaryIO:
    """``path`` opened for :func:`text_lines`, or a DatasetError naming it: a folder (a
    ``kind`` is a file; ``folder`` adds what its lines hold), a device or a pipe (reading
    one could hang or never end), a file that cannot be opened."""
    try:
        mode = path.stat().st_mode
    except OSError:
        mode = stat.S_IFREG  # open() below says what is wrong
    if stat.S_ISDIR(mode):
        raise DatasetError(f"{path}: a folder, not {_article(kind)} {kind}{folder}")
    if not stat.S_ISREG(mode):
        raise DatasetError(
            f"{path}: not a regular file (a device or a pipe), not {_article(kind)} {kind}"
        )
    try:
        return path.open("rb")
    except OSError as exc:
        raise DatasetError(f"{path}: cannot open {kind}: {exc.strerror}") from None


def _article(noun: str) -> str:
    return "an" if noun[:1] in "aeiou" else "a"


def text_lines(handle: BinaryIO, path: Path, kind: str, record: str) -> Iterator[tuple[int, str]]:
    """The lines of ``path``, a COLD text file (a ``kind``: label or odometry file) open in
    ``handle``, numbered from 1 and decoded as UTF-8. Read one at a time, so that an error
    names the line: one that cannot be read, is not UTF-8 or is longer than
    :data:`MAX_LINE_BYTES` (not ``record``: no line of COLD is) is a DatasetError."""
    lineno = 0
    while True:
        try:
            data = handle.readline(MAX_LINE_BYTES + 1)
        except OSError as exc:
            raise DatasetError(f"{path}: cannot read {kind}: {exc.strerror}") from None
        if not data:
            return
        lineno += 1
        if len(data) > MAX_LINE_BYTES and not data.endswith(b"\n"):
            raise DatasetError(
                f"{where(path, lineno)}: line longer than {MAX_LINE_BYTES} bytes; not {record}"
            )
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            raise DatasetError(f"{where(path, lineno)}: not UTF-8 text") from None
        yield lineno, text
