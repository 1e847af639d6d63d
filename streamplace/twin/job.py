"""``streamplace render``: render a twin sequence in the COLD layout (issue 3, item 7).

Two sources:

- ``--places <lab>/seq<N>_<cond><K>/localization/places.lst``: the floor plan is grown
  around that real trajectory (:mod:`streamplace.twin.floorplan`) and every recorded frame
  is rendered with its exact name, time and label. The output sequence is
  ``<out>/<lab>/seq<N>_<condition><K>``: number and index from the source, condition from
  ``--condition``.
- ``--procedural SEED``: lab ``twin<SEED>`` (:mod:`streamplace.twin.procedural`), with the
  tour of sequence ``--sequence N`` (odd: standard path, even: extended path) and run
  ``--run K`` (another drive of that kind; conditions of one run share the drive), written
  as ``<out>/twin<SEED>/seq<N>_<condition><K>``.

The floor plan, the path and the odometry depend only on the source (and ``N``); the
condition changes only the light, and the run seed (by default derived from lab and
sequence name) the run-to-run changes. ``--start/--end/--every/--max-frames`` render a
clip; the scene is still built for the whole path, so a clip's frames equal the full
render's.
"""

from __future__ import annotations

import math
import sys
import zlib
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from streamplace.cold import CONDITIONS, Pose, open_sequence
from streamplace.errors import DatasetError, UsageError
from streamplace.twin.floorplan import densify_path, plan_from_frames
from streamplace.twin.odometry import drifting_odometry
from streamplace.twin.plan import FloorPlan
from streamplace.twin.procedural import lab_name, procedural_plan
from streamplace.twin.sequence import (
    FrameRenderer,
    TwinFrame,
    frames_from_cold,
    frames_from_tour,
    subset,
    write_sequence,
)
from streamplace.twin.tour import TourConfig, cold_route, keep_free_mask, plan_tour

#: Builds the frame renderer for a plan, the cells its path needs, a condition, a run seed.
RendererFactory = Callable[[FloorPlan, npt.NDArray[np.bool_], str, int], FrameRenderer]

#: Cells within this distance of the path are kept clear of furniture (the scene builder
#: adds the robot's half width on top), metres.
_PATH_RADIUS = 0.1
_DAY_NS = 86_400 * 1_000_000_000
_RUN_GAP_NS = 2 * 3_600 * 1_000_000_000  # runs of one sequence start two hours apart


class RenderJob(NamedTuple):
    """Everything a render needs except the renderer: where, what, and how it was made."""

    plan: FloorPlan
    lab: str
    name: str  #: seq<N>_<cond><K>
    frames: list[TwinFrame]
    keep_free: npt.NDArray[np.bool_]
    run_seed: int
    meta: dict[str, object]  #: recorded in twin.json
    source: Path | None  #: the real sequence folder, if any


def _seed(text: str) -> int:
    return zlib.crc32(text.encode("utf-8"))


def _run_seed(lab: str, number: int, run: int) -> int:
    """The default seed of the run-to-run changes: one per drive (lab, N, K), shared by its
    conditions, so that the conditions of one drive differ in light only."""
    return _seed(f"{lab}/seq{number}/run{run}")


def job_from_places(places: Path, condition: str, run_seed: int | None) -> RenderJob:
    """The render job for a real label file (see the module docstring for names)."""
    if places.name != "places.lst" or places.parent.name != "localization":
        raise UsageError(
            f"{places}: --places must be <lab>/seq<N>_<cond><K>/localization/places.lst"
        )
    if not places.is_file():
        raise DatasetError(f"{places}: no such label file")
    sequence = open_sequence(places.parent.parent)
    info = sequence.info
    cold_frames = list(sequence.frames())
    if not cold_frames:
        raise DatasetError(f"{places}: label file has no frames")
    plan = plan_from_frames(info.lab, cold_frames)
    poses = np.array([list(f.pose) for f in cold_frames], dtype=np.float64)
    odometry = drifting_odometry(poses, [_seed(info.lab), info.number])
    name = f"seq{info.number}_{condition}{info.condition_index}"
    seed = (
        run_seed if run_seed is not None else _run_seed(info.lab, info.number, info.condition_index)
    )
    path, _ = densify_path(
        poses[:, :2], np.zeros(len(poses), np.int64), step=plan.resolution / 2, max_link=0.6
    )
    return RenderJob(
        plan=plan,
        lab=info.lab,
        name=name,
        frames=frames_from_cold(cold_frames, odometry),
        keep_free=keep_free_mask(plan, path, _PATH_RADIUS),
        run_seed=seed,
        meta={"source": str(places), "condition": condition, "run_seed": seed},
        source=info.path,
    )


