"""Outputs that appear only when complete, and never over work that appeared meanwhile.

:func:`file_sha256` names an input by its bytes (a model's or a log's, in results and caches).

A command writes a temporary file (or folder) beside its target and renames it into place
at the end; an interrupted or failed write leaves the target as it was. Besides that:

- the final rename does not replace a target that appeared while the command ran (another
  run writing the same output), unless ``force``: on Linux ``os.link`` then ``unlink`` is
  an atomic rename that refuses to replace;
- temporary names carry the process id (``.<name>.<pid>.<random>.partial``); a command
  removes, at its start, the stale ones beside its target whose process is gone (ended,
  reaped or not yet), and says so (a :class:`~streamplace.errors.StreamplaceWarning`);
- :func:`check_output` refuses, before any long work, an output that is a folder, a
  symbolic link (``-o /dev/stdout`` among them: the link is never replaced by a file) or
  not a regular file, exists (unless ``force``), has no folder, cannot be written (a probe
  file is written and removed; a folder that takes no new files, such as ``/proc``, is
  told as such: a file there cannot be replaced), or resolves to one of the command's
  inputs. An output so checked is *claimed* until it is written: :func:`claim_input`
  refuses to read it as an input meanwhile, so a command cannot read the file it is about
  to replace;
- :func:`guard_outputs` is the check every command makes first, ``--force`` or not: no
  output is (or reaches through a link) one of its inputs, no two outputs share a path,
  and no output is a link or a device;
- :func:`refuse_input_files` makes the same refusal against many inputs (a sequence's
  frames) by file identity alone, ``(st_dev, st_ino)``: the output is stat'ed once, and the
  inputs, one stat each, only when it exists, never compared path by path.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import secrets
import shutil
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from streamplace.errors import OutputError, StreamplaceWarning, UsageError
from streamplace.liveness import alive

#: Errors of writing, each told in one line by :func:`write_error`.
_WRITE_ERRNOS = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "the file system is read-only",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EFBIG: "the file is too large for the file system",
    errno.EIO: "input/output error",
}
#: Bytes the writability probe writes: a full disk fails here, not at the end.
_PROBE_BYTES = 64 * 1024

#: Outputs this process has checked and not yet written, with their ``force``.
_claimed: dict[Path, bool] = {}
#: Called with (temporary, target) before each rename into place (:func:`before_commit`).
_commit_hooks: list[Callable[[Path, Path], None]] = []


def temp_name(path: Path, pid: int | None = None) -> str:
    """A fresh temporary name beside ``path``: ``.<name>.<pid>.<random>.partial``."""
    return f".{path.name}.{os.getpid() if pid is None else pid}.{secrets.token_hex(4)}.partial"


def write_error(path: Path, exc: OSError) -> OutputError:
    """One line for an OSError met while writing ``path`` (ENOSPC, EACCES, EROFS, ...)."""
    reason = _WRITE_ERRNOS.get(exc.errno or 0) or exc.strerror or type(exc).__name__
    return OutputError(f"{path}: cannot write the output: {reason}; the target was left as it was")


def check_output(
    path: Path, *, force: bool = False, inputs: Iterable[Path] = (), probe: bool = True
) -> None:
    """Refuse an output a command must not write, each with a one-line UsageError: a
    folder, one that resolves to one of ``inputs``, a symbolic link or a device
    (:func:`refuse_link`), an existing file (unless ``force``), one whose folder does not
    exist, one in a folder that cannot be written to (a probe file is written and removed
    unless ``probe`` is False; a folder that takes no new files, ``/proc``, is said to be
    one, a file there being one this command cannot replace). Stale temporaries of
    earlier, stopped runs beside it are removed with a warning. The output is claimed (see
    :func:`claim_input`) until written."""
    path = Path(path)
    if path.is_dir() and not path.is_symlink():
        raise UsageError(f"{path}: is a folder; give a file name for the output")
    refuse_inputs(path, inputs)
    refuse_link(path)
    if path.exists() and not force:
        raise UsageError(f"{path}: output exists; pass {{force}} to overwrite it", "force")
    if not path.parent.is_dir():
        raise UsageError(f"{path}: output folder {path.parent} does not exist")
    remove_stale(path)
    if probe:
        _probe(path)
    _claimed[_key(path)] = force


def claim_input(path: Path) -> None:
    """Refuse to read ``path`` as an input while this process means to replace it (the
    same path, a link to it, or a hard link of it)."""
    if any(same_file(Path(path), claimed) for claimed in _claimed):
        raise UsageError(f"{path}: the input is also the output; choose another output")


def refuse_link(path: Path, *, folder: bool = False) -> None:
    """Refuse (one-line UsageError) an output that is a symbolic link, dangling or not,
    or that exists and is not a regular file (``/dev/null``, a FIFO, a device): an output
    is a file written beside it and renamed into place, which would replace the link or
    the device node itself, never write through it. ``folder``: the output is a folder
    (a rosbag2 recording), and only a link is refused here."""
    path = Path(path)
    if path.is_symlink():
        try:
            target = os.readlink(path)
        except OSError:
            target = "?"
        raise UsageError(
            f"{path}: is a symbolic link (to {target}); outputs are never written through "
            "a link: give the path of a regular file"
        )
    if folder:
        return
    if path.is_dir():
        raise UsageError(f"{path}: is a folder; give a file name for the output")
    if path.exists() and not path.is_file():
        raise UsageError(f"{path}: is not a regular file; give a file name for the output")


def refuse_inputs(path: Path, inputs: Iterable[Path | str | None], what: str = "output") -> None:
    """Refuse an output (``what``: a file, a report folder) that is one of ``inputs``: the
    same path, one that resolves to it through links, or a hard link of it
    (:func:`same_file`)."""
    for source in inputs:
        if source is not None and same_file(Path(path), Path(source)):
            raise UsageError(f"{path}: the {what} is also an input ({source}); choose another")


def file_id(path: Path | str) -> tuple[int, int] | None:
    """The identity ``(st_dev, st_ino)`` of the file ``path`` names, through symbolic links
    (a hard link of it has the same); None when it cannot be stat'ed (absent, say)."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def refuse_input_files(
    path: Path, inputs: Iterable[Path | str | None], what: str = "output"
) -> None:
    """Refuse (one-line UsageError naming both) an output that is the same file as one of
    ``inputs``, by :func:`file_id`: a hard link of an input, the input itself, or a path
    reaching it through links. Meant for many inputs (every frame of a sequence): the
    output is stat'ed once; when it does not exist (no existing input can then be it)
    ``inputs`` is not even iterated, and otherwise each input costs one stat, never a
    path resolution. The few named inputs go to :func:`refuse_inputs`, which also knows
    paths that do not exist."""
    target = file_id(path)
    if target is None:
        return
    for source in inputs:
        if source is not None and file_id(source) == target:
            raise UsageError(f"{path}: the {what} is also an input ({source}); choose another")


