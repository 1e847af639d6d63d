"""``streamplace render``: render twin sequences in the COLD layout.

:func:`render_sequences` (and :func:`render_sequence`, for one) renders what a
:class:`~streamplace.twin.request.RenderRequest` asks, from one of two sources:

- ``--places``, real label files ``<lab>/seq<N>_<cond><K>/localization/places.lst`` (or
  lab folders holding them): one building per lab part is grown around the union of its
  files' trajectories (:mod:`streamplace.twin.plans.building`), and each sequence is rendered
  through it. Run 1 is the recorded drive, every frame with its exact name, time and label;
  ``--run K`` (K >= 2) is another drive along it (:mod:`streamplace.twin.routes.redrive`). The
  output is ``<out>/<lab>/seq<N>_<condition><K>``: N from the source, K from ``--run`` or
  the source, the condition from ``--condition``.
- ``--procedural SEED``: lab ``twin<SEED>`` (:mod:`streamplace.twin.plans.procedural`), with the
  tour of sequence ``--sequence N`` (odd: standard path, even: extended path) and run
  ``--run K`` (another drive of that kind; conditions of one run share the drive), written
  as ``<out>/twin<SEED>/seq<N>_<condition><K>``.

The floor plan, the path and the odometry depend only on the source (and ``N``, ``K``);
the condition changes only the light, and the run seed (by default derived from lab,
sequence number and run) the run-to-run changes. ``--first-frame/--stop-frame/--every/
--max-frames`` render a clip; the scene is still built for the whole building, so a
clip's frames equal the full render's.

One request renders one procedural sequence, or every label file its ``--places`` bring
(one condition, one run). ``--jobs N`` renders those sequences in N processes and
``--scheduler ADDRESS`` on a Dask cluster's workers (:mod:`.parallel`): the same files,
byte for byte, as one after another (each sequence is seeded by its own run seed); with
``--jobs 1`` they are rendered here, in order, each under its own progress bar.
"""

from __future__ import annotations

import math
import sys
import warnings
import zlib
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from streamplace.cold import TWIN_MARKER, Pose, path_kind, sequence_name
from streamplace.errors import StreamplaceWarning, UsageError
from streamplace.twin.parallel import (
    RendererFactory,
    SequenceUnit,
    in_plan_frame,
    render_units,
)
from streamplace.twin.plans.building import (
    Building,
    LabelFile,
    build,
    find_label_files,
    group_by_part,
    read_label_file,
)
from streamplace.twin.plans.grid import FloorPlan, keep_free_mask
from streamplace.twin.plans.grown import densify_path
from streamplace.twin.plans.outline import outline
from streamplace.twin.plans.procedural import lab_name, procedural_plan
from streamplace.twin.request import RenderRequest
from streamplace.twin.routes.odometry import drifting_odometry
from streamplace.twin.routes.redrive import RUN_GAP_NS, redrive
from streamplace.twin.routes.tour import TourConfig, cold_route, plan_tour
from streamplace.twin.sequence import (
    FrameRenderer,
    TwinFrame,
    frames_from_cold,
    frames_from_drive,
    frames_from_tour,
    subset,
    write_sequence,
)

#: Cells within this distance of the path are kept clear of furniture (the scene builder
#: adds the robot's half width on top), metres.
_PATH_RADIUS = 0.1
_DAY_NS = 86_400 * 1_000_000_000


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
    rotation: float = 0.0  #: the plan's frame is the poses' frame turned by -rotation


def _seed(text: str) -> int:
    return zlib.crc32(text.encode("utf-8"))


def _run_seed(lab: str, number: int, run: int) -> int:
    """The default seed of the run-to-run changes: one per drive (lab, N, K), shared by its
    conditions, so that the conditions of one drive differ in light only."""
    return _seed(f"{lab}/seq{number}/run{run}")


