"""Units of work on a Dask cluster (``--scheduler ADDRESS``): its client, checked.

Contract:

- :func:`connect` reaches the Dask scheduler at ``address`` within :data:`CONNECT_TIMEOUT`
  seconds, waits as long again for a worker, and asks every worker, with ``Client.run``,
  for ``versions()`` (by default :func:`worker_versions`: streamplace's, Python's and
  numpy's; a caller whose results depend on more passes its own, as ``evaluate`` does the
  digest of the code its cache depends on): each must be importable there and equal this
  process's. Any of these failing is one :class:`~streamplace.errors.ClusterError` line,
  before any unit is submitted.
- :attr:`Cluster.executor` is a :class:`concurrent.futures.Executor` whose calls run on the
  workers (``Client.get_executor``, not pure: every call runs). A unit and its task are
  pickled by reference, so every node needs the same streamplace; units return their
  results as values (:mod:`.work`), so no worker writes this process's cache.
- A worker that dies mid-unit is the cluster's business: its nanny restarts it and the
  scheduler reruns the unit elsewhere. A unit that killed workers too often
  (``distributed.scheduler.allowed-failures``) or a scheduler that went away is an error of
  the cluster: :func:`explain` turns it into a :class:`~streamplace.errors.ClusterError`.
- Every worker runs one thread (``dask worker --nthreads 1``): units set process-wide
  state (torch's thread count), which two threads of one worker would race for.
- :func:`open_pool` gives either (a :class:`Pool`): the cluster, or local worker processes
  (``--jobs N``, :func:`local_pool`, ended by :func:`end_pool`); :func:`unit_result` unwraps
  a unit's future from both: a worker that dies is one line, Ctrl-C is the client's.
- :func:`current_worker` names the worker a unit runs on (None outside a worker), for a
  unit's error to say where it was met.
- :meth:`Cluster.close` closes this client only; the scheduler and its workers keep running
  (they are not this process's to end). With ``cancel`` it first cancels this client's
  futures still queued or running (their results are dropped).

``distributed`` is imported by :func:`connect` alone, so that the default install (and
every other command) never imports it; without it, :func:`connect` says to install the
``streamplace[cluster]`` extra. While a client is open, the ``distributed`` loggers say
only critical things: the command's own lines are the report.
"""

from __future__ import annotations

import logging
import multiprocessing
import platform
import signal
import sys
from collections.abc import Callable
from concurrent.futures import CancelledError, Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, TypeVar

import streamplace
from streamplace.errors import ClusterError, ConfigError

_T = TypeVar("_T")

#: Seconds to reach the scheduler, and then to wait for its first worker.
CONNECT_TIMEOUT = 5.0


def worker_versions() -> dict[str, str]:
    """What a worker must agree with this process on at least (run there by
    ``Client.run``): the versions of streamplace, Python and numpy."""
    import numpy

    return {
        "streamplace": streamplace.__version__,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
    }


def current_worker() -> str | None:
    """The address of the Dask worker running the caller (a unit of work); None outside one.
    Imports nothing: a process that is no Dask worker has not loaded ``distributed``."""
    distributed: Any = sys.modules.get("distributed")
    if distributed is None:
        return None
    try:
        return str(distributed.get_worker().address)
    except ValueError:  # loaded, but this is not a worker
        return None


@dataclass
class Cluster:
    """A client of a Dask cluster, checked by :func:`connect`."""

    address: str
    client: Any  #: the ``distributed.Client``
    executor: Executor
    workers: int  #: how many workers were checked
    _loggers: dict[str, int] = field(default_factory=dict)

    def close(self, *, cancel: bool) -> None:
        """Close this client (``cancel``: its futures first); the cluster keeps running."""
        try:
            self.executor.shutdown(wait=not cancel)
        finally:
            try:
                self.client.close()
            finally:
                _restore_loggers(self._loggers)


def _quiet_loggers() -> dict[str, int]:
    levels = {}
    for name in ("distributed", "tornado"):
        logger = logging.getLogger(name)
        levels[name] = logger.level
        logger.setLevel(logging.CRITICAL)
    return levels


