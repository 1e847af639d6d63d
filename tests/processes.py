"""Processes the tests start, and proof that they end.

:func:`started` runs a command in a process group of its own and, whatever happens in the
``with`` block, ends the whole group (SIGTERM, then SIGKILL), and every descendant seen
while it ran, even one that left the group. The ``rerun`` entry point on PATH is a launcher
(a shim, a Python script) that starts the real viewer binary as its child: ending only the
launcher leaves the binary running, holding its port, with parent 1. :func:`rerun_binary`
is that binary itself.

:func:`alive` says which of a set of processes still run (a zombie has ended; it holds no
port and no memory). The suite-wide check in ``conftest.py`` marks every process the tests
start by an environment variable, and fails the run if one is left at the end.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import psutil

import streamplace


def rerun_binary() -> str:
    """The viewer binary of the installed ``rerun-cli`` package, not its launcher."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or spec.origin is None:
        raise RuntimeError("rerun-cli is not installed (pip install rerun-sdk)")
    binary = Path(spec.origin).parent / "rerun"
    if not binary.is_file():
        raise RuntimeError(f"no rerun binary at {binary}")
    return str(binary)


def alive(processes: Iterable[psutil.Process]) -> list[psutil.Process]:
    """The processes still running (same pid and start time), zombies excluded."""
    out = []
    for p in processes:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


@dataclass
class Started:
    """A command started by :func:`started`: its process and every descendant seen."""

    popen: subprocess.Popen[bytes]
    seen: dict[int, psutil.Process] = field(default_factory=dict)

    def watch(self) -> list[psutil.Process]:
        """Note the process and its current descendants; return all noted so far."""
        try:
            root = psutil.Process(self.popen.pid)
            for p in [root, *root.children(recursive=True)]:
                self.seen.setdefault(p.pid, p)
        except psutil.NoSuchProcess:
            pass
        return list(self.seen.values())


def end(processes: Iterable[psutil.Process], timeout: float = 10.0) -> None:
    """SIGTERM, then SIGKILL what is left after ``timeout`` seconds."""
    procs = alive(processes)
    for p in procs:
        with contextlib.suppress(psutil.NoSuchProcess):
            p.terminate()
    _, left = psutil.wait_procs(procs, timeout=timeout)
    for p in alive(left):
        with contextlib.suppress(psutil.NoSuchProcess):
            p.kill()
    psutil.wait_procs(left, timeout=timeout)


@contextlib.contextmanager
def started(
    cmd: list[str], *, env: dict[str, str] | None = None, timeout: float = 10.0
) -> Iterator[Started]:
    """Run ``cmd`` in its own process group; end the group and all it started on exit."""
    popen = subprocess.Popen(
        cmd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    run = Started(popen)
    run.watch()
    try:
        yield run
    finally:
        run.watch()
        with contextlib.suppress(ProcessLookupError):
            os.killpg(popen.pid, signal.SIGTERM)
        try:
            popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(popen.pid, signal.SIGKILL)
            popen.wait(timeout=timeout)
        end(run.seen.values(), timeout=timeout)


def wait_for_port(port: int, timeout: float = 30.0) -> None:
    """Until something accepts TCP connections on 127.0.0.1:``port``."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return
        except OSError:
            if time.monotonic() > deadline:
                raise TimeoutError(f"nothing listens on port {port} after {timeout} s") from None
            time.sleep(0.1)


#: The folder holding the package, for a child's PYTHONPATH.
SRC = str(Path(streamplace.__file__).resolve().parent.parent)


def child(code: str, *args: str | Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.Popen(
        [sys.executable, "-c", code, *map(str, args)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
