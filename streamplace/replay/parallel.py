"""A batch replay in parallel: each input read by a worker (``--jobs N`` local processes, or
``--scheduler ADDRESS``, the workers of a Dask cluster, :mod:`streamplace.cluster`), its
answers played into the client's sinks in log order.

Contract:

- :class:`Parallel` is how a replay runs; ``jobs`` = 1 without a scheduler is the serial
  replay itself. ``--rate`` (pacing at recorded speed) is refused with any other, as is a
  scheduler with ``jobs`` above 1 (the cluster's workers are the jobs).
- A unit (:func:`replay_unit`) reads one input with :func:`~.reader.read_input`, the
  serial replay's own loop, into a :class:`~.reader.Recorder`, its frames numbered from 0,
  and returns them as a value (:class:`~.reader.Recorded`): the frame, lagged and smoothed
  answers, the warning lines, the input's status and the error that stopped it (a
  :class:`~streamplace.errors.StreamplaceError` naming the input, and on a cluster the
  worker). Without ``images`` the frames come back without their JPEG and tiny image.
  A worker runs with the client's torch thread count and subnormals flushed, as a command
  runs, and refuses a model file whose digest is not the client's.
- :meth:`Workers.recorded` gives input ``number`` read with the frame ``budget`` the
  serial replay would give it, so every output is the serial replay's. Each input is first
  read with the whole ``max_frames``; one that read at least the budget left is read again
  with that budget (then no budget is left for the inputs after it, so once a replay).
- At most one input more than there are workers is read ahead of the one played: the
  client holds at most that many inputs' answers.
- Leaving the ``with`` block by an exception (an input's error, Ctrl-C) or with inputs
  still queued cancels them; the local workers this process started are ended, a
  cluster is left running (only this client is closed).

``distributed`` is imported only to reach a scheduler.
"""

from __future__ import annotations

import platform
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from streamplace.atomic import file_sha256
from streamplace.classifier.model import PlaceModel
from streamplace.classifier.modelfile import load_model
from streamplace.cluster import (
    Pool,
    check_parallel,
    current_worker,
    open_pool,
    unit_result,
)
from streamplace.cluster import worker_versions as cluster_versions
from streamplace.errors import ConfigError, ModelError, RecordingError, StreamplaceError
from streamplace.replay.config import ReplayConfig
from streamplace.replay.reader import Recorded, Recorder, Setup, read_input
from streamplace.replay.source import Clip, LogInput, LogStatus, RecordingInput, ReplayInput

if TYPE_CHECKING:
    from streamplace.bags.importer import ImportConfig


@dataclass(frozen=True)
class Parallel:
    """How a replay runs: serial (``jobs`` = 1, no scheduler), in ``jobs`` local worker
    processes, or on the workers of the Dask scheduler at ``scheduler``."""

    jobs: int = 1
    scheduler: str | None = None

    def __post_init__(self) -> None:
        check_parallel(self.jobs, self.scheduler)

    @property
    def serial(self) -> bool:
        return self.jobs == 1 and self.scheduler is None

    def check(self, config: ReplayConfig) -> None:
        """Refuse pacing with a parallel replay (the one home of that rule)."""
        if not self.serial and config.rate is not None:
            if self.scheduler is None:
                text, name = f"{{jobs}} {self.jobs}", "jobs"
            else:
                text, name = "{scheduler}", "scheduler"
            raise ConfigError(
                f"{{rate}} paces one replay's frames at recorded speed; {text} replays the logs "
                "at once: give one or the other",
                "rate",
                name,
            )


def worker_versions() -> dict[str, str]:
    """What a cluster's worker must agree with this process on (run there): streamplace's,
    Python's, numpy's and torch's versions (the posteriors are torch's) and the machine
    type."""
    import torch

    return {**cluster_versions(), "torch": str(torch.__version__), "machine": platform.machine()}


class Plan(NamedTuple):
    """What every unit of one replay shares."""

    model_path: Path
    model_sha256: str
    config: ReplayConfig
    clip: Clip
    images: bool  #: the frames' JPEG and tiny image come back
    threads: int  #: torch threads, as the client's


class RecordingSpec(NamedTuple):
    """A recording to open on the worker (an open one does not travel)."""

    path: Path
    config: ImportConfig
    kind: str  #: what :func:`~streamplace.bags.source.recording_kind` found it to be


class Task(NamedTuple):
    plan: Plan
    number: int
    source: LogInput | RecordingSpec
    unknown: frozenset[str]  #: the rooms not the model's already said for this input
    budget: int | None


def portable(source: ReplayInput) -> LogInput | RecordingSpec:
    """``source`` as a unit receives it: a log as it is (its path and metadata), a recording
    as its path and how to read it."""
    if isinstance(source, RecordingInput):
        return RecordingSpec(source.path, source.recording.config, source.recording.kind)
    return source


