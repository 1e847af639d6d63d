"""Output folders a command owns: it writes only into a folder that is new, empty, or that
it made itself, and never replaces a file there that it did not write.

- :func:`claim` takes a folder for a command: a new or empty folder becomes its own, with
  a marker file (JSON: who made it, what was written there); a folder with the command's
  marker is its own already; any other folder is refused unless ``force``, which writes
  beside what is there (and replaces none of it);
- :meth:`OwnedFolder.take` records, before they are written, the files and sub-folders the
  command will write, and refuses one that exists and was not written by the command;
  :meth:`OwnedFolder.owned` says whether a path was (a sub-folder taken owns all below it).

The marker is written atomically (:func:`streamplace.atomic.atomic_file`); names are kept
relative to the folder, so the folder may be moved.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from streamplace.atomic import atomic_file
from streamplace.errors import UsageError

#: The marker's ``format`` field.
MARKER_FORMAT = "streamplace-folder"


@dataclass
class OwnedFolder:
    """A folder :func:`claim` took for the command ``by``; ``files`` are the paths (relative,
    POSIX) the command wrote or is writing there."""

    folder: Path
    marker: Path
    by: str
    files: set[str] = field(default_factory=set)

    def _relative(self, path: Path | str) -> str:
        path = Path(path)
        full = path if path.is_absolute() else Path.cwd() / path
        base = self.folder if self.folder.is_absolute() else Path.cwd() / self.folder
        try:
            rel = os.path.relpath(os.path.normpath(full), os.path.normpath(base))
        except ValueError:  # another drive (Windows)
            rel = os.pardir
        if rel == os.curdir or rel.split(os.sep)[0] == os.pardir:
            raise ValueError(f"{path} is not inside {self.folder}")
        return PurePosixPath(*Path(rel).parts).as_posix()

    def owned(self, path: Path | str) -> bool:
        """Whether ``path`` (inside the folder) was written by the command: it, or a
        folder above it, was taken."""
        parts = PurePosixPath(self._relative(path)).parts
        return any("/".join(parts[: i + 1]) in self.files for i in range(len(parts)))

    def take(self, *paths: Path | str) -> None:
        """Record ``paths`` (inside the folder) as the command's, before writing them.
        One that exists (a link included) and was not written by the command is refused
        with a one-line UsageError, and nothing is recorded."""
        for path in paths:
            p = Path(path)
            if (p.exists() or p.is_symlink()) and not self.owned(p):
                raise UsageError(
                    f"{p}: was not written by {self.by}; it is left as it is: move it away "
                    f"or give {self.by} another folder"
                )
        new = {self._relative(p) for p in paths} - self.files
        if new:
            self.files |= new
            self._save()

    def _save(self) -> None:
        doc = {"format": MARKER_FORMAT, "by": self.by, "files": sorted(self.files)}
        with atomic_file(self.marker, force=True) as stream:
            stream.write((json.dumps(doc, indent=1) + "\n").encode())


def claim(
    folder: Path | str, *, force: bool = False, marker_name: str, by: str = "streamplace"
) -> OwnedFolder:
    """Take ``folder`` for the command ``by`` (made, with its parents, when missing).

    Refused, each with a one-line UsageError naming the folder: a path that is not a
    folder; a marker that is not ``by``'s (another command's, damaged, a link); and,
    unless ``force``, a folder that is not empty and has no marker. With ``force`` such a
    folder is taken owning nothing, so :meth:`OwnedFolder.take` still refuses every file
    that was there. The marker is written by the first :meth:`OwnedFolder.take`: a refused
    command leaves no trace."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"{folder}: cannot make the work folder: is not a folder")
    marker = folder / marker_name
    if marker.is_symlink() or (marker.exists() and not marker.is_file()):
        raise UsageError(f"{marker}: is not a marker file of {by}; give another folder")
    if marker.is_file():
        return OwnedFolder(folder, marker, by, _read_marker(marker, by))
    try:
        folder.mkdir(parents=True, exist_ok=True)
        entries = list(folder.iterdir())
    except OSError as exc:
        raise UsageError(f"{folder}: cannot make the work folder: {exc.strerror or exc}") from None
    if entries and not force:
        raise UsageError(
            f"{folder}: is not empty and was not made by {by}; give a new or empty folder, "
            "or pass --force to write beside what is there (none of it is replaced)"
        )
    return OwnedFolder(folder, marker, by)  # the marker appears with the first take


def _read_marker(marker: Path, by: str) -> set[str]:
    try:
        doc = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise UsageError(
            f"{marker}: damaged marker file ({type(exc).__name__}); give another folder"
        ) from None
    files = doc.get("files") if isinstance(doc, dict) else None
    if (
        not isinstance(doc, dict)
        or doc.get("format") != MARKER_FORMAT
        or doc.get("by") != by
        or not isinstance(files, list)
        or not all(isinstance(f, str) for f in files)
    ):
        raise UsageError(f"{marker}: is not a marker file of {by}; give another folder")
    return set(files)
