"""The scheduler of an evaluation's units of work (:mod:`.work`, :mod:`.testing`).

:class:`Scheduler`'s contract, for ``jobs`` worker processes or the workers of a Dask cluster
(``cluster``, a scheduler's address, :mod:`streamplace.cluster`):

- :meth:`Scheduler.submit` queues ``unit(task)`` with a follow-up ``then``. With ``jobs`` = 1
  the unit runs in this process, one at a time, in submission order; with more, in a worker
  process (spawned, not forked; the unit and its task must pickle); with a cluster, on one
  of its workers (the cluster is reached and its workers checked when the ``with`` block is
  entered, before any unit; ``jobs`` must then be 1).
- :meth:`Scheduler.run` waits for units until none is pending. Each finished unit's
  follow-up runs in this process with the unit's :class:`~.work.Done`; a follow-up may submit
  more units (a model's follow-up submits its tests). Units that finish together are followed
  up in submission order, and with ``jobs`` = 1 a unit's follow-up runs before the next unit
  starts, as with workers.
- A unit's exception is raised from :meth:`Scheduler.run`, in this process, where its
  follow-up would have run (on a cluster, an error of the package names the worker); a
  failure of the cluster itself (a unit that killed its workers too often) as a
  :class:`~streamplace.errors.ClusterError` naming the unit.
- Leaving the ``with`` block by an exception (a unit's error, a follow-up's, Ctrl-C)
  cancels the queued units and ends the local workers running others (Ctrl-C is this
  process's: the workers ignore it); leaving it normally waits
  for the workers to exit. A cluster is left running either way: only this process's
  client of it is closed. Units return their results; what the follow-ups stored (the
  cache) is all that is kept.
"""

from __future__ import annotations

import itertools
import platform
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from typing import Any, TypeVar

import streamplace
from streamplace.cluster import Pool, check_parallel, current_worker, open_pool, unit_result
from streamplace.errors import StreamplaceError
from streamplace.evaluate.cache import code_versions
from streamplace.evaluate.work import Done

Task = TypeVar("Task")


def on_worker(unit: Callable[[Task], Done], task: Task) -> Done:
    """``unit(task)`` on a cluster's worker: an error of the package it raises (a log it
    cannot read there, say) names the worker, as one line."""
    try:
        return unit(task)
    except StreamplaceError as exc:
        worker = current_worker()
        if worker is None:
            raise
        raise type(exc)(f"{exc.message} (on worker {worker})", *exc.fields) from None


def worker_versions() -> dict[str, str]:
    """What a cluster's worker must agree with this process on (run there): everything the
    cached results depend on (:func:`~.cache.code_versions`: streamplace's version among
    them) and the machine type."""
    # streamplace's version read now, not through code_versions' cache of it
    versions = {**code_versions(), "streamplace": streamplace.__version__}
    return {**versions, "machine": platform.machine()}


class _Inline(Executor):
    """Runs the units in this process (``jobs`` = 1), one at a time, in submission order,
    when :meth:`run_next` is called."""

    def __init__(self) -> None:
        self.queue: list[tuple[Future[Any], Callable[[], Any]]] = []

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        future: Future[Any] = Future()
        self.queue.append((future, lambda: fn(*args, **kwargs)))
        return future

    def run_next(self) -> Future[Any]:
        future, call = self.queue.pop(0)
        try:
            future.set_result(call())
        except Exception as exc:  # a KeyboardInterrupt propagates at once
            future.set_exception(exc)
        return future


class Scheduler:
    """Units of work and their follow-ups, in this process, in ``jobs`` workers or on the
    Dask cluster whose scheduler is at ``cluster``; use as a context manager (the module's
    docstring is the contract)."""

    def __init__(self, jobs: int, cluster: str | None = None) -> None:
        check_parallel(jobs, cluster)
        self.jobs = jobs
        self.cluster = cluster
        self._workers: Pool | None = None  #: None: this process runs the units
        self._pool: Executor | None = None
        #: each queued unit's order, follow-up and name
        self._pending: dict[Future[Done], tuple[int, Callable[[Done], None], str]] = {}
        self._order = itertools.count()  #: finished units are followed up in this order

    def __enter__(self) -> Scheduler:
        if self.cluster is None and self.jobs == 1:
            self._pool = _Inline()
        else:
            self._workers = open_pool(self.jobs, self.cluster, worker_versions)
            self._pool = self._workers.executor
        return self

    @property
    def workers(self) -> int | None:
        """How many workers the cluster had when it was checked (None: no cluster)."""
        cluster = self._workers.cluster if self._workers is not None else None
        return cluster.workers if cluster is not None else None

    def __exit__(self, kind: type[BaseException] | None, *exc: object) -> None:
        workers, self._workers, self._pool = self._workers, None, None
        if workers is not None:
            # on the way out by an exception, the running units are ended: they write
            # nothing (their results come back as values), so nothing half-done is left
            workers.close(cancel=kind is not None)

    def submit(
        self,
        unit: Callable[[Task], Done],
        task: Task,
        then: Callable[[Done], None],
        name: str = "a unit of work",
    ) -> None:
        """Queue ``unit(task)``; ``then`` gets its :class:`~.work.Done` in :meth:`run`.
        ``name`` says which unit it is, in an error of the cluster that ran it."""
        if self._pool is None:
            raise RuntimeError("Scheduler.submit outside its with block")
        future = (
            self._pool.submit(on_worker, unit, task)
            if self.cluster is not None
            else self._pool.submit(unit, task)
        )
        self._pending[future] = (next(self._order), then, name)

    def run(self) -> None:
        """Run the units and their follow-ups until none is pending."""
        pool = self._pool
        while self._pending:
            if isinstance(pool, _Inline):
                finished = {pool.run_next()}
            else:
                finished, _ = wait(list(self._pending), return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=lambda f: self._pending[f][0]):
                _, then, name = self._pending.pop(future)
                then(self._result(future, name))  # a unit's error is raised here

    def _result(self, future: Future[Done], name: str) -> Done:
        return unit_result(future, self.cluster, name)
