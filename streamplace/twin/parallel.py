"""The sequences of one render shared out: ``--jobs N`` processes of this machine, or the
workers of a Dask cluster (``--scheduler ADDRESS``, :mod:`streamplace.cluster`).

Contract:

- A :class:`SequenceUnit` is one sequence of a request, its frames chosen and its
  ``twin.json`` metadata made, every check of the request done (by
  :func:`streamplace.twin.job.render_sequences`, before any unit runs). :func:`render_unit`
  renders it wherever it runs as the serial path does: the same renderer factory, seeded by
  the sequence's run seed, and the same :func:`~streamplace.twin.sequence.write_sequence`
  (a hidden temporary folder beside the target, renamed into place when complete). The
  files are therefore a serial render's, byte for byte; a worker killed mid-sequence leaves
  only its hidden temporary folder, which no render takes for a sequence and the next
  write of that sequence removes (its process is gone).
- :func:`render_units` runs the units in ``jobs`` spawned processes (not forked), or on the
  cluster at ``scheduler`` (then ``jobs`` is 1: :func:`streamplace.cluster.check_parallel`),
  under one progress bar over all frames (advanced as each sequence completes), and
  returns each unit's (folder, frame count) in the units' order. A unit's error is raised
  here, in this process; queued units are then cancelled, and running ones are ended
  (local workers, :func:`streamplace.cluster.end_pool`: a sequence they had not renamed
  into place stays a hidden temporary, which no render takes for a sequence) or their
  results dropped (on a cluster). A local worker process that dies is one line; so is a
  cluster failure (:func:`streamplace.cluster.unit_result`). The notes a unit warns (stale
  temporary folders removed) are warned again here.
- On a cluster, before any unit: every worker must agree with this process on
  :func:`render_versions` (streamplace, Python, numpy, OpenCV: the JPEG bytes depend on
  it), and must see the output folder at the same path (a probe file made here is looked
  for there): the workers write the sequences themselves, so ``-o`` is shared storage,
  the same path on every node. ``distributed`` is imported for ``--scheduler`` only.
"""

from __future__ import annotations

import os
import secrets
import sys
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from streamplace.cluster import (
    Cluster,
    check_parallel,
    open_pool,
    unit_result,
    worker_versions,
)
from streamplace.cold import Pose
from streamplace.errors import ClusterError, StreamplaceWarning, UsageError
from streamplace.twin.plans.building import turn
from streamplace.twin.plans.grid import FloorPlan
from streamplace.twin.sequence import FrameRenderer, TwinFrame, write_sequence

#: Builds the frame renderer for a plan, the cells its path needs, a condition, a run seed.
RendererFactory = Callable[[FloorPlan, npt.NDArray[np.bool_], str, int], FrameRenderer]


@dataclass(frozen=True, eq=False)
class SequenceUnit:
    """One sequence to render and write, checked: everything :func:`render_unit` needs."""

    root: Path  #: the output root, absolute (it must mean the same folder where it runs)
    lab: str
    name: str  #: seq<N>_<cond><K>
    frames: tuple[TwinFrame, ...]  #: the chosen frames
    plan: FloorPlan
    keep_free: npt.NDArray[np.bool_]
    condition: str
    run_seed: int
    rotation: float  #: the plan's frame is the poses' frame turned by -rotation
    meta: Mapping[str, object]  #: recorded in twin.json
    force: bool
    renderer: RendererFactory  #: a module-level function (units are pickled)


class Rendered(NamedTuple):
    """What a unit sends back: its folder, frame count and the notes it warned."""

    folder: Path
    frames: int
    notes: tuple[str, ...]


def in_plan_frame(render: FrameRenderer, rotation: float) -> FrameRenderer:
    """``render`` for map-frame poses, when the plan's frame is the map turned by
    -``rotation``."""

    def turned(pose: Pose, yaw_rate: float) -> bytes:
        return render(turn(pose, -rotation), yaw_rate)

    return turned


