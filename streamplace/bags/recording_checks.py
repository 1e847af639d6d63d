"""Opening a ROS recording (:func:`open_recording`, the entry to :mod:`.recording`), and
what is wrong with one that rosbags cannot read, in one line: a damaged or cut-off file, a
folder that is not a recording, a split rosbag2 recording that lacks one of its files.

rosbags reads no container past damage: a cut-off ``.mcap`` has no footer (rosbags needs
it), a cut-off ``.bag`` has no index (it is at the end), a cut-off or corrupt ``.db3`` is
"malformed" to sqlite3. :func:`describe_damage` says what rosbags' error on opening such a
file means, naming the tool that copies out what it holds (``mcap recover``,
``rosbag reindex``, sqlite3's ``.recover``); :func:`_unreadable` finds which file of a
rosbag2 folder (or of several ``.bag`` files) is the damaged one, by opening each on its
own.

A split rosbag2 recording is read only whole (:func:`_check_split`): a file its
``metadata.yaml`` lists (:func:`listed_files`) that is missing is refused before anything
is read, and a storage file beside it that it does not list is said (rosbags would not read
it). :func:`not_a_recording_folder` says why a folder without ``metadata.yaml`` is not one,
and what it holds when that says what was meant.

What each says is one line naming the file or folder (rosbags' own words, the first line
of its error, in brackets); a refusal is one :class:`~streamplace.errors.RecordingError`.
No message is read here, and only :func:`_unreadable` opens a file with rosbags.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Sequence
from itertools import islice
from pathlib import Path, PurePath
from typing import Any

from streamplace.bags.kinds import ros1_files
from streamplace.bags.recording import ReaderOpenError, Recording, first_line, recording_name
from streamplace.errors import RecordingError, StreamplaceWarning

#: The suffixes of rosbag2's storage files.
STORAGE_SUFFIXES = (".mcap", ".db3")
#: How many entries of a folder that is not a recording are looked at for a hint.
_LOOKED_AT = 1000


def listed_files(folder: Path) -> list[Path] | None:
    """The storage files a rosbag2 folder's ``metadata.yaml`` lists, as rosbags finds them
    (by name, in the folder); None when it cannot be read here (rosbags then says why)."""
    try:
        text = (folder / "metadata.yaml").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    names = _listed_names(text)
    return None if names is None else [folder / name for name in names]


@functools.lru_cache(maxsize=64)
def _listed_names(text: str) -> tuple[str, ...] | None:
    """:func:`listed_files`' names in a ``metadata.yaml`` text, parsed once per text (a
    YAML parse is not free, and a recording is opened more than once)."""
    from ruamel.yaml import YAML

    try:
        doc = YAML(typ="safe").load(text)
        names = doc["rosbag2_bagfile_information"]["relative_file_paths"]
        return tuple(PurePath(str(name)).name for name in names)
    except Exception:  # not YAML, not rosbag2's: rosbags' message is better
        return None


def _check_split(folder: Path) -> None:
    """A rosbag2 folder is read only whole: :class:`RecordingError` for a file its
    ``metadata.yaml`` lists that is missing; a warning for a storage file beside it that it
    does not list (rosbags reads only those it lists)."""
    files = listed_files(folder)
    if files is None:
        return
    missing = [f for f in files if not f.exists()]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise RecordingError(
            f"{missing[0]}{more}: missing: {folder / 'metadata.yaml'} lists it among the "
            f"recording's {len(files)} files (a split recording is read only whole)"
        )
    listed = {f.name for f in files}
    try:
        beside = sorted(
            p.name
            for p in islice(folder.iterdir(), _LOOKED_AT)
            if p.suffix in STORAGE_SUFFIXES and p.name not in listed
        )
    except OSError:
        return
    if beside:
        more = f" (and {len(beside) - 1} more)" if len(beside) > 1 else ""
        warnings.warn(
            StreamplaceWarning(
                f"{folder / beside[0]}{more}: not listed in {folder / 'metadata.yaml'}: not "
                "read (`ros2 bag reindex` rewrites metadata.yaml from the files present)"
            ),
            stacklevel=2,
        )


def _unreadable(files: Sequence[Path]) -> tuple[Path, BaseException] | None:
    """The first of ``files`` (rosbag2 storage files or ROS 1 bags) that rosbags cannot
    open on its own, and why; None: each opens."""
    from rosbags.rosbag1 import Reader as Reader1
    from rosbags.rosbag2 import Reader as Reader2

    for path in files:
        try:
            reader: Any = Reader1(path) if path.suffix == ".bag" else Reader2(path)
            reader.open()
        except Exception as exc:
            return path, exc
        reader.close()
    return None


#: rosbags' words for a file cut short or damaged, by container: (its words, what to say).
_DAMAGE: dict[str, tuple[tuple[str, ...], str]] = {
    ".mcap": (
        ("end magic", "footer", "summary offset", "truncated record"),
        "cut short or damaged: the MCAP file has no valid footer and index, which rosbags "
        "needs ({why}); `mcap recover` copies out what it holds",
    ),
    ".bag": (
        ("index", "header could not be read", "got only", "could not read"),
        "cut short or damaged: the bag's index at its end cannot be read ({why}); "
        "`rosbag reindex` rebuilds it",
    ),
    ".db3": (
        ("malformed", "not a database"),
        "damaged or cut short: sqlite3 cannot read the database ({why}); sqlite3's "
        "`.recover` copies out what it holds",
    ),
}


def describe_damage(path: Path, exc: BaseException) -> str:
    """What rosbags' error ``exc`` on opening the file ``path`` means, in a person's words
    (its own words in brackets)."""
    why = first_line(exc).removesuffix(".")
    if why.startswith("Cannot open database ") and ": " in why:  # sqlite3's words follow
        why = why.rsplit(": ", 1)[-1]
    try:
        empty = path.is_file() and path.stat().st_size == 0
    except OSError:
        empty = False
    if empty or "seems to be empty" in why:
        return "an empty file, not a recording"
    if "not indexed" in why:
        return "not indexed (its recording did not close it): `rosbag reindex` rebuilds the index"
    if "missing tables" in why:
        return f"not a rosbag2 database ({why})"
    if "file magic is invalid" in why.lower():
        return f"not a {_FORMATS.get(path.suffix, 'ROS recording')} ({why})"
    words, said = _DAMAGE.get(path.suffix, ((), ""))
    if any(w in why.lower() for w in words):
        return said.format(why=why)
    return f"not a readable ROS recording ({why})"


#: The formats, by suffix, for a file whose first bytes are not its format's.
_FORMATS = {".mcap": "MCAP file", ".bag": "ROS 1 bag", ".db3": "sqlite3 database"}


def not_a_recording_folder(path: Path, *, cold: bool = False) -> str:
    """Why the folder ``path`` (without ``metadata.yaml``) is not a recording, in one line:
    what a rosbag2 folder needs (and, with ``cold``, for a command that reads COLD sequence
    folders too, what those need), and what it holds when that says what was meant."""
    rosbag2 = "metadata.yaml beside its .mcap or .db3 files"
    text = (
        f"{path}: neither a COLD sequence folder (named seq<N>_<cond><K>, holding "
        f"localization/places.lst and std_cam/) nor a rosbag2 folder ({rosbag2})"
        if cold
        else f"{path}: is a folder, not a rosbag2 recording ({rosbag2})"
    )
    try:
        entries = sorted(islice(path.iterdir(), _LOOKED_AT))
    except OSError:
        return text
    if not entries:
        return f"{text}; it is empty"
    stores = [p for p in entries if p.suffix in STORAGE_SUFFIXES and p.is_file()]
    if stores:  # (a folder of ROS 1 .bag files is a recording: recording.ros1_files)
        return (
            f"{text}; it holds {stores[0]} but no metadata.yaml: give that file, or "
            "recreate metadata.yaml with `ros2 bag reindex`"
        )
    if not cold:
        return text
    from streamplace.cold.names import SEQUENCE_RE

    inner = [p for p in entries if p.is_dir()]
    for folder in inner[:20]:  # a lab's folder, or one of its part_a/part_b
        try:
            inner += [q for q in sorted(islice(folder.iterdir(), 100)) if q.is_dir()]
        except OSError:
            continue
    sequences = [p for p in inner if SEQUENCE_RE.match(p.name)]
    if sequences:
        return f"{text}; it holds COLD sequence folders: give those (e.g. {sequences[0]})"
    return text


def open_recording(paths: Sequence[Path], *, cold: bool = False) -> Recording:
    """Open a ROS recording: one rosbag2 folder or bare ``.mcap``/``.db3``, or one or more
    ROS 1 ``.bag`` files. :class:`RecordingError` for a path that is missing, a folder
    without ``metadata.yaml`` (``cold``: see :func:`not_a_recording_folder`), a split
    rosbag2 recording that lacks one of its files, a mix of kinds, or a recording rosbags
    cannot read."""
    paths = [Path(p) for p in paths]
    name = None
    if len(paths) == 1 and paths[0].is_dir() and ros1_files(paths[0]):
        name, paths = str(paths[0]), ros1_files(paths[0])  # a drive split into .bag files
    for path in paths:
        if not path.exists():
            raise RecordingError(f"{path}: no such file or folder")
        if path.is_dir() and not (path / "metadata.yaml").is_file():
            raise RecordingError(not_a_recording_folder(path, cold=cold))
    if len(paths) > 1 and not all(p.suffix == ".bag" for p in paths):
        raise RecordingError(
            f"{paths[1]}: several recordings are read together only as ROS 1 .bag files; "
            "give one rosbag2 folder or file at a time"
        )
    if paths[0].is_dir():
        _check_split(paths[0])
    files = (listed_files(paths[0]) or []) if paths[0].is_dir() else list(paths)
    try:
        return Recording(paths, files, name=name)
    except ReaderOpenError as refused:
        raise RecordingError(_open_problem(name, paths, files, refused.cause)) from None


def _open_problem(
    name: str | None, paths: Sequence[Path], files: Sequence[Path], exc: BaseException
) -> str:
    """One line on why rosbags cannot open the recording: naming the file that is
    damaged, found by opening each on its own when there are several (or a folder)."""
    shown = recording_name(paths, name)
    if len(files) > 1 or paths[0].is_dir():
        found = _unreadable(files)
        if found is not None:
            path, cause = found
            return f"{path}: {describe_damage(path, cause)}"
        return f"{shown}: not a readable ROS recording ({first_line(exc)})"  # its metadata
    return f"{shown}: {describe_damage(paths[0], exc)}"
