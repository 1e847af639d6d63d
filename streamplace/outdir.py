"""Output folders a command owns: it writes into a folder that is new, empty or marked as
its own, and never deletes or replaces a file in it that it did not write.

A command *claims* its output folder (:func:`claim_folder`): a new, empty or marked folder is
taken; a folder that holds other files is refused unless ``force``, and with ``force`` is
taken too, the files already there not being the command's. The marker file,
``.streamplace-<owner>.json``, appears with the first :func:`reserve` (a refused command
leaves no trace); it lists what the command wrote, each file with its SHA-256, and the
subfolders it made:

- :func:`reserve`: before any long work, refuse the outputs that exist and are not the
  command's, and mark the rest as being written;
- :func:`record`: after writing them, their digests (and the end of the reservation);
- :func:`is_ours`: whether a path inside was written by the command and is unchanged
  since, or lies in a subfolder it made (a file is only ever deleted or replaced when so);

Every refusal is one :class:`~streamplace.errors.UsageError` line naming the path. The
module needs only :mod:`streamplace.atomic` and :mod:`streamplace.errors`: any command's
output folder can use it.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from streamplace.atomic import file_sha256, temp_name, write_error
from streamplace.errors import UsageError

MARKER_FORMAT = 1
_EMPTY: dict[str, Any] = {"files": {}, "folders": [], "pending": []}


def marker_path(folder: Path, owner: str) -> Path:
    """The marker file of ``owner`` in ``folder``."""
    return Path(folder) / f".streamplace-{owner}.json"


def claim_folder(folder: Path, owner: str, *, force: bool = False, what: str = "here") -> None:
    """Make ``folder`` (and its parents) or check it, and take it for ``owner``.

    A folder already marked, or empty, is taken; one holding files ``owner`` did not write
    is refused unless ``force``. :class:`UsageError` for a path that is not a folder, or a
    folder that cannot be written (``what`` says what was to be written)."""
    folder = Path(folder)
    marker = marker_path(folder, owner)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"{folder}: not a folder; give a folder for the {owner} output")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if marker.is_file() and _read(folder, owner) is not None:
            return
        others = [p.name for p in folder.iterdir() if p.name != marker.name]
        if others and not force:
            raise UsageError(
                f"{folder}: holds files {owner} did not write ({_some(others)}); give a new "
                f"or empty folder, or --force to write beside them (they are never replaced)"
            )
    except OSError as exc:
        raise UsageError(f"{folder}: cannot write {what}: {exc.strerror or exc}") from None


def is_ours(folder: Path, owner: str, path: Path) -> bool:
    """Whether ``path`` (inside ``folder``) was written by ``owner`` and is unchanged since,
    is being written by it, or lies in a subfolder it made. False for any path outside."""
    doc = _read(folder, owner)
    rel = _relative(folder, path)
    if doc is None or rel is None:
        return False
    if any(rel == f or rel.startswith(f + "/") for f in doc["folders"]):
        return True
    if rel in doc["pending"]:
        return True
    digest = doc["files"].get(rel)
    return digest is not None and _digest(Path(folder) / rel) == digest


def reserve(
    folder: Path, owner: str, files: Iterable[Path] = (), folders: Iterable[Path] = ()
) -> None:
    """Refuse (:class:`UsageError`, before any work) each of ``files`` and ``folders`` that
    exists and is not ``owner``'s; mark the files as being written and the folders as
    made by ``owner``. The folder must have been claimed."""
    doc = _read(folder, owner) or _EMPTY
    files, folders = list(files), list(folders)
    for path in [*files, *folders]:
        rel = _relative(folder, path)
        if rel is None:
            raise UsageError(f"{path}: outside the output folder {folder}")
        if (path.exists() or path.is_symlink()) and not is_ours(folder, owner, path):
            raise UsageError(
                f"{path}: not written by {owner} (or changed since); it is never replaced: "
                "move it away or give another folder"
            )
    pending = set(doc["pending"])
    pending.update(r for r in (_relative(folder, p) for p in files) if r is not None)
    made = set(doc["folders"])
    made.update(r for r in (_relative(folder, p) for p in folders) if r is not None)
    _update(folder, owner, {**doc, "pending": sorted(pending), "folders": sorted(made)})


def record(folder: Path, owner: str, written: Iterable[Path], removed: Iterable[Path] = ()) -> None:
    """Note the digests of the files ``owner`` has ``written`` and forget those it has
    ``removed``; what was reserved and not written is no longer ``owner``'s."""
    doc = _read(folder, owner)
    if doc is None:
        raise UsageError(f"{folder}: not claimed by {owner}")
    files = dict(doc["files"])
    for path in removed:
        rel = _relative(folder, path)
        if rel is not None:
            files.pop(rel, None)
    for path in written:
        rel = _relative(folder, path)
        if rel is not None and Path(path).is_file():
            files[rel] = _digest(Path(path))
    _update(folder, owner, {**doc, "files": dict(sorted(files.items())), "pending": []})


def _some(names: list[str]) -> str:
    shown = ", ".join(sorted(names)[:3])
    return shown + (f" and {len(names) - 3} more" if len(names) > 3 else "")


def _relative(folder: Path, path: Path) -> str | None:
    """``path`` relative to ``folder``, as POSIX text; None when it is not inside. The
    last part is not resolved (a symlink inside the folder is the link, not its target)."""
    path = Path(path)
    try:
        base = Path(os.path.realpath(folder))
        parent = Path(os.path.realpath(path.parent))
        rel = (parent / path.name).relative_to(base)
    except (OSError, ValueError):
        return None
    text = rel.as_posix()
    return None if text in ("", ".") else text


def _digest(path: Path) -> str | None:
    """The file's SHA-256; None for a link, a folder or a file that cannot be read."""
    if path.is_symlink() or not path.is_file():
        return None
    try:
        return file_sha256(path)
    except OSError:
        return None


def _read(folder: Path, owner: str) -> dict[str, Any] | None:
    """The marker's document, None when there is none or it is not one of ours."""
    try:
        doc = json.loads(marker_path(folder, owner).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("owner") != owner:
        return None
    files, folders, pending = doc.get("files"), doc.get("folders"), doc.get("pending")
    if not isinstance(files, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in files.items()
    ):
        return None
    for names in (folders, pending):
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            return None
    return {"files": files, "folders": folders, "pending": pending}


def _write(folder: Path, owner: str, doc: dict[str, Any]) -> None:
    """Write the marker atomically (a temporary file, then a rename); OSError as is."""
    marker = marker_path(folder, owner)
    full = {"format": MARKER_FORMAT, "owner": owner, **doc}
    tmp = marker.parent / temp_name(marker)
    try:
        tmp.write_bytes((json.dumps(full, indent=1, sort_keys=True) + "\n").encode())
        os.replace(tmp, marker)
    finally:
        tmp.unlink(missing_ok=True)


def _update(folder: Path, owner: str, doc: dict[str, Any]) -> None:
    marker = marker_path(folder, owner)
    try:
        _write(folder, owner, doc)
    except OSError as exc:
        raise write_error(marker, exc) from None