def guard_outputs(
    outputs: Mapping[str, Path | str | None], inputs: Iterable[Path | str | None] = ()
) -> None:
    """What every command checks first, before any work, ``--force`` or not.

    ``outputs`` maps each output (its field, ``rrd``: named as the flag on the command
    line, :func:`streamplace.console.flag`) to its path, None when not given;
    ``inputs`` are the files the command reads (None entries are skipped). Refused, each
    with a one-line UsageError naming the path: an output that is an input (by path,
    through a symbolic link, or a hard link); two outputs on one path; an output that is a
    symbolic link or not a regular file (:func:`refuse_link`)."""
    given = [(option, Path(p)) for option, p in outputs.items() if p is not None]
    sources = [Path(p) for p in inputs if p is not None]
    for i, (option, path) in enumerate(given):
        for other, earlier in given[:i]:
            if same_file(path, earlier):
                raise UsageError(
                    f"{path}: given to both {{{other}}} and {{{option}}}; give each output "
                    "its own file",
                    other,
                    option,
                )
        refuse_inputs(path, sources)
        refuse_link(path)


def release(path: Path | None = None) -> None:
    """Drop the claim on ``path`` (on every output when None: a command has ended)."""
    if path is None:
        _claimed.clear()
    else:
        _claimed.pop(_key(path), None)