def _restore_loggers(levels: dict[str, int]) -> None:
    for name, level in levels.items():
        logging.getLogger(name).setLevel(level)


def connect(
    address: str,
    timeout: float = CONNECT_TIMEOUT,
    versions: Callable[[], dict[str, str]] = worker_versions,
) -> Cluster:
    """A client of the Dask scheduler at ``address`` whose every worker agrees with this
    process on ``versions()`` (a module-level function: it is sent by reference);
    :class:`ClusterError` otherwise (the module's docstring says when)."""
    try:
        import distributed
    except ImportError:
        raise ClusterError(
            "{scheduler} needs Dask's distributed: pip install 'streamplace[cluster]'",
            "scheduler",
        ) from None
    loggers = _quiet_loggers()
    try:
        make_client: Any = distributed.Client  # partly typed: its calls are untyped
        client = make_client(address, timeout=timeout, set_as_default=False)
    except (OSError, ValueError, TypeError) as exc:  # refused, timed out, not an address
        _restore_loggers(loggers)
        raise ClusterError(
            f"{{scheduler}} {address}: no Dask scheduler answers there ({exc})", "scheduler"
        ) from None
    except BaseException:
        _restore_loggers(loggers)
        raise
    try:
        workers = check_workers(client, address, timeout, versions)
    except BaseException:
        try:
            client.close()
        finally:
            _restore_loggers(loggers)
        raise
    return Cluster(address, client, client.get_executor(pure=False), workers, loggers)


def check_workers(
    client: Any,
    address: str,
    timeout: float,
    versions: Callable[[], dict[str, str]] = worker_versions,
) -> int:
    """How many workers the scheduler has, each checked to agree with this process on
    ``versions()``; :class:`ClusterError` for none or one that does not."""
    try:
        client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        raise ClusterError(
            f"{{scheduler}} {address}: the scheduler has no workers (start some with "
            f"`dask worker {address}`)",
            "scheduler",
        ) from None
    info: dict[str, Any] = client.scheduler_info().get("workers", {})
    for worker, state in sorted(info.items()):
        if int(state.get("nthreads", 1)) != 1:
            raise ClusterError(
                f"worker {worker} of {address} runs {state.get('nthreads')} threads: a unit "
                "sets process-wide state (torch's threads), so start workers with "
                "`dask worker ... --nthreads 1` (and --nworkers N for N cores)"
            )
    ours = versions()
    theirs: dict[str, Any] = client.run(versions, on_error="return")
    if not theirs:
        raise ClusterError(f"{{scheduler}} {address}: the scheduler has no workers", "scheduler")
    for worker, got in sorted(theirs.items()):
        if isinstance(got, BaseException) or not isinstance(got, dict):
            raise ClusterError(
                f"worker {worker} of {address} cannot run streamplace ({got}): every worker "
                f"needs streamplace {ours['streamplace']} installed, as here"
            )
        if got.get("streamplace") != ours["streamplace"]:
            raise ClusterError(
                f"worker {worker} of {address} runs streamplace {got.get('streamplace')}, "
                f"this is {ours['streamplace']}: every worker needs the same streamplace"
            )
        differ = [k for k in sorted(ours) if got.get(k) != ours[k]]
        if differ:
            what = ", ".join(f"{k} {got.get(k)} (here {ours[k]})" for k in differ)
            raise ClusterError(
                f"worker {worker} of {address} differs from here in what the results depend "
                f"on: {what}; every worker needs the same streamplace and libraries"
            )
    return len(theirs)


def explain(exc: BaseException, address: str, unit: str | None = None) -> ClusterError | None:
    """``exc`` (raised by a unit's future) as a :class:`ClusterError` when it is the
    cluster's failure rather than the unit's: a unit that killed its workers too often, or
    a unit the scheduler dropped (it went away); ``unit`` names it. None for a unit's own
    error."""
    what = unit or "a unit of work"
    kind = type(exc)
    if kind.__name__ == "KilledWorker" and kind.__module__.startswith("distributed"):
        return ClusterError(
            f"{what} killed the workers of {address} that ran it, again and again "
            f"({exc}); see the workers' logs (out of memory?)"
        )
    if isinstance(exc, CancelledError):
        return ClusterError(f"the Dask scheduler at {address} dropped {what} (gone?)")
    return None


