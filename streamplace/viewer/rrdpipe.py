"""The ``.rrd`` file's bytes through a pipe, so that a failed write is ours to tell.

Rerun's :class:`rerun.FileSink` writes from a thread of its own: on a full disk it logs its
own lines and the recording stream raises a bare ``RuntimeError`` later. :class:`RrdPipe`
gives it a pipe to write into instead (``/proc/self/fd/N``), and a thread copies the pipe
into the atomic temporary file (:func:`streamplace.atomic.atomic_file`). Rerun's writes
never fail; the first failed write of the copy (no space left, a quota, a file size limit)
is kept, the rest of the pipe is drained so Rerun never blocks, and :meth:`RrdPipe.check`
and :meth:`RrdPipe.close` raise it as one :class:`~streamplace.errors.OutputError` line
naming the ``.rrd``.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import IO

from streamplace.atomic import write_error
from streamplace.errors import OutputError

#: Bytes read from the pipe at a time.
_CHUNK = 1 << 16
#: Seconds to wait, after Rerun's sink was disconnected, for the last bytes.
_DRAIN_S = 60.0


class RrdPipe:
    """A pipe whose reading end a thread copies into ``stream``, the file ``path``'s
    temporary. Give Rerun :attr:`sink_path`; call :meth:`close` after ``disconnect``."""

    def __init__(self, stream: IO[bytes], path: Path) -> None:
        self.path = Path(path)
        self._stream = stream
        self._read, self._write = os.pipe()
        self.error: OSError | None = None
        self._thread = threading.Thread(target=self._copy, name="streamplace-rrd", daemon=True)
        self._thread.start()

    @property
    def sink_path(self) -> str:
        """The path Rerun opens to write into the pipe."""
        return f"/proc/self/fd/{self._write}"

    def _copy(self) -> None:
        while True:
            try:
                data = os.read(self._read, _CHUNK)
            except OSError as exc:  # not expected of a pipe; keep it, stop reading
                self.error = self.error or exc
                return
            if not data:
                return
            if self.error is None:
                try:
                    self._stream.write(data)
                except OSError as exc:
                    self.error = exc  # drain the rest: Rerun must never block on the pipe

    def check(self) -> None:
        """Raise the first failed write as an :class:`OutputError` (a full disk, ...)."""
        if self.error is not None:
            raise write_error(self.path, self.error)

    def close(self) -> None:
        """Wait for the copy of everything Rerun wrote (its sink must be disconnected),
        then :meth:`check`."""
        if self._write >= 0:
            os.close(self._write)
            self._write = -1
        self._thread.join(_DRAIN_S)
        if self._thread.is_alive():
            raise OutputError(
                f"{self.path}: cannot write the output: the Rerun file writer did not finish; "
                "the target was left as it was"
            )
        if self._read >= 0:
            os.close(self._read)
            self._read = -1
        self.check()