_MODELS: dict[tuple[Path, str], PlaceModel] = {}  #: a worker's model, loaded once


def replay_unit(task: Task) -> Recorded:
    """Read one input as the module docstring says (run on a worker)."""
    import torch

    plan = task.plan
    worker = current_worker()
    path = task.source.path
    recorder = Recorder(plan.images)
    status = LogStatus(path)
    error: StreamplaceError | None = None
    threads = torch.get_num_threads()
    torch.set_num_threads(plan.threads)
    torch.set_flush_denormal(True)
    try:
        setup = Setup.of(_model(plan), plan.config, plan.clip)
        source = _open(task.source)
        try:
            status = LogStatus(Path(source.name))  # as the serial replay names it
            read_input(
                setup,
                task.number,
                source,
                status,
                recorder,
                first=0,
                budget=task.budget,
                unknown=set(task.unknown),
            )
        finally:
            source.close()
    except StreamplaceError as exc:
        error = (
            exc if worker is None else type(exc)(f"{exc.message} (on worker {worker})", *exc.fields)
        )
    except OSError as exc:  # read on a node where it is not what it is here
        where = "" if worker is None else f" on worker {worker}"
        error = RecordingError(f"{path}: cannot be read{where}: {exc.strerror or exc}")
    finally:
        torch.set_num_threads(threads)
    return Recorded(task.number, tuple(recorder.events), status, error)


def _open(source: LogInput | RecordingSpec) -> ReplayInput:
    if isinstance(source, LogInput):
        return source
    return RecordingInput(source.path, source.config, kind=source.kind)


def _model(plan: Plan) -> PlaceModel:
    """The model of ``plan``, refused when the file here is not the client's."""
    worker = current_worker()
    if file_sha256(plan.model_path) != plan.model_sha256:
        where = "here" if worker is None else f"on worker {worker}"
        raise ModelError(
            f"{plan.model_path}: the model file {where} is not the one the replay was given "
            "(its SHA-256 differs): every worker needs the same file at the same path"
        )
    key = (plan.model_path, plan.model_sha256)
    if key not in _MODELS:
        _MODELS.clear()
        _MODELS[key] = load_model(plan.model_path)
    return _MODELS[key]


class Workers:
    """The workers of a parallel replay of ``sources``; use as a context manager (the
    module's docstring is the contract)."""

    def __init__(
        self,
        parallel: Parallel,
        plan: Plan,
        sources: list[LogInput | RecordingSpec],
        unknown: list[set[str]],
    ) -> None:
        self.parallel = parallel
        self.plan = plan
        self.sources = sources
        self.unknown = [frozenset(u) for u in unknown]
        self._workers: Pool | None = None
        self._window = parallel.jobs + 1
        self._futures: dict[int, Future[Recorded]] = {}  #: submitted, not yet played
        self._every: list[Future[Recorded]] = []  #: every unit submitted
        self._submitted = 0  #: inputs submitted so far (a prefix)

    def __enter__(self) -> Workers:
        self._workers = open_pool(self.parallel.jobs, self.parallel.scheduler, worker_versions)
        if self._workers.cluster is not None:
            self._window = self._workers.cluster.workers + 1
        return self

    def __exit__(self, *exc: object) -> None:
        workers, self._workers = self._workers, None
        cancel = exc[0] is not None or any(not f.done() for f in self._every)
        self._futures.clear()
        self._every.clear()
        if workers is not None:
            workers.close(cancel=cancel)  # their units' answers are not wanted: end them

    def recorded(self, number: int, budget: int | None) -> Recorded:
        """Input ``number`` as a serial replay with ``budget`` frames left would read it."""
        whole = self.plan.clip.max_frames
        while self._submitted < min(number + self._window, len(self.sources)):
            self._futures[self._submitted] = self._submit(self._submitted, whole)
            self._submitted += 1
        done = self._result(self._futures.pop(number), number)
        if budget is not None and budget != whole and done.status.frames >= budget:
            # it read what is left or more: read it again as the serial replay does
            for later in sorted(self._futures):  # and no frame is left for the inputs after it
                self._futures.pop(later).cancel()
            done = self._result(self._submit(number, budget), number)
        return done

    def _submit(self, number: int, budget: int | None) -> Future[Recorded]:
        assert self._workers is not None, "use Workers as a context manager"
        task = Task(self.plan, number, self.sources[number], self.unknown[number], budget)
        future = self._workers.executor.submit(replay_unit, task)
        self._every.append(future)
        return future

    def _result(self, future: Future[Recorded], number: int) -> Recorded:
        name = f"the replay of {self.sources[number].path}"
        return unit_result(future, self.parallel.scheduler, name)