def ignore_interrupts() -> None:
    """A local worker process's initializer: it leaves Ctrl-C to the process that started
    it, which cancels the work and ends the workers (no traceback from each of them)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def local_pool(jobs: int) -> ProcessPoolExecutor:
    """``jobs`` local worker processes, spawned (a forked torch with live OpenMP threads
    can hang), each ignoring Ctrl-C (:func:`ignore_interrupts`)."""
    return ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=ignore_interrupts,
    )


def end_pool(pool: ProcessPoolExecutor, *, cancel: bool) -> None:
    """Shut ``pool`` down: wait for its workers; with ``cancel``, drop the queued units and
    end the running ones now (what they would have returned is not wanted, and they write
    only temporaries of their own)."""
    processes: dict[int, Any] = dict(getattr(pool, "_processes", None) or {})
    pool.shutdown(wait=not cancel, cancel_futures=cancel)
    if cancel:
        for process in processes.values():
            process.terminate()
        for process in processes.values():
            process.join()


@dataclass
class Pool:
    """Where a command's units run: local worker processes (:func:`local_pool`) or the
    executor of a checked cluster (:func:`connect`)."""

    executor: Executor
    cluster: Cluster | None = None  #: None: local worker processes

    def close(self, *, cancel: bool) -> None:
        """Close it (``cancel``: on the way out by an error or Ctrl-C): a cluster keeps
        running (only this client is closed), local workers are waited for or ended
        (:func:`end_pool`)."""
        if self.cluster is not None:
            self.cluster.close(cancel=cancel)
        elif isinstance(self.executor, ProcessPoolExecutor):
            end_pool(self.executor, cancel=cancel)


def open_pool(
    jobs: int, scheduler: str | None, versions: Callable[[], dict[str, str]] = worker_versions
) -> Pool:
    """The cluster at ``scheduler`` (checked with ``versions``), else ``jobs`` local worker
    processes."""
    if scheduler is not None:
        cluster = connect(scheduler, versions=versions)
        return Pool(cluster.executor, cluster)
    return Pool(local_pool(jobs))


def unit_result(future: Future[_T], address: str | None, unit: str | None = None) -> _T:
    """The result of a unit's ``future``; a unit's own error as it is; a failure of what ran
    it as one :class:`ClusterError` line naming ``unit``: a local worker process that died
    (killed, out of memory), or, on the cluster at ``address``, :func:`explain`'s."""
    try:
        return future.result()
    except BrokenProcessPool:
        raise ClusterError(
            f"a worker process died running {unit or 'a unit of work'} (killed, or out of memory?)"
        ) from None
    except Exception as exc:
        failure = explain(exc, address, unit) if address is not None else None
        if failure is None:
            raise
        raise failure from None


def check_parallel(jobs: int, scheduler: str | None) -> None:
    """Refuse (one :class:`~streamplace.errors.UsageError` line) ``jobs`` below 1, an empty
    ``scheduler``, or both a scheduler and ``jobs`` above 1 (the cluster's workers are the
    jobs): the one rule of every command that runs its work in parallel."""
    if jobs < 1:
        raise ConfigError(f"{{jobs}} must be at least 1, got {jobs}", "jobs")
    if scheduler is not None and not scheduler.strip():
        raise ConfigError(
            "{scheduler} needs the address of a Dask scheduler (tcp://HOST:PORT)", "scheduler"
        )
    if scheduler is not None and jobs != 1:
        raise ConfigError(
            f"{{scheduler}} runs the work on the cluster's workers: give it without {{jobs}} "
            f"{jobs}",
            "scheduler",
            "jobs",
        )
