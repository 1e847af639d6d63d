"""Reader for the COLD database layout (Ullah et al. 2007, "The COLD Database").

A sequence folder holds::

    std_cam/t<sec>.<usec>_x<x>_y<y>_a<yaw>.jpeg   the camera images
    localization/places.lst                      "<image name> <room label>" per line
    odom_scans/odom.tdf                          wheel odometry (CURE text), optional

in the official layout ``cold-<lab>/part_<a|b>/seq<N>_<cond><K>/`` or flattened as
``<lab>/seq<N>_<cond><K>/``. The pose in an image name is the localization pose (metres,
radians, map frame). COLD has no fixed frame rate: frames come about 0.2 s apart, with
gaps of minutes, so every frame carries its own capture time.

What the reader refuses (a :class:`~streamplace.errors.DatasetError` naming the file, and
the line where there is one), because COLD never holds it:

- a sequence number or a run number of 0, or written with a leading zero: COLD counts
  both from 1 (``seq1_cloudy1``);
- labels without a part (``CR`` rather than ``CR-A``) outside Ljubljana: Saarbrücken and
  Freiburg are recorded in parts A and B, and every label names its part; only Ljubljana's
  have none. The part comes from the ``part_<a|b>`` folder, or from the labels when the
  folder level is absent (the flattened layout);
- in ``places.lst``: two frames at one capture time (one camera takes one image at a time),
  an image listed twice, times that go backwards; CRLF line ends are read as LF;
- ``odom_scans`` that is not a folder, ``odom.tdf`` that is not a file or holds no
  readings, and readings whose times go backwards. A sequence without ``odom.tdf`` has no
  odometry.

The reader yields :class:`ColdFrame` records lazily; it reads no image bytes itself.
The twin (:mod:`streamplace.twin`) writes the same layout with :func:`format_image_name`,
:func:`format_places_line` and :func:`format_odom_line`.

Size: over 400 lines because it is the whole COLD layout contract (folders, places.lst,
image names, labels, odom.tdf), read and written in one place.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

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
#: The one COLD lab whose labels have no part.
_PARTLESS_LAB = "ljubljana"

_NUM = r"-?\d+(?:\.\d*)?"
_IMAGE_RE = re.compile(
    rf"^t(?P<sec>\d+)\.(?P<usec>\d{{1,6}})_x(?P<x>{_NUM})_y(?P<y>{_NUM})_a(?P<a>{_NUM})\.jpe?g$"
)
# Longest codes first so that "1PO" wins over a shorter prefix.
_LABEL_RE = re.compile(
    r"^(?P<cat>"
    + "|".join(sorted((re.escape(c) for c in CATEGORIES), key=len, reverse=True))
    + r")(?P<inst>\d*)(?:-(?P<part>[A-Z]))?$"
)
#: A sequence folder's name, ``seq<N>_<cond><K>`` (e.g. ``seq2_night1``).
SEQUENCE_RE = re.compile(r"^seq(?P<num>\d+)_(?P<cond>cloudy|night|sunny)(?P<k>\d+)$")
#: The file that marks a sequence folder as rendered by the COLD twin.
TWIN_MARKER = "twin.json"
_PART_RE = re.compile(r"^part_(?P<part>[a-z])$")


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


# odom.tdf (CURE TimestampedData text): whitespace-separated fields; counting from 0,
# seconds are field 3, microseconds field 4, and x, y, theta are fields 8, 9 and 11.
_ODOM_MIN_FIELDS = 12


def format_odom_line(stamp_ns: int, pose: Pose) -> str:
    """One line of ``odom.tdf`` in the CURE field order that :func:`read_odometry` reads."""
    sec, rest = divmod(stamp_ns, 1_000_000_000)
    fields = ["ODOMETRY", "0", "0", str(sec), str(rest // 1_000), "3", "0", "0"]
    fields += [f"{pose.x:.6f}", f"{pose.y:.6f}", "0", f"{pose.yaw:.6f}"]
    return " ".join(fields)


@dataclass(frozen=True)
class OdomSample:
    """One wheel-odometry reading from ``odom.tdf``, in the odometry frame."""

    stamp_ns: int
    pose: Pose


@dataclass(frozen=True)
class ColdFrame:
    """One labelled camera frame of a COLD sequence. The JPEG is read only on demand."""

    index: int  #: position in places.lst, from 0
    stamp_ns: int  #: capture time, ns since the Unix epoch
    pose: Pose  #: localization pose from the image name, map frame
    label: PlaceLabel  #: ground-truth room
    image_path: Path  #: std_cam/<name>; may be absent when images are missing
    line: int = 0  #: the line of places.lst it is on, from 1 (0: not read from a file)

    @property
    def image_name(self) -> str:
        return self.image_path.name

    def read_jpeg(self) -> bytes:
        """The original JPEG bytes; :class:`DatasetError` when the file is missing or empty."""
        try:
            data = self.image_path.read_bytes()
        except FileNotFoundError:
            raise DatasetError(
                f"{self.image_path}: image listed in places.lst is missing"
            ) from None
        except OSError as exc:
            raise DatasetError(f"{self.image_path}: cannot read image: {exc.strerror}") from None
        if not data.startswith(b"\xff\xd8"):
            raise DatasetError(f"{self.image_path}: not a JPEG file (no SOI marker)")
        return data


@dataclass(frozen=True)
class SequenceInfo:
    """Where a sequence comes from, as its folder names tell."""

    path: Path  #: the sequence folder
    lab: str  #: e.g. "freiburg"
    name: str  #: e.g. "seq2_cloudy1"
    number: int  #: N of seqN
    condition: str  #: cloudy, night or sunny
    condition_index: int  #: K of <cond>K
    part: str  #: "A"/"B" from part_<a|b> or the labels; "" for Ljubljana

    @property
    def path_kind(self) -> str:
        """COLD's odd sequences follow the standard path, even ones the extended path."""
        return path_kind(self.number)


