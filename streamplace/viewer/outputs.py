"""Where a Rerun recording goes, checked before the first frame: an ``.rrd`` file, a viewer
spawned here, or a running viewer by URL (:class:`RerunOutputs`)."""

from __future__ import annotations

import os
import shutil
import socket
import sys
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlparse

from streamplace.atomic import check_output
from streamplace.errors import UsageError

DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"
DEFAULT_PORT = 9876
_CONNECT_TIMEOUT_S = 2.0


@dataclass(frozen=True)
class RerunOutputs:
    """Where a recording goes: a file, a spawned viewer, a running viewer (any of them)."""

    rrd: Path | None = None
    spawn: bool = False
    connect: str | None = None
    force: bool = False
    inputs: tuple[Path, ...] = ()  #: what the command reads: the .rrd must be none of them

    @property
    def any(self) -> bool:
        return self.rrd is not None or self.spawn or self.connect is not None

    def check(self) -> None:
        """Refuse, before any frame is replayed, an output that cannot work: an ``.rrd``
        that cannot be written or is one of ``inputs``, ``--spawn`` without a display or
        without the viewer, an address no viewer listens on. Each is a one-line
        :class:`UsageError`."""
        if self.rrd is not None:
            check_output(self.rrd, force=self.force, inputs=self.inputs)
            if not os.access(self.rrd.parent, os.W_OK | os.X_OK):
                raise UsageError(f"{self.rrd}: cannot write here: permission denied")
        if self.spawn:
            if sys.platform.startswith("linux") and not (
                os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
            ):
                raise UsageError(
                    "{spawn} needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); "
                    "write a file with {rrd} and open it with `rerun FILE.rrd`",
                    "spawn",
                    "rrd",
                )
            if viewer_executable() is None:
                raise UsageError("{spawn} needs the rerun viewer; install rerun-sdk", "spawn")
        if self.connect is not None:
            check_reachable(self.connect)


def viewer_executable() -> str | None:
    """The ``rerun`` viewer: on PATH, or beside this Python (a venv not activated)."""
    found = shutil.which("rerun")
    if found is not None:
        return found
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.exists() else None


def check_reachable(url: str) -> None:
    """A one-line :class:`UsageError` unless a server accepts TCP connections at ``url``."""
    parsed = urlparse(url)
    if not parsed.scheme.startswith("rerun") or parsed.hostname is None:
        raise UsageError(
            f"{{connect}} {url}: not a Rerun address; give one like {DEFAULT_URL}", "connect"
        )
    port = parsed.port or DEFAULT_PORT
    try:
        with socket.create_connection((parsed.hostname, port), timeout=_CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise UsageError(
            f"{{connect}} {url}: no Rerun viewer at {parsed.hostname}:{port} ({reason}); "
            "start one with `rerun` first",
            "connect",
        ) from None
