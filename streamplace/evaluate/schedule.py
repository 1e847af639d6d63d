"""The scheduler of an evaluation's units of work (:mod:`.work`, :mod:`.testing`).

:class:`Scheduler`'s contract, for ``jobs`` worker processes:

- :meth:`Scheduler.submit` queues ``unit(task)`` with a follow-up ``then``. With ``jobs`` = 1
  the unit runs in this process, one at a time, in submission order; with more, in a worker
  process (spawned, not forked; the unit and its task must pickle).
- :meth:`Scheduler.run` waits for units until none is pending. Each finished unit's
  follow-up runs in this process with the unit's :class:`~.work.Done`; a follow-up may submit
  more units (a model's follow-up submits its tests). Units that finish together are followed
  up in submission order, and with ``jobs`` = 1 a unit's follow-up runs before the next unit
  starts, as with workers.
- A unit's exception is raised from :meth:`Scheduler.run`, in this process, where its
  follow-up would have run.
- Leaving the ``with`` block by an exception (a unit's error, a follow-up's, Ctrl-C)
  cancels the queued units and does not wait for those running; leaving it normally waits
  for the workers to exit. What finished was written to the cache by the unit itself.
"""

from __future__ import annotations

import itertools
import multiprocessing
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from types import TracebackType
from typing import Any, TypeVar

from streamplace.evaluate.work import Done

Task = TypeVar("Task")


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
    """Units of work and their follow-ups, in this process or in ``jobs`` workers; use as a
    context manager (the module's docstring is the contract)."""

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs
        self._pool: Executor | None = None
        self._pending: dict[Future[Done], tuple[int, Callable[[Done], None]]] = {}
        self._order = itertools.count()  #: finished units are followed up in this order

    def __enter__(self) -> Scheduler:
        if self.jobs == 1:
            self._pool = _Inline()
        else:
            # spawn, not fork: a forked torch with live OpenMP threads can hang
            self._pool = ProcessPoolExecutor(
                max_workers=self.jobs, mp_context=multiprocessing.get_context("spawn")
            )
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        pool, self._pool = self._pool, None
        if isinstance(pool, ProcessPoolExecutor):
            if kind is None:
                pool.shutdown(wait=True)
            else:
                pool.shutdown(wait=False, cancel_futures=True)

    def submit(
        self, unit: Callable[[Task], Done], task: Task, then: Callable[[Done], None]
    ) -> None:
        """Queue ``unit(task)``; ``then`` gets its :class:`~.work.Done` in :meth:`run`."""
        if self._pool is None:
            raise RuntimeError("Scheduler.submit outside its with block")
        self._pending[self._pool.submit(unit, task)] = (next(self._order), then)

    def run(self) -> None:
        """Run the units and their follow-ups until none is pending."""
        pool = self._pool
        while self._pending:
            if isinstance(pool, _Inline):
                finished = {pool.run_next()}
            else:
                finished, _ = wait(list(self._pending), return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=lambda f: self._pending[f][0]):
                _, then = self._pending.pop(future)
                then(future.result())  # a unit's error is raised here, in this process
