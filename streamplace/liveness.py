"""Whether a process is still alive, for the temporaries named by their writer's process id
(:mod:`streamplace.atomic`): a process that has ended is gone, reaped by its parent or not
yet (a killed worker's, while its pool or nanny has not waited for it)."""

from __future__ import annotations

import os
from pathlib import Path


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (this one does; another user's is taken to)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # another user's process, or not a pid we can ask about: keep it
    return not _zombie(pid)


def _zombie(pid: int) -> bool:
    """Whether ``pid`` has ended but is not yet reaped by its parent (Linux's ``Z`` state,
    or ``X``): it writes nothing more, so its temporaries are stale (a killed worker's,
    while its pool or nanny has not yet waited for it)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text(encoding="ascii", errors="replace")
    except OSError:
        return False  # no /proc (not Linux), or the process just went: as os.kill said
    state = stat.rpartition(")")[2].split()
    return bool(state) and state[0] in ("Z", "X")