@dataclass(frozen=True)
class ColdSequence:
    """A COLD sequence folder: its identity, its frames (lazily) and its odometry."""

    info: SequenceInfo

    @property
    def places_path(self) -> Path:
        return self.info.path / "localization" / "places.lst"

    @property
    def odom_path(self) -> Path:
        return self.info.path / "odom_scans" / "odom.tdf"

    @property
    def image_dir(self) -> Path:
        return self.info.path / "std_cam"

    def frames(self) -> Iterator[ColdFrame]:
        """Yield the frames of places.lst in file order (which is time order). A label of
        another part than the sequence's (``CR-A`` in a part B sequence) is a
        :class:`DatasetError`."""
        part = self.info.part
        for frame in iter_places(self.places_path, self.image_dir):
            if frame.label.part != part:
                raise DatasetError(
                    f"{where(self.places_path, frame.line)}: frame {frame.index} "
                    f"({frame.image_name}) is labelled "
                    f"{frame.label.text}, but the sequence is "
                    + (f"part {part}" if part else "without parts")
                )
            yield frame

    def has_odometry(self) -> bool:
        """Whether the sequence has an ``odom.tdf`` (or an ``odom_scans`` that is not a
        folder): then :meth:`odometry` reads it, or says what is wrong with it."""
        folder = self.odom_path.parent
        if folder.exists() and not folder.is_dir():
            return True
        return self.odom_path.exists() or self.odom_path.is_symlink()

    def odometry(self) -> Iterator[OdomSample]:
        folder = self.odom_path.parent
        if folder.exists() and not folder.is_dir():
            raise DatasetError(f"{folder}: a file, not the folder of odom.tdf")
        return read_odometry(self.odom_path)

    def labels(self) -> list[str]:
        """The distinct labels of the sequence, in order of first appearance."""
        seen: dict[str, None] = {}
        for frame in self.frames():
            seen.setdefault(frame.label.text, None)
        return list(seen)