def job_from_procedural(
    seed: int, number: int, condition: str, run_seed: int | None, run: int = 1
) -> RenderJob:
    """The render job for run ``run`` (COLD's K) of sequence ``number`` of lab ``seed``.

    As in COLD, each run is a drive of its own along the sequence's kind of path: runs
    differ in the tour (run 1 is the sequence's reference drive) and in time (runs are
    _RUN_GAP_NS apart, so several runs pack into one log). Conditions of one run share the
    drive, so that they differ in appearance only.
    """
    if seed < 0:
        raise UsageError(f"--procedural seed must be non-negative, got {seed}")
    if number < 1:
        raise UsageError(f"--sequence must be at least 1, got {number}")
    if run < 1:
        raise UsageError(f"--run must be at least 1, got {run}")
    plan = procedural_plan(seed)
    config = TourConfig()
    start_ns = config.start_ns + (number - 1) * _DAY_NS + (run - 1) * _RUN_GAP_NS
    config = replace(config, start_ns=start_ns)
    drive = [seed, number] if run == 1 else [seed, number, run]
    tour = plan_tour(plan, cold_route(plan, number), drive, config)
    odometry = drifting_odometry(tour.poses, [*drive, 1])
    lab = lab_name(seed)
    name = f"seq{number}_{condition}{run}"
    rseed = run_seed if run_seed is not None else _run_seed(lab, number, run)
    path, _ = densify_path(
        tour.path,
        np.zeros(len(tour.path), np.int64),
        step=plan.resolution / 2,
        max_link=math.inf,
    )
    return RenderJob(
        plan=plan,
        lab=lab,
        name=name,
        frames=frames_from_tour(tour, odometry),
        keep_free=keep_free_mask(plan, path, _PATH_RADIUS),
        run_seed=rseed,
        meta={
            "source": f"procedural:{seed}",
            "condition": condition,
            "run_seed": rseed,
            "path": "standard" if number % 2 else "extended",
            "run": run,
            "visits": list(tour.visits),
        },
        source=None,
    )


def twin_renderer(
    plan: FloorPlan, keep_free: npt.NDArray[np.bool_], condition: str, run_seed: int
) -> FrameRenderer:
    """The twin's renderer (:mod:`streamplace.twin.scene`, :mod:`streamplace.twin.render`)
    as a pose -> JPEG function."""
    from streamplace.twin.render import Renderer, encode_jpeg
    from streamplace.twin.scene import build_scene

    renderer = Renderer(build_scene(plan, keep_free=keep_free), condition, run_seed)

    def render(pose: Pose, yaw_rate: float) -> bytes:
        return encode_jpeg(renderer.render(pose, yaw_rate))

    return render


def render_sequence(
    out: Path,
    *,
    places: Path | None = None,
    procedural: int | None = None,
    condition: str,
    sequence: int | None = None,
    run: int | None = None,
    run_seed: int | None = None,
    start: int = 0,
    end: int | None = None,
    every: int = 1,
    max_frames: int | None = None,
    force: bool = False,
    progress: bool | None = None,
    renderer: RendererFactory = twin_renderer,
) -> tuple[Path, int]:
    """Render one twin sequence into ``out``; return its folder and frame count.

    ``progress=None`` shows a bar on stderr only when stderr is a terminal."""
    if (places is None) == (procedural is None):
        raise UsageError("give exactly one of --places PLACES.lst and --procedural SEED")
    if condition not in CONDITIONS:
        raise UsageError(f"--condition must be one of {', '.join(CONDITIONS)}, got {condition!r}")
    if places is not None:
        if sequence is not None or run is not None:
            raise UsageError(
                "--sequence and --run are for --procedural; --places takes them from the path"
            )
        job = job_from_places(places, condition, run_seed)
    else:
        assert procedural is not None
        job = job_from_procedural(
            procedural,
            1 if sequence is None else sequence,
            condition,
            run_seed,
            1 if run is None else run,
        )
    target = out / job.lab / job.name
    if job.source is not None and target.resolve() == job.source.resolve():
        raise UsageError(f"{target}: would overwrite the source sequence; choose another -o")
    chosen = subset(job.frames, start=start, end=end, every=every, max_frames=max_frames)
    meta = dict(job.meta)
    if len(chosen) != len(job.frames):
        meta["clip"] = {"start": start, "end": end, "every": every, "max_frames": max_frames}
    render = renderer(job.plan, job.keep_free, condition, job.run_seed)
    show = sys.stderr.isatty() if progress is None else progress
    with tqdm(
        total=len(chosen),
        unit="frame",
        desc=f"{job.lab}/{job.name}",
        disable=not show,
        file=sys.stderr,
    ) as bar:
        folder = write_sequence(
            out,
            job.lab,
            job.name,
            chosen,
            render,
            force=force,
            on_frame=lambda _: bar.update(1),
            meta=meta,
        )
    return folder, len(chosen)