def same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` name the same file (by resolved path, or by inode)."""
    if _key(a) == _key(b):
        return True
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def _key(path: Path) -> Path:
    try:
        return Path(path).resolve()
    except (OSError, RuntimeError):
        return Path(os.path.abspath(path))


def _probe(path: Path) -> None:
    probe = path.parent / temp_name(path)
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        raise _cannot_create(path, exc) from None
    try:
        try:
            os.write(fd, b"\0" * _PROBE_BYTES)
        finally:
            os.close(fd)
    except OSError as exc:
        raise UsageError(f"{path}: cannot write here: {_reason(exc)}") from None
    finally:
        probe.unlink(missing_ok=True)


def _cannot_create(path: Path, exc: OSError) -> UsageError:
    """One line for a temporary file that could not be created beside ``path``. ENOENT in
    a folder that exists is a folder that takes no new files (``/proc``, ``/sys``): its
    own message, never "No such file or directory" about a file that exists."""
    if exc.errno == errno.ENOENT and path.parent.is_dir():
        reason = (
            f"its folder {path.parent} takes no new files (a virtual file system such as "
            "/proc or /sys)"
        )
        if path.exists():
            reason = (
                f"a file this command cannot replace, since {reason} and an output is "
                "written beside its target, then renamed into place"
            )
        return UsageError(f"{path}: cannot write here: {reason}; give a path in an ordinary folder")
    return UsageError(f"{path}: cannot write here: {_reason(exc)}")


def _reason(exc: OSError) -> str:
    return _WRITE_ERRNOS.get(exc.errno or 0) or exc.strerror or type(exc).__name__


_TEMP_RE = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.[0-9a-f]+\.partial$")


def remove_stale(path: Path) -> list[Path]:
    """Remove the temporaries beside ``path`` (files or folders named by :func:`temp_name`)
    whose process is gone; warn once naming how many. Returns what was removed."""
    removed: list[Path] = []
    try:
        entries = list(path.parent.iterdir())
    except OSError:
        return removed
    for entry in entries:
        m = _TEMP_RE.match(entry.name)
        if m is None or m["name"] != path.name or alive(int(m["pid"])):
            continue
        with contextlib.suppress(OSError):
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
            removed.append(entry)
    if removed:
        warnings.warn(
            StreamplaceWarning(
                f"{path}: removed {len(removed)} temporary file(s) left by an earlier run "
                f"that was stopped ({removed[0].name}" + (", ..." if len(removed) > 1 else "") + ")"
            ),
            stacklevel=2,
        )
    return removed


@contextmanager
def before_commit(hook: Callable[[Path, Path], None]) -> Iterator[None]:
    """While the block runs, call ``hook(temporary, target)`` before each output of this
    process is renamed into place (:func:`commit`); an exception it raises fails that
    write, the target left as it was (:mod:`streamplace.outdir` seals its files so)."""
    _commit_hooks.append(hook)
    try:
        yield
    finally:
        _commit_hooks.remove(hook)


def commit(tmp: Path, path: Path, *, force: bool) -> None:
    """Rename ``tmp`` to ``path``; without ``force``, refuse (UsageError) when ``path``
    appeared meanwhile. A file is linked then unlinked (atomic, no replace); a folder is
    renamed only if ``path`` is absent (os.rename replaces only an empty folder). The
    :func:`before_commit` hooks run first."""
    for hook in list(_commit_hooks):
        hook(tmp, path)
    if force:
        os.replace(tmp, path)
        return
    if tmp.is_dir():
        if path.exists() or path.is_symlink():
            raise _appeared(path)
        try:
            os.rename(tmp, path)
        except OSError as exc:
            if exc.errno in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR, errno.EISDIR):
                raise _appeared(path) from None
            raise
        return
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise _appeared(path) from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
            raise
        # no hard links here (FAT, some network file systems): check, then rename
        if path.exists() or path.is_symlink():
            raise _appeared(path) from None
        os.replace(tmp, path)
        return
    tmp.unlink()


def _appeared(path: Path) -> UsageError:
    return UsageError(
        f"{path}: the output appeared while this command ran (another run writing it?); "
        "it was left as it is: pass {force} to overwrite it",
        "force",
    )


@contextmanager
def atomic_file(path: Path, *, force: bool | None = None) -> Iterator[BinaryIO]:
    """A binary stream whose content becomes ``path`` when the block exits normally.

    Without ``force`` a ``path`` that appeared meanwhile is not replaced (a UsageError);
    ``None`` takes the ``force`` that :func:`check_output` was given for ``path`` (replace
    when it was not checked).
    A ``path`` that is a symbolic link or a device is refused (:func:`refuse_link`).
    On any exception (KeyboardInterrupt and a terminating signal included) the temporary
    file is removed and the exception propagates; an OSError of writing (a full disk, ...)
    becomes one :class:`OutputError` line. The folder of ``path`` must exist; one that
    cannot be written to is a :class:`UsageError` naming ``path``.
    """
    path = Path(path)
    if force is None:
        force = _claimed.get(_key(path), True)
    try:
        refuse_link(path)
    except UsageError:
        release(path)
        raise
    remove_stale(path)
    tmp = path.parent / temp_name(path)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # umask applies
    except OSError as exc:
        release(path)
        raise _cannot_create(path, exc) from None
    try:
        with os.fdopen(fd, "wb") as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        commit(tmp, path, force=force)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if exc.errno in _WRITE_ERRNOS and exc.filename is None:
            raise write_error(path, exc) from None
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        release(path)


@contextmanager
def atomic_folder(path: Path, *, force: bool = False) -> Iterator[Path]:
    """A temporary folder (the usual permissions, not mkdtemp's 0700) that becomes the
    folder ``path`` when the block exits normally; on any exception it is removed and
    ``path`` is left as it was. An existing ``path`` is replaced only with ``force`` (the
    old folder is moved aside first and put back if the rename fails)."""
    path = Path(path)
    remove_stale(path)
    work = path.parent / temp_name(path)
    try:
        work.mkdir(mode=0o777)  # umask applies
    except OSError as exc:
        raise UsageError(f"{path}: cannot write here: {_reason(exc)}") from None
    try:
        yield work
        if force and path.exists():
            old = path.parent / temp_name(path)
            os.rename(path, old)
            try:
                os.rename(work, path)
            except BaseException:
                os.rename(old, path)  # put the previous folder back
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            commit(work, path, force=False)
    except OSError as exc:
        shutil.rmtree(work, ignore_errors=True)
        if exc.errno in _WRITE_ERRNOS:
            raise write_error(path, exc) from None
        raise
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes, in hex (a model file's, in the results' metadata)."""
    h = hashlib.sha256()
    with Path(path).open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def input_sha256(path: Path) -> str:
    """The SHA-256 of an input: a file's bytes (:func:`file_sha256`), or for a folder (a
    rosbag2 recording) the SHA-256 of the lines ``<relative path> <file's SHA-256>`` of
    every file under it, in name order."""
    path = Path(path)
    if not path.is_dir():
        return file_sha256(path)
    h = hashlib.sha256()
    for file in sorted(p for p in path.rglob("*") if p.is_file()):
        h.update(f"{file.relative_to(path).as_posix()} {file_sha256(file)}\n".encode())
    return h.hexdigest()