def open_sequence(path: Path | str) -> ColdSequence:
    """Open a sequence folder in the official or the flattened layout.

    Raises :class:`DatasetError` naming the folder when it is missing, when its name is not
    ``seq<N>_<cond><K>``, or when it has no ``localization/places.lst``.
    """
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path}: no such sequence folder")
    if not path.is_dir():
        raise DatasetError(f"{path}: not a folder (expected a COLD sequence folder)")
    resolved = path.resolve()
    m = SEQUENCE_RE.match(resolved.name)
    if m is None:
        raise DatasetError(
            f"{path}: folder name {resolved.name!r} is not a COLD sequence (seq<N>_<cond><K>)"
        )
    for digits, what in ((m["num"], "sequence number"), (m["k"], "run number")):
        if int(digits) == 0 or digits.startswith("0"):
            raise DatasetError(
                f"{path}: folder name {resolved.name!r} has {what} {digits}; COLD counts "
                "sequences and runs from 1, without leading zeros (seq1_cloudy1)"
            )
    places = resolved / "localization" / "places.lst"
    if not places.is_file():
        raise DatasetError(f"{path}: no localization/places.lst in this sequence folder")
    parent = resolved.parent
    part = ""
    pm = _PART_RE.match(parent.name)
    if pm is not None:  # official: cold-<lab>/part_<x>/seqN
        part = pm["part"].upper()
        if part not in PARTS:
            raise DatasetError(
                f"{path}: folder {parent.name!r} names part {part}; COLD labs have parts "
                f"{' and '.join(PARTS)} (part_a, part_b)"
            )
        lab = parent.parent.name
    else:  # flattened: <lab>/seqN
        lab = parent.name
    lab = lab.removeprefix("cold-").lower()
    if not _is_utf8(lab):
        raise DatasetError(f"{path}: lab folder name {lab!r} is not valid UTF-8; rename the folder")
    first = _first_frame(places)
    labelled = first.label.part if first is not None else ""
    if first is not None and not labelled and not part and lab != _PARTLESS_LAB:
        raise DatasetError(
            f"{where(places, first.line)}: label {first.label.text} has no part; COLD's "
            f"{lab} labels name theirs ({first.label.room}-A or {first.label.room}-B), "
            f"only {_PARTLESS_LAB}'s have none"
        )
    if part and labelled != part:
        raise DatasetError(
            f"{path}: the folder is {parent.name} but places.lst labels say "
            + (f"part {labelled}" if labelled else "no part")
            + f" (first label of {places})"
        )
    part = part or labelled
    info = SequenceInfo(
        path=path,
        lab=lab,
        name=resolved.name,
        number=int(m["num"]),
        condition=m["cond"],
        condition_index=int(m["k"]),
        part=part,
    )
    return ColdSequence(info)