def jobs_from_places(
    places: Sequence[Path],
    condition: str,
    run_seed: int | None,
    run: int | None = None,
    *,
    force_merge: bool = False,
) -> list[RenderJob]:
    """Render jobs for every label file in ``places`` (label files, or lab folders whose
    label files are all taken), one building per lab part.

    Label files named one by one must all be of one lab part (:func:`building.build`
    refuses others); a lab folder brings each of its parts as a building of its own."""
    if not places:
        raise UsageError("{places} needs at least one label file or lab folder", "places")
    paths: list[Path] = []
    folders = False
    for p in places:
        if p.is_dir():
            folders = True
            paths.extend(find_label_files(p))
        else:
            paths.append(p)
    unique = sorted(set(paths), key=paths.index)
    files = [read_label_file(p) for p in unique]
    groups = group_by_part(files) if folders else [files]
    jobs = []
    for group in groups:
        building = build(group, force_merge=force_merge)
        keep = _keep_free(building)
        for label_file in building.sources:
            jobs.append(job_from_building(building, label_file, condition, run_seed, run, keep))
    names = [f"{j.lab}/{j.name}" for j in jobs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise UsageError(f"two label files would render into one sequence: {', '.join(twice)}")
    return jobs


def _keep_free(building: Building) -> npt.NDArray[np.bool_]:
    """The cells every recorded path of the building needs (furniture stays off them), so
    that one scene serves all its sequences."""
    pts = [building.path_cells([f.pose for f in s.frames]) for s in building.sources]
    return keep_free_mask(building.plan, np.concatenate(pts), _PATH_RADIUS)


def job_from_building(
    building: Building,
    label_file: LabelFile,
    condition: str,
    run_seed: int | None,
    run: int | None = None,
    keep_free: npt.NDArray[np.bool_] | None = None,
) -> RenderJob:
    """The render job for one label file of ``building``: run 1 (the default) is the
    recorded drive, every name, time and label exactly; run K >= 2 another drive along it
    (:mod:`streamplace.twin.routes.redrive`). The sequence is ``seq<N>_<condition><K>``, K from
    ``run`` or else from the source's name."""
    if run is not None and run < 1:
        raise UsageError(f"{{run}} must be at least 1, got {run}", "run")
    info = label_file.info
    cold_frames = list(label_file.frames)
    k = info.condition_index if run is None else run
    if run is None or run == 1:
        poses = np.array([list(f.pose) for f in cold_frames], dtype=np.float64)
        odometry = drifting_odometry(poses, [_seed(info.lab), info.number])
        frames = frames_from_cold(cold_frames, odometry)
    else:
        drive = redrive(cold_frames, run, [_seed(info.lab), info.number], building.fits)
        odometry = drifting_odometry(drive.poses, [_seed(info.lab), info.number, run])
        frames = frames_from_drive(cold_frames, drive, odometry)
    name = sequence_name(info.number, condition, k)
    seed = run_seed if run_seed is not None else _run_seed(info.lab, info.number, k)
    if keep_free is None:
        keep_free = _keep_free(building)
    meta: dict[str, object] = {
        "source": str(label_file.places),
        "condition": condition,
        "run_seed": seed,
    }
    if len(building.sources) > 1 or run is not None:
        meta["building"] = [str(f.places) for f in building.sources]
        meta["run"] = k
    return RenderJob(
        plan=building.plan,
        lab=info.lab,
        name=name,
        frames=frames,
        keep_free=keep_free,
        run_seed=seed,
        meta=meta,
        source=info.path,
        rotation=building.rotation,
    )


def job_from_procedural(
    seed: int, number: int, condition: str, run_seed: int | None, run: int = 1
) -> RenderJob:
    """The render job for run ``run`` (COLD's K) of sequence ``number`` of lab ``seed``.

    As in COLD, each run is a drive of its own along the sequence's kind of path: runs
    differ in the tour (run 1 is the sequence's reference drive) and in time (runs are
    RUN_GAP_NS apart, so several runs pack into one log). Conditions of one run share the
    drive, so that they differ in appearance only.
    """
    if seed < 0:
        raise UsageError(f"{{procedural}} seed must be non-negative, got {seed}", "procedural")
    if number < 1:
        raise UsageError(f"{{sequence}} must be at least 1, got {number}", "sequence")
    if run < 1:
        raise UsageError(f"{{run}} must be at least 1, got {run}", "run")
    plan = procedural_plan(seed)
    config = TourConfig()
    start_ns = config.motion.start_ns + (number - 1) * _DAY_NS + (run - 1) * RUN_GAP_NS
    config = replace(config, motion=replace(config.motion, start_ns=start_ns))
    drive = [seed, number] if run == 1 else [seed, number, run]
    tour = plan_tour(plan, cold_route(plan, number), drive, config)
    odometry = drifting_odometry(tour.poses, [*drive, 1])
    lab = lab_name(seed)
    name = sequence_name(number, condition, run)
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
            "path": path_kind(number),
            "run": run,
            "visits": list(tour.visits),
        },
        source=None,
    )


def twin_renderer(
    plan: FloorPlan, keep_free: npt.NDArray[np.bool_], condition: str, run_seed: int
) -> FrameRenderer:
    """The twin's renderer (:mod:`streamplace.twin.scene.build`,
    :mod:`streamplace.twin.render.renderer`) as a pose -> JPEG function."""
    from streamplace.twin.render.renderer import Renderer, encode_jpeg
    from streamplace.twin.scene.build import build_scene

    renderer = Renderer(build_scene(plan, keep_free=keep_free), condition, run_seed)

    def render(pose: Pose, yaw_rate: float) -> bytes:
        return encode_jpeg(renderer.render(pose, yaw_rate))

    return render


def render_sequence(
    request: RenderRequest, renderer: RendererFactory = twin_renderer
) -> tuple[Path, int]:
    """Render the one twin sequence ``request`` names; return its folder and frame count."""
    done = render_sequences(request, renderer)
    if len(done) != 1:
        where = ", ".join(str(p) for p in request.places)
        raise UsageError(
            f"{where}: holds {len(done)} sequences; render them with {{places}}", "places"
        )
    return done[0]


