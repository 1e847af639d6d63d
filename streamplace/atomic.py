"""Outputs that appear only when complete: write a temporary file beside the target, then
rename it into place. An interrupted or failed write leaves the target as it was."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from streamplace.errors import UsageError


def check_output(path: Path, *, force: bool = False) -> None:
    """Refuse an output a command must not write: a folder, an existing file (unless
    ``force``), or one whose folder does not exist. Each is a one-line UsageError."""
    if path.is_dir():
        raise UsageError(f"{path}: is a folder; give a file name for the output")
    if path.exists() and not force:
        raise UsageError(f"{path}: output exists; pass --force to overwrite it")
    if not path.parent.is_dir():
        raise UsageError(f"{path}: output folder {path.parent} does not exist")


@contextmanager
def atomic_file(path: Path) -> Iterator[BinaryIO]:
    """A binary stream whose content replaces ``path`` when the block exits normally.

    On any exception (KeyboardInterrupt included) the temporary file is removed and the
    exception propagates. The folder of ``path`` must exist; one that cannot be written to
    is a :class:`UsageError` naming ``path``.
    """
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    except OSError as exc:
        raise UsageError(f"{path}: cannot write here: {exc.strerror}") from None
    tmp = Path(tmp_name)
    try:
        os.chmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        with os.fdopen(fd, "wb") as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
