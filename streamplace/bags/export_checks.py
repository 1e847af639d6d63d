"""The outputs :mod:`.export` may write, and the checks it makes before writing one.

- :data:`FORMATS` (:data:`ExportFormat`): the recording kinds; :func:`rooms_path`: where
  a recording's rooms file goes (``<out>/ROOMS.csv`` in a rosbag2 folder,
  ``<name>.rooms.csv`` beside a ROS 1 ``<name>.bag``);
- :data:`EXPORT_KEY` and :data:`CALLERID`: the marks of a recording :mod:`.export` wrote;
  :func:`is_exported_rosbag2` and :func:`is_exported_rosbag1` tell one by them (False for
  anything else, a damaged or unreadable file included);
- :func:`check_export`: the refusals of :mod:`.export`'s docstring ("Outputs"), each one
  :class:`~streamplace.errors.UsageError` line: a name of the wrong kind, an output inside
  an input sequence folder or holding one, a symbolic link, an existing output without
  ``force`` or, with it, one that is not a previous export of the same kind (beside a
  ``.bag``, a file that is not a rooms file), a folder that is missing or takes no new
  files. Besides a probe folder made and removed beside the output, it only removes the
  stale temporaries of stopped runs there (with a warning).

These are re-exported by :mod:`.export`, their historical home.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Literal, get_args

from streamplace.atomic import refuse_link, remove_stale, temp_name
from streamplace.bags.rooms import ROOMS_FILE, read_rooms
from streamplace.errors import DatasetError, UsageError

#: The recording kinds :func:`~streamplace.bags.export.export_sequence` writes.
ExportFormat = Literal["rosbag2", "rosbag2-sqlite3", "rosbag1"]
FORMATS: tuple[ExportFormat, ...] = get_args(ExportFormat)

#: The ``custom_data`` key of a rosbag2 folder :mod:`.export` wrote (its value: JSON, where
#: the drive came from).
EXPORT_KEY = "streamplace.export"
#: The ``callerid`` of every connection of a ROS 1 bag :mod:`.export` wrote.
CALLERID = "/streamplace_export"
#: The ROS 1 bag's first line.
_ROSBAG1_MAGIC = b"#ROSBAG V2.0\n"

#: Name endings: a ROS 1 bag; the rooms file beside it.
BAG_SUFFIX = ".bag"
ROOMS_SUFFIX = ".rooms.csv"
#: Endings that name a file, refused for a rosbag2 folder.
_FILE_SUFFIXES = (".bag", ".mcap", ".db3")


def _checked_format(fmt: str) -> ExportFormat:
    for known in FORMATS:
        if fmt == known:
            return known
    raise UsageError(f"{{fmt}} {fmt}: give one of {', '.join(FORMATS)}", "fmt")


def rooms_path(out: Path, fmt: str) -> Path:
    """Where the rooms file of the recording ``out`` goes: ``<out>/ROOMS.csv`` in a rosbag2
    folder, ``<name>.rooms.csv`` beside a ROS 1 ``<name>.bag``."""
    out = Path(out)
    if _checked_format(fmt) == "rosbag1":
        return out.with_name(out.stem + ROOMS_SUFFIX)
    return out / ROOMS_FILE


# --- checking the output ---------------------------------------------------------------


def check_export(
    out: Path,
    fmt: str,
    *,
    force: bool = False,
    inputs: Sequence[Path] = (),
) -> None:
    """Refuse, in one :class:`UsageError` line, an output
    :func:`~streamplace.bags.export.export_sequence` must not write (:mod:`.export`'s
    docstring, "Outputs"): a name of the wrong kind, one inside an input sequence folder of
    ``inputs`` or holding one, a symbolic link, an existing output without ``force`` or,
    with it, one :mod:`.export` did not write in the same kind, a folder that does not
    exist or takes no new files. Stale temporaries of stopped runs beside it are removed
    (with a warning)."""
    kind = _checked_format(fmt)
    out = Path(out)
    _check_name(out, kind)
    for source in inputs:
        if _within(out, Path(source)):
            raise UsageError(
                f"{out}: the output would be inside the input sequence folder {source}; "
                "choose another"
            )
        if _within(Path(source), out):
            raise UsageError(f"{out}: holds the input sequence folder {source}; choose another")
    _check_recording(out, kind, force)
    rooms = rooms_path(out, kind) if kind == "rosbag1" else None
    if rooms is not None:
        _check_rooms_file(rooms, force)
    folder = out.parent
    if not folder.is_dir():
        raise UsageError(f"{out}: output folder {folder} does not exist")
    remove_stale(out)
    if rooms is not None:
        remove_stale(rooms)
    _probe(out)


def _check_name(out: Path, kind: ExportFormat) -> None:
    if kind == "rosbag1" and out.suffix != BAG_SUFFIX:
        raise UsageError(
            f"{out}: a ROS 1 recording is a .bag file; give a name ending in .bag "
            "(pack and info know a ROS 1 bag by it)"
        )
    if kind != "rosbag1" and out.suffix in _FILE_SUFFIXES:
        raise UsageError(
            f"{out}: a rosbag2 recording is a folder; give a folder name, not one ending in "
            f"{out.suffix}" + (" (or {fmt} rosbag1)" if out.suffix == BAG_SUFFIX else ""),
            "fmt",
        )
    if out.name in ("", ".", ".."):
        raise UsageError(f"{out}: give the name of the recording to write")


def _within(path: Path, folder: Path) -> bool:
    """Whether ``path`` is ``folder`` or inside it (both resolved through links)."""
    inner, outer = _resolved(path), _resolved(folder)
    return inner == outer or outer in inner.parents


def _resolved(path: Path) -> Path:
    try:
        return path.resolve()
    except (OSError, RuntimeError):
        return Path(os.path.abspath(path))


def _check_recording(out: Path, kind: ExportFormat, force: bool) -> None:
    refuse_link(out, folder=True)
    if not out.exists():
        return
    if not force:
        raise UsageError(f"{out}: output exists; pass {{force}} to replace it", "force")
    if kind == "rosbag1":
        if is_exported_rosbag1(out):
            return
        what = "a ROS 1 bag streamplace exported"
    else:
        if is_exported_rosbag2(out):
            return
        what = "a rosbag2 folder streamplace exported"
    raise UsageError(
        f"{out}: not {what}; {{force}} replaces only such an output, so it is left as it "
        "is: choose another {output}",
        "force",
        "output",
    )


def _check_rooms_file(path: Path, force: bool) -> None:
    refuse_link(path, folder=True)
    if path.is_dir():
        raise UsageError(
            f"{path}: is a folder, where the rooms file goes; choose another {{output}}", "output"
        )
    if not path.exists():
        return
    if not force:
        raise UsageError(f"{path}: output exists; pass {{force}} to replace it", "force")
    if not path.is_file():
        raise UsageError(f"{path}: is not a regular file, where the rooms file goes")
    try:
        read_rooms(path)
    except DatasetError:
        raise UsageError(
            f"{path}: not a rooms file; {{force}} replaces only a rooms file here, so it is "
            "left as it is: choose another {output}",
            "force",
            "output",
        ) from None


def _probe(out: Path) -> None:
    """A temporary folder made and removed beside ``out``: a folder that takes no new files
    is refused before any work."""
    probe = out.parent / temp_name(out)
    try:
        probe.mkdir()
    except OSError as exc:
        raise _cannot_write(out, exc) from None
    probe.rmdir()


def _cannot_write(out: Path, exc: OSError) -> UsageError:
    return UsageError(f"{out}: cannot write here: {exc.strerror or type(exc).__name__}")


def is_exported_rosbag2(path: Path) -> bool:
    """Whether ``path`` is a rosbag2 folder :mod:`.export` wrote: its ``metadata.yaml`` (a
    regular file) holds :data:`EXPORT_KEY` in ``custom_data``."""
    from ruamel.yaml import YAML

    path = Path(path)
    meta = path / "metadata.yaml"
    if path.is_symlink() or not path.is_dir() or meta.is_symlink() or not meta.is_file():
        return False
    try:
        doc = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))
        custom = doc["rosbag2_bagfile_information"]["custom_data"]
        return isinstance(custom, dict) and EXPORT_KEY in custom
    except Exception:  # unreadable, not YAML, another layout: not one of ours
        return False


def is_exported_rosbag1(path: Path) -> bool:
    """Whether ``path`` is a ROS 1 bag :mod:`.export` wrote: a regular file that rosbags opens,
    every connection's ``callerid`` :data:`CALLERID`."""
    from rosbags.rosbag1 import Reader

    path = Path(path)
    if path.is_symlink() or not path.is_file():
        return False
    try:
        with path.open("rb") as f:
            if f.read(len(_ROSBAG1_MAGIC)) != _ROSBAG1_MAGIC:
                return False
        with Reader(path) as reader:
            connections = list(reader.connections)
            return bool(connections) and all(
                getattr(c.ext, "callerid", None) == CALLERID for c in connections
            )
    except Exception:  # a damaged or foreign file: not one of ours
        return False
