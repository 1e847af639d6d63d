"""Reader for the COLD database layout (Ullah et al. 2007, "The COLD Database").

A sequence folder holds::

    std_cam/t<sec>.<usec>_x<x>_y<y>_a<yaw>.jpeg   the camera images
    localization/places.lst                      "<image name> <room label>" per line
    odom_scans/odom.tdf                          wheel odometry (CURE text), optional

in the official layout ``cold-<lab>/part_<a|b>/seq<N>_<cond><K>/`` or flattened as
``<lab>/seq<N>_<cond><K>/``. The pose in an image name is the localization pose (metres,
radians, map frame). COLD has no fixed frame rate: frames come about 0.2 s apart, with
gaps of minutes, so every frame carries its own capture time.

The package: :mod:`~streamplace.cold.names` (labels, image and folder names, poses),
:mod:`~streamplace.cold.odometry` (``odom.tdf``), and here the sequence folder
(:func:`open_sequence`, :class:`ColdSequence`), ``places.lst`` (:func:`iter_places`) and
its frames (:class:`ColdFrame`). Every public name is importable from here.

What the reader refuses (a :class:`~streamplace.errors.DatasetError` naming the file, and
the line where there is one), because COLD never holds it:

- a sequence number or a run number of 0, or written with a leading zero: COLD counts
  both from 1 (``seq1_cloudy1``);
- labels without a part (``CR`` rather than ``CR-A``) in Saarbrücken and Freiburg, which
  are recorded in parts A and B with every label naming its part, and labels with a part
  in Ljubljana, which has none. The part comes from the ``part_<a|b>`` folder, or from
  the labels when the folder level is absent (the flattened layout). A lab COLD does not
  have may label either way, one way throughout;
- in ``places.lst``: two frames at one capture time (one camera takes one image at a time),
  an image listed twice, times that go backwards; CRLF line ends are read as LF;
- ``odom_scans`` that is not a folder, ``odom.tdf`` that is not a regular file or holds no
  readings, and readings whose times go backwards. A sequence without ``odom.tdf`` has no
  odometry;
- a ``places.lst`` or an image that is not a regular file (a folder, a device, a pipe:
  reading one would hang or never end).

The reader yields :class:`ColdFrame` records lazily; it reads no image bytes itself.
The twin (:mod:`streamplace.twin`) writes the same layout with :func:`format_image_name`,
:func:`format_places_line` and :func:`format_odom_line`.
"""

from __future__ import annotations

import re
import stat
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from streamplace.cold.names import (
    CATEGORIES,
    CONDITIONS,
    LABS,
    MAX_LINE_BYTES,
    MAX_STAMP_NS,
    PARTS,
    SEQUENCE_RE,
    TWIN_MARKER,
    ImageName,
    PlaceLabel,
    Pose,
    format_image_name,
    format_places_line,
    parse_image_name,
    path_kind,
    sequence_name,
    text_lines,
)
from streamplace.cold.odometry import OdomSample, format_odom_line, read_odometry
from streamplace.errors import DatasetError, where

__all__ = [
    "CATEGORIES",
    "CONDITIONS",
    "LABS",
    "MAX_IMAGE_BYTES",
    "MAX_LINE_BYTES",
    "MAX_STAMP_NS",
    "PARTED_LABS",
    "PARTS",
    "SEQUENCE_RE",
    "TWIN_MARKER",
    "ColdFrame",
    "ColdSequence",
    "ImageName",
    "OdomSample",
    "PlaceLabel",
    "Pose",
    "SequenceInfo",
    "format_image_name",
    "format_odom_line",
    "format_places_line",
    "iter_places",
    "open_sequence",
    "parse_image_name",
    "path_kind",
    "read_odometry",
    "sequence_name",
]

#: The COLD labs recorded in parts A and B, whose every label names its part (``CR-A``);
#: Ljubljana's labels have none, and a lab COLD does not have may do either.
PARTED_LABS: tuple[str, ...] = ("saarbruecken", "freiburg")

_PART_RE = re.compile(r"^part_(?P<part>[a-z])\Z", re.ASCII)
#: The largest image file read as a frame: COLD's 640x480 JPEGs are about 40 KB, and even
#: an uncompressed frame is under 1 MB; a larger file is not one (and is not read whole).
MAX_IMAGE_BYTES = 64 * 2**20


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
        """The original JPEG bytes; :class:`DatasetError` when the file is missing, is not
        a regular file (a folder, a device, a pipe), is larger than any camera frame
        (:data:`MAX_IMAGE_BYTES`) or does not start as a JPEG."""
        try:
            mode = self.image_path.stat().st_mode
        except FileNotFoundError:
            raise DatasetError(
                f"{self.image_path}: image listed in places.lst is missing"
            ) from None
        except OSError as exc:
            raise DatasetError(f"{self.image_path}: cannot read image: {exc.strerror}") from None
        if not stat.S_ISREG(mode):
            raise DatasetError(f"{self.image_path}: {_not_regular(mode)}, not an image file")
        try:
            with self.image_path.open("rb") as handle:
                data = handle.read(MAX_IMAGE_BYTES + 1)
        except OSError as exc:
            raise DatasetError(f"{self.image_path}: cannot read image: {exc.strerror}") from None
        if len(data) > MAX_IMAGE_BYTES:
            raise DatasetError(
                f"{self.image_path}: larger than {MAX_IMAGE_BYTES // 2**20} MiB, not a camera "
                "frame (COLD's are about 40 KB)"
            )
        if not data.startswith(b"\xff\xd8"):
            raise DatasetError(f"{self.image_path}: not a JPEG file (no SOI marker)")
        return data


def _not_regular(mode: int) -> str:
    """What a file of ``mode`` that is not a regular file is, in a few words."""
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a pipe"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "not a regular file"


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
    try:
        places_mode = places.stat().st_mode
    except OSError:
        raise DatasetError(f"{path}: no localization/places.lst in this sequence folder") from None
    if not stat.S_ISREG(places_mode):
        raise DatasetError(f"{places}: {_not_regular(places_mode)}, not a label file")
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
    if first is not None and not labelled and not part and lab in PARTED_LABS:
        raise DatasetError(
            f"{where(places, first.line)}: label {first.label.text} has no part; COLD's "
            f"{lab} labels name theirs ({first.label.room}-A or {first.label.room}-B), "
            "only Ljubljana's have none"
        )
    if first is not None and lab == "ljubljana" and (labelled or part):
        raise DatasetError(
            f"{where(places, first.line)}: label {first.label.text} "
            + (f"in folder {parent.name}" if part else "has a part")
            + f"; COLD's ljubljana has no parts (its labels are like {first.label.room})"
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
        first_line: dict[str, int] = {}  # image name -> line it was first listed on
        last_line = 0  # the line of the frame at last_ns
        for lineno, raw in text_lines(
            handle, places, "label file", "a places.lst line ('<image name> <room label>')"
        ):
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