def render_sequences(
    request: RenderRequest, renderer: RendererFactory = twin_renderer
) -> list[tuple[Path, int]]:
    """Render the twin sequences ``request`` names into ``request.out``: every label file
    of its places through the building of its lab part, or one procedural sequence.
    Returns (folder, frame count) per sequence. Every job and frame range is checked before
    the first frame is rendered. With ``request.jobs`` above 1 or a ``request.scheduler``
    the sequences are rendered in parallel (:mod:`.parallel`), into the same files."""
    places, procedural, condition = request.places, request.procedural, request.condition
    sequence, run, run_seed = request.sequence, request.run, request.run_seed
    if places:  # the request's rules hold (RenderRequest): one source, a known condition
        jobs = jobs_from_places(places, condition, run_seed, run, force_merge=request.force_merge)
    else:
        assert procedural is not None
        jobs = [
            job_from_procedural(
                procedural,
                1 if sequence is None else sequence,
                condition,
                run_seed,
                1 if run is None else run,
            )
        ]
    out, force = request.out, request.force
    start, end, every, max_frames = request.start, request.end, request.every, request.max_frames
    todo = []
    for job in jobs:
        target = out / job.lab / job.name
        if job.source is not None and target.resolve() == job.source.resolve():
            raise UsageError(
                f"{target}: would overwrite the source sequence; choose another {{out}}", "out"
            )
        if target.exists() and not force:
            raise UsageError(
                f"{target}: sequence folder exists (use {{force}} to replace it)", "force"
            )
        if target.is_symlink() or (target.exists() and not (target / TWIN_MARKER).is_file()):
            raise UsageError(  # --force replaces a render, never a user's folder or a link
                f"{target}: is not a folder render made (no {TWIN_MARKER}); it is left as "
                "it is: choose another {out}",
                "out",
            )
        chosen = subset(job.frames, start=start, end=end, every=every, max_frames=max_frames)
        meta = {**job.meta, "floorplan": outline(job.plan, job.rotation)}
        if len(chosen) != len(job.frames):
            meta["clip"] = {"start": start, "end": end, "every": every, "max_frames": max_frames}
        todo.append((job, chosen, meta))
    show = sys.stderr.isatty() if request.progress is None else request.progress
    if request.scheduler is not None or (request.jobs > 1 and len(todo) > 1):
        return _render_parallel(request, todo, renderer, show)
    if request.jobs > 1:
        warnings.warn(
            StreamplaceWarning(
                f"one sequence to render: {{jobs}} {request.jobs} has nothing to share out; "
                "it is rendered in this process",
                "jobs",
            ),
            stacklevel=2,
        )
    return _render_serial(request, todo, renderer, show)


def _render_serial(
    request: RenderRequest,
    todo: Sequence[tuple[RenderJob, list[TwinFrame], dict[str, object]]],
    renderer: RendererFactory,
    show: bool,
) -> list[tuple[Path, int]]:
    """The checked sequences ``todo`` rendered here, one after another, each under its own
    progress bar (shown if ``show``)."""
    done = []
    for job, chosen, meta in todo:
        render = renderer(job.plan, job.keep_free, request.condition, job.run_seed)
        if job.rotation != 0.0:
            render = in_plan_frame(render, job.rotation)
        with tqdm(
            total=len(chosen),
            unit="frame",
            desc=f"{job.lab}/{job.name}",
            disable=not show,
            file=sys.stderr,
        ) as bar:
            folder = write_sequence(
                request.out,
                job.lab,
                job.name,
                chosen,
                render,
                force=request.force,
                on_frame=lambda _: bar.update(1),
                meta=meta,
            )
        done.append((folder, len(chosen)))
    return done


def _render_parallel(
    request: RenderRequest,
    todo: Sequence[tuple[RenderJob, list[TwinFrame], dict[str, object]]],
    renderer: RendererFactory,
    show: bool,
) -> list[tuple[Path, int]]:
    """The checked sequences ``todo`` rendered by :func:`.parallel.render_units`; each
    folder named as the serial render names it (under ``request.out`` as given)."""
    root = request.out.absolute()  # a worker's working folder is not this one
    units = [
        SequenceUnit(
            root=root,
            lab=job.lab,
            name=job.name,
            frames=tuple(chosen),
            plan=job.plan,
            keep_free=job.keep_free,
            condition=request.condition,
            run_seed=job.run_seed,
            rotation=job.rotation,
            meta=meta,
            force=request.force,
            renderer=renderer,
        )
        for job, chosen, meta in todo
    ]
    results = render_units(units, jobs=request.jobs, scheduler=request.scheduler, progress=show)
    return [
        (request.out / job.lab / job.name, done.frames)
        for (job, _, _), done in zip(todo, results, strict=True)
    ]
