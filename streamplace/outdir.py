"""Output folders a command owns: it writes into a folder that is new, empty or marked as
its own, and never deletes or replaces a file in it that it did not write.

A command *claims* its output folder (:func:`claim_folder`): a new, empty or marked folder is
taken; a folder that holds other files is refused unless ``force``, and with ``force`` is
taken too, the files already there not being the command's. The marker file,
``.streamplace-<owner>.json``, appears with the first :func:`reserve` (a refused command
leaves no trace).

**A marker is a claim, not proof.** Anyone can edit it, copy another folder's, or list a
file of their own with that file's SHA-256. So each entry carries a *seal*: an HMAC-SHA256,
under a key kept outside every output folder (:func:`key_path`), of the owner, the folder's
real path, the entry's name and, for a file, the SHA-256 of the bytes the command wrote. A
file is the command's only when its sealed digest is that of its bytes now; a hand-made or
copied entry proves nothing, nor does one moved with its folder, and a file the command
merely meant to write (an interrupted run's) is not the command's unless the command wrote
it. The key is made on first use (32 random bytes, mode 0600); another user's commands, or
another machine's, have another key, so their outputs are not this one's.

- :func:`reserve`: before any long work, refuse the outputs that exist and are not the
  command's, and seal the subfolders the command makes (everything below them is its own:
  caches, renders);
- :func:`sealing`: while the command runs, each output it writes inside the folder
  (through :func:`streamplace.atomic.atomic_file`) is sealed just *before* its rename, so an
  interruption at any moment leaves every file it wrote provably its own, and a file that
  appeared meanwhile under one of its names is refused rather than replaced;
- :func:`record`: at the end, keep each written file's one current seal, forget the removed;
- :func:`is_ours`: whether a path inside is a file the command wrote and is unchanged since,
  or lies in a subfolder it made. A file is only ever deleted or replaced when so.

Every refusal is one :class:`~streamplace.errors.UsageError` line naming the path. The
module needs only :mod:`streamplace.atomic` and :mod:`streamplace.errors`: any command's
output folder can use it.
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import json
import os
import secrets
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from streamplace.atomic import before_commit, file_sha256, temp_name, write_error
from streamplace.errors import UsageError

#: 2: sealed entries. A marker of format 1 (plain digests) proves nothing.
MARKER_FORMAT = 2
#: The environment variable naming the folder of the key (else ``$XDG_STATE_HOME``).
STATE_ENV = "STREAMPLACE_STATE_DIR"
_KEY_BYTES = 32
#: The keys read, by path (one read per process).
_keys: dict[Path, bytes] = {}


def marker_path(folder: Path, owner: str) -> Path:
    """The marker file of ``owner`` in ``folder``."""
    return Path(folder) / f".streamplace-{owner}.json"


def key_path() -> Path:
    """The key sealing the markers: ``$STREAMPLACE_STATE_DIR/outputs.key``, else
    ``$XDG_STATE_HOME/streamplace/outputs.key`` (``~/.local/state`` when unset)."""
    state = os.environ.get(STATE_ENV)
    if state:
        return Path(state) / "outputs.key"
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(
        os.path.expanduser("~"), ".local", "state"
    )
    return Path(base) / "streamplace" / "outputs.key"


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
            old = " (its marker is an older streamplace's, which proves nothing)"
            raise UsageError(
                f"{folder}: holds files {owner} did not write ({_some(others)})"
                f"{old if _format(marker) == 1 else ''}; give a new or empty folder, or "
                "{force} to write beside them (they are never replaced)",
                "force",
            )
    except OSError as exc:
        raise UsageError(f"{folder}: cannot write {what}: {exc.strerror or exc}") from None


def is_ours(folder: Path, owner: str, path: Path) -> bool:
    """Whether ``path`` (inside ``folder``) is a file ``owner`` wrote there, unchanged since,
    or lies in a subfolder it made (each by its seal). False for any path outside."""
    doc = _read(folder, owner)
    rel = _relative(folder, path)
    if doc is None or rel is None:
        return False
    return _in_made(folder, owner, doc, rel) or _sealed_file(folder, owner, doc, rel)


def reserve(
    folder: Path, owner: str, files: Iterable[Path] = (), folders: Iterable[Path] = ()
) -> None:
    """Refuse (:class:`UsageError`, before any work) each of ``files`` and ``folders`` that
    exists and is not ``owner``'s; seal the folders as made by ``owner``. The folder must
    have been claimed; its marker appears here."""
    doc = _read(folder, owner) or {"files": {}, "folders": {}}
    files, folders = list(files), list(folders)
    for path in [*files, *folders]:
        rel = _relative(folder, path)
        if rel is None:
            raise UsageError(f"{path}: outside the output folder {folder}")
        if (path.exists() or path.is_symlink()) and not is_ours(folder, owner, path):
            raise _not_ours(path, owner, _moved(folder, owner))
    made = dict(doc["folders"])
    for path in folders:
        rel = _relative(folder, path)
        if rel is not None:
            made[rel] = _seal(folder, owner, "folder", rel)
    _update(folder, owner, {**doc, "folders": dict(sorted(made.items()))})


@contextmanager
def sealing(folder: Path, owner: str) -> Iterator[None]:
    """While the block runs, seal each file written inside ``folder`` (outside the
    subfolders ``owner`` made) just before it is renamed into place; a file that appeared
    meanwhile under that name and is not ``owner``'s is refused (:class:`UsageError`),
    never replaced. The folder must have been reserved."""
    folder = Path(folder)

    def seal_before_rename(tmp: Path, path: Path) -> None:
        rel = _relative(folder, path)
        doc = _read(folder, owner)
        if rel is None or doc is None or _in_made(folder, owner, doc, rel):
            return
        digest = _digest(tmp)
        if digest is None:  # a folder: only files are sealed
            return
        if (path.exists() or path.is_symlink()) and not _sealed_file(folder, owner, doc, rel):
            raise _not_ours(path, owner)
        files = dict(doc["files"])
        files[rel] = [*files.get(rel, []), _seal(folder, owner, "file", rel, digest)]
        _update(folder, owner, {**doc, "files": files})

    with before_commit(seal_before_rename):
        yield


def record(folder: Path, owner: str, written: Iterable[Path], removed: Iterable[Path] = ()) -> None:
    """Keep the one seal of each file ``owner`` has ``written`` (its bytes now) and forget
    those it has ``removed``."""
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
        digest = None if rel is None else _digest(Path(path))
        if rel is not None and digest is not None and _sealed_file(folder, owner, doc, rel):
            files[rel] = [_seal(folder, owner, "file", rel, digest)]
    _update(folder, owner, {**doc, "files": dict(sorted(files.items()))})


def _not_ours(path: Path, owner: str, moved: str | None = None) -> UsageError:
    where = f" (the folder's marker was made in {moved}: a moved or copied folder is not {owner}'s)"
    return UsageError(
        f"{path}: not written by {owner} (or changed since){where if moved else ''}; it is "
        "never replaced: move it away or give another folder"
    )


def _moved(folder: Path, owner: str) -> str | None:
    """Where the folder's marker says it was made, when that is not here."""
    try:
        doc = json.loads(marker_path(folder, owner).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    made = doc.get("folder") if isinstance(doc, dict) else None
    here = os.path.realpath(folder)
    return made if isinstance(made, str) and made != here else None


def _in_made(folder: Path, owner: str, doc: dict[str, Any], rel: str) -> bool:
    """Whether ``rel`` is, or lies below, a subfolder ``owner`` sealed as made."""
    return any(
        (rel == f or rel.startswith(f + "/")) and _check(seal, folder, owner, "folder", f)
        for f, seal in doc["folders"].items()
    )


def _sealed_file(folder: Path, owner: str, doc: dict[str, Any], rel: str) -> bool:
    """Whether the file at ``rel`` holds bytes ``owner`` sealed there."""
    seals = doc["files"].get(rel)
    if not seals:
        return False
    digest = _digest(Path(folder) / rel)
    return digest is not None and any(_check(s, folder, owner, "file", rel, digest) for s in seals)


def _seal(folder: Path, owner: str, kind: str, rel: str, digest: str = "") -> str:
    """The HMAC-SHA256 of one entry, under :func:`key_path`'s key."""
    where = os.path.realpath(folder)
    message = json.dumps([MARKER_FORMAT, owner, where, kind, rel, digest]).encode("utf-8")
    return hmac.new(_key(), message, hashlib.sha256).hexdigest()


def _check(seal: str, folder: Path, owner: str, kind: str, rel: str, digest: str = "") -> bool:
    return hmac.compare_digest(seal, _seal(folder, owner, kind, rel, digest))


def _key() -> bytes:
    """The sealing key, made on first use: written whole to a temporary file, then linked
    into place (two first uses at once agree on one key)."""
    path = key_path()
    if path in _keys:
        return _keys[path]
    try:
        key = path.read_bytes()
    except FileNotFoundError:
        key = b""
    except OSError as exc:
        raise _no_key(path, exc) from None
    if len(key) == _KEY_BYTES:
        _keys[path] = key
        return key
    if key:
        raise UsageError(
            f"{path}: not a key of {_KEY_BYTES} bytes; remove it (the markers it sealed will "
            "then prove nothing)"
        )
    try:
        path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        tmp = path.parent / temp_name(path)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            with os.fdopen(fd, "wb") as stream:
                stream.write(secrets.token_bytes(_KEY_BYTES))
            with contextlib.suppress(FileExistsError):  # another command made it first
                os.link(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
    except OSError as exc:
        raise _no_key(path, exc) from None
    return _key()


def _no_key(path: Path, exc: OSError) -> UsageError:
    return UsageError(
        f"{path}: cannot keep the key of the output markers ({exc.strerror or exc}); "
        f"set {STATE_ENV} to a folder this user can write"
    )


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
    return None if text in ("", ".") or ".." in rel.parts else text


def _digest(path: Path) -> str | None:
    """The file's SHA-256; None for a link, a folder or a file that cannot be read."""
    if path.is_symlink() or not path.is_file():
        return None
    try:
        return file_sha256(path)
    except OSError:
        return None


def _format(marker: Path) -> object:
    try:
        doc = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc.get("format") if isinstance(doc, dict) else None


def _read(folder: Path, owner: str) -> dict[str, Any] | None:
    """The marker's document, None when there is none or it is not one of ours (another
    owner's, another format, or not of the shape :func:`_write` writes)."""
    try:
        doc = json.loads(marker_path(folder, owner).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("owner") != owner:
        return None
    if doc.get("format") != MARKER_FORMAT:
        return None
    files, folders = doc.get("files"), doc.get("folders")
    if not isinstance(files, dict) or not all(
        isinstance(k, str) and isinstance(v, list) and all(isinstance(s, str) for s in v)
        for k, v in files.items()
    ):
        return None
    if not isinstance(folders, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in folders.items()
    ):
        return None
    return {"files": files, "folders": folders}


def _write(folder: Path, owner: str, doc: dict[str, Any]) -> None:
    """Write the marker atomically (a temporary file, then a rename); OSError as is."""
    marker = marker_path(folder, owner)
    full = {"format": MARKER_FORMAT, "owner": owner, "folder": os.path.realpath(folder), **doc}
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