def _is_utf8(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:  # a name's bytes that are not UTF-8, as surrogate escapes
        return False
    return True


def _first_frame(places: Path) -> ColdFrame | None:
    """The first frame of ``places.lst`` (its label gives the part: ``CR-A`` → ``A``)."""
    for frame in iter_places(places, places.parent):
        return frame
    return None


def iter_places(places: Path, image_dir: Path) -> Iterator[ColdFrame]:
    """Parse ``places.lst`` lazily into :class:`ColdFrame` records.

    Every malformed line is a :class:`DatasetError` naming ``file:line``; so are times that
    go backwards (COLD lists frames in time order), two frames at one time and an image
    listed twice.
    """
    try:
        handle = places.open("rb")
    except OSError as exc:
        raise DatasetError(f"{places}: cannot open label file: {exc.strerror}") from None
    with handle:
        last_ns = -1
        index = 0
        lineno = 0
        first_line: dict[str, int] = {}  # image name -> line it was first listed on
        last_line = 0  # the line of the frame at last_ns
        while True:
            try:
                data = handle.readline()
            except OSError as exc:
                raise DatasetError(f"{places}: cannot read label file: {exc.strerror}") from None
            if not data:
                break
            lineno += 1
            try:  # line by line, so that the error names the line the bad byte is on
                raw = data.decode("utf-8")
            except UnicodeDecodeError:
                raise DatasetError(f"{where(places, lineno)}: not UTF-8 text") from None
            line = raw.rstrip("\r\n")
            if not line.strip():
                continue
            parts = line.split()
            if len(parts) != 2:
                raise DatasetError(
                    f"{where(places, lineno)}: expected '<image name> <room label>', got {line!r}"
                )
            name, text = parts
            try:
                image = parse_image_name(name)
                label = PlaceLabel.parse(text)
            except ValueError as exc:
                raise DatasetError(f"{where(places, lineno)}: {exc}") from None
            if name in first_line:
                raise DatasetError(
                    f"{where(places, lineno)}: image {name} is listed twice "
                    f"(first on line {first_line[name]})"
                )
            first_line[name] = lineno
            if image.stamp_ns < last_ns:
                raise DatasetError(
                    f"{where(places, lineno)}: time goes backwards "
                    f"({name} comes after a later frame)"
                )
            if image.stamp_ns == last_ns:
                raise DatasetError(
                    f"{where(places, lineno)}: {name} has the capture time of the frame on "
                    f"line {last_line}; one camera takes one image at a time"
                )
            last_ns, last_line = image.stamp_ns, lineno
            yield ColdFrame(index, image.stamp_ns, image.pose, label, image_dir / name, lineno)
            index += 1


def read_odometry(path: Path) -> Iterator[OdomSample]:
    """Parse ``odom_scans/odom.tdf`` lazily. A :class:`DatasetError` names the file (and the
    line) when it is a folder, holds no readings, has a malformed line, or its times go
    backwards. Equal times are accepted: they keep the merge with the frames in order, and
    no real ``odom.tdf`` is at hand to show that COLD never has them."""
    if path.is_dir():
        raise DatasetError(f"{path}: a folder, not an odometry file")
    try:
        handle = path.open("rb")
    except OSError as exc:
        raise DatasetError(f"{path}: cannot open odometry file: {exc.strerror}") from None
    with handle:
        last_ns, last_line = -1, 0
        for lineno, raw_bytes in enumerate(handle, start=1):
            try:
                raw = raw_bytes.decode("utf-8")
            except UnicodeDecodeError:
                raise DatasetError(f"{where(path, lineno)}: not UTF-8 text") from None
            fields = raw.split()
            if not fields or fields[0].startswith("#"):
                continue
            if len(fields) < _ODOM_MIN_FIELDS:
                raise DatasetError(
                    f"{where(path, lineno)}: odometry record has {len(fields)} fields, "
                    f"expected at least {_ODOM_MIN_FIELDS}"
                )
            try:
                sec, usec = _integer(fields[3]), _integer(fields[4])
                pose = Pose(float(fields[8]), float(fields[9]), float(fields[11]))
            except ValueError:
                raise DatasetError(
                    f"{where(path, lineno)}: odometry time or pose is not a number"
                ) from None
            if not all(math.isfinite(v) for v in pose):
                raise DatasetError(f"{where(path, lineno)}: odometry pose is not finite")
            if not 0 <= usec < 1_000_000:
                raise DatasetError(f"{where(path, lineno)}: microseconds {usec} out of range")
            stamp_ns = sec * 1_000_000_000 + usec * 1_000
            if not 0 <= stamp_ns <= MAX_STAMP_NS:
                raise DatasetError(f"{where(path, lineno)}: odometry time {sec} s is out of range")
            if stamp_ns < last_ns:
                raise DatasetError(
                    f"{where(path, lineno)}: odometry time goes backwards ({sec}.{usec:06d} s "
                    f"comes after the reading on line {last_line})"
                )
            last_ns, last_line = stamp_ns, lineno
            yield OdomSample(stamp_ns, pose)
        if last_line == 0:
            raise DatasetError(f"{path}: no odometry readings in the file")


def _integer(text: str) -> int:
    """An integer written in ASCII digits, with an optional sign (not "1_0" or other
    scripts' digits, which int() takes); ValueError otherwise."""
    digits = text[1:] if text[:1] in "+-" else text
    if not (digits.isascii() and digits.isdigit()) or len(digits) > 30:
        raise ValueError(text)
    return int(text)
