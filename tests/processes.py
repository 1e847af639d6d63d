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
import textwrap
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


#: Seconds after which a child that should have ended is taken to hang: a guard that turns
#: a hang into a failure, never what decides an outcome (a child that gets there has failed).
HANG = 300.0


def wait_for_port(port: int, timeout: float = HANG) -> None:
    """Until something accepts TCP connections on 127.0.0.1:``port`` (polled; ``timeout`` is
    a hang guard: a server that never listens fails the test, a slow one does not)."""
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


#: Child-side code of a :class:`Gate`: ``gate()`` says "reached" on one pipe, then blocks
#: reading the other until the test lets it go (or signals it, or ends it). Ctrl-C raises
#: KeyboardInterrupt in the child as at a terminal, even where the test run itself was
#: started with SIGINT ignored (a shell's background job: Python then leaves it ignored).
GATE_CODE = textwrap.dedent(
    """
    import os as _os, signal as _signal
    _signal.signal(_signal.SIGINT, _signal.default_int_handler)
    def gate():
        _os.write(int(_os.environ["STREAMPLACE_TEST_GATE_REACHED"]), b"r")
        if not _os.read(int(_os.environ["STREAMPLACE_TEST_GATE_GO"]), 1):
            raise SystemExit("the test ended the gate")
    """
)


class Gate:
    """A point a child process stops at until the test has done what it tests there: the
    moment is made by construction, not by a sleep long enough on a quiet machine.

    The child's code calls ``gate()`` (:data:`GATE_CODE`) where the test needs it: it writes
    one byte to the *reached* pipe, then blocks reading the *go* pipe. :meth:`reached`
    returns when the child is there (or fails the test if the child ended first);
    :meth:`release` lets it go on. A signal sent while the child waits is handled there,
    inside the work, as one sent mid-run would be. Each call of ``gate()`` is one stop.
    """

    def __init__(self, code: str, *args: str | Path) -> None:
        reached_r, reached_w = os.pipe()
        go_r, go_w = os.pipe()
        env = {
            **os.environ,
            "PYTHONPATH": SRC,
            "STREAMPLACE_TEST_GATE_REACHED": str(reached_w),
            "STREAMPLACE_TEST_GATE_GO": str(go_r),
        }
        self.proc = subprocess.Popen(
            [sys.executable, "-c", GATE_CODE + code, *map(str, args)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            pass_fds=(reached_w, go_r),
        )
        os.close(reached_w)  # so that the child's end is the only writer: EOF when it ends
        os.close(go_r)
        self._reached = os.fdopen(reached_r, "rb", buffering=0)
        self._go = os.fdopen(go_w, "wb", buffering=0)

    def reached(self) -> None:
        """Block until the child is at its gate; fail if it ended without reaching it."""
        if not self._reached.read(1):
            out, err = self.proc.communicate()
            raise AssertionError(
                f"the child ended (exit {self.proc.returncode}) before its gate:\n{out}{err}"
            )

    def release(self) -> None:
        self._go.write(b"g")

    def communicate(self) -> tuple[str, str]:
        """The child's stdout and stderr once it has ended (the go pipe closed first, so a
        child still at a gate ends instead of waiting for ever)."""
        self.close()
        return self.proc.communicate(timeout=HANG)

    def close(self) -> None:
        for f in (self._go, self._reached):
            with contextlib.suppress(OSError):
                f.close()

    @property
    def returncode(self) -> int | None:
        return self.proc.returncode

    def send_signal(self, signum: int) -> None:
        self.proc.send_signal(signum)