def render_unit(unit: SequenceUnit) -> Rendered:
    """Render and write one sequence, in whichever process runs it (one OpenCV thread:
    the units already fill the cores)."""
    import cv2

    cv2.setNumThreads(1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", StreamplaceWarning)
        render = unit.renderer(unit.plan, unit.keep_free, unit.condition, unit.run_seed)
        if unit.rotation != 0.0:
            render = in_plan_frame(render, unit.rotation)
        folder = write_sequence(
            unit.root, unit.lab, unit.name, unit.frames, render, force=unit.force, meta=unit.meta
        )
    notes = tuple(str(w.message) for w in caught if issubclass(w.category, StreamplaceWarning))
    return Rendered(folder, len(unit.frames), notes)


def render_versions() -> dict[str, str]:
    """What a cluster's worker must agree with this process on to write the same bytes
    (run there): :func:`streamplace.cluster.worker_versions` and OpenCV's version."""
    import cv2

    return {**worker_versions(), "opencv": str(cv2.__version__)}


def sees(path: str) -> bool:
    """Whether the file ``path`` exists here (run on each worker)."""
    return os.path.isfile(path)


def check_shared(cluster: Cluster, root: Path) -> None:
    """Refuse (ClusterError) a cluster one of whose workers does not see the output folder
    ``root`` at the same path: a probe file is made in it here and looked for there."""
    probe = root / f".streamplace-render-probe.{os.getpid()}.{secrets.token_hex(4)}.partial"
    try:
        probe.touch(exist_ok=False)
    except OSError as exc:
        raise UsageError(f"{root}: cannot write here: {exc.strerror}") from None
    try:
        answers: dict[str, object] = cluster.client.run(sees, str(probe), on_error="return")
    finally:
        probe.unlink(missing_ok=True)
    for worker, seen in sorted(answers.items()):
        if seen is not True:
            raise ClusterError(
                f"worker {worker} of {cluster.address} does not see the output folder {root}: "
                "the workers write the sequences, so {out} must be shared storage at the same "
                "path on every node",
                "out",
            )


def render_units(
    units: Sequence[SequenceUnit],
    *,
    jobs: int,
    scheduler: str | None = None,
    progress: bool = False,
) -> list[Rendered]:
    """Render ``units`` in ``jobs`` processes, or on the Dask cluster at ``scheduler``; the
    results in the units' order (the module's docstring is the contract)."""
    check_parallel(jobs, scheduler)
    pool = open_pool(min(jobs, len(units)), scheduler, render_versions)
    try:
        if pool.cluster is not None:  # the workers write the sequences: they must see -o
            for root in sorted({u.root for u in units}):
                root.mkdir(parents=True, exist_ok=True)
                check_shared(pool.cluster, root)
        results = _run(pool.executor, units, scheduler, progress)
    except BaseException:
        pool.close(cancel=True)  # a worker ended mid-sequence leaves its temporary only
        raise
    pool.close(cancel=False)
    return results


def _run(
    pool: Executor, units: Sequence[SequenceUnit], scheduler: str | None, progress: bool
) -> list[Rendered]:
    futures = [pool.submit(render_unit, unit) for unit in units]
    order = {future: k for k, future in enumerate(futures)}
    results: dict[int, Rendered] = {}
    pending: set[Future[Rendered]] = set(futures)
    with tqdm(
        total=sum(len(u.frames) for u in units),
        unit="frame",
        desc=f"{len(units)} sequences",
        disable=not progress,
        file=sys.stderr,
    ) as bar:
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=order.__getitem__):
                unit = units[order[future]]
                done = unit_result(future, scheduler, f"the render of {unit.lab}/{unit.name}")
                results[order[future]] = done
                bar.update(done.frames)
                for note in done.notes:
                    warnings.warn(StreamplaceWarning(note), stacklevel=2)
    return [results[k] for k in range(len(units))]
