"""Run-to-run changes of a scene: what differs between two drives through one building.

COLD records each path several times, on other days (Ullah et al. 2007; thesis figure
2.1b shows one room on two runs): chairs and small objects move a little, some go, doors
the robot does not pass are open on one day and closed on another, and people stand in
some rooms. A run seed fixes all of it, the same for every lighting condition of a run, so
that the conditions of one drive differ in light only. The geometry of the building (walls,
doorways, heavy furniture) never changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from streamplace.twin.scene import textures as tx
from streamplace.twin.scene.build import Doorway, Scene
from streamplace.twin.scene.furniture import Box


@dataclass(frozen=True)
class RunConfig:
    """How much two runs differ."""

    move_sigma: float = 0.15  # metres, std of a movable object's shift between runs
    door_close_p: float = 0.3  # chance a door off the robot's path is closed in a run
    drop_p: float = 0.1  # chance a small movable object is missing in a run
    people: tuple[int, int] = (1, 3)  # people standing in the lab per run (min, max)


@dataclass(frozen=True, eq=False)
class RunChanges:
    """The state of a scene on one run."""

    closed: tuple[Doorway, ...]  #: doorways whose door is shut
    boxes: tuple[Box, ...]  #: the furniture as it stands, and the people
    sun_azimuth: float  #: where the sun stands on a sunny day, radians


def vary_run(scene: Scene, run_seed: int, config: RunConfig | None = None) -> RunChanges:
    """The changes of run ``run_seed`` (deterministic in the seed and the lab's name)."""
    cfg = config if config is not None else RunConfig()
    lab_seed = tx.stable_seed(scene.plan.lab, "run")
    rng = np.random.default_rng([int(run_seed) & (2**63 - 1), lab_seed])
    closed = tuple(
        door for door in scene.doorways if door.closable and rng.random() < cfg.door_close_p
    )
    boxes = _vary_boxes(scene, rng, cfg)
    azimuth = float(rng.uniform(0, 2 * np.pi))
    return RunChanges(closed, tuple(boxes), azimuth)


def _vary_boxes(scene: Scene, rng: np.random.Generator, cfg: RunConfig) -> list[Box]:
    plan = scene.plan
    keep = scene.keep_free
    free = plan.free() & ~keep
    out: list[Box] = []
    for box in scene.boxes:
        if box.movable:
            if box.z1 < 0.6 and rng.random() < cfg.drop_p:
                continue
            dx, dy = np.clip(rng.normal(0.0, cfg.move_sigma, 2), -0.4, 0.4)
            moved = box._replace(x0=box.x0 + dx, x1=box.x1 + dx, y0=box.y0 + dy, y1=box.y1 + dy)
            if _fits(scene, moved, free, box.room):
                box = moved
        out.append(box)
    lo, hi = cfg.people
    n_people = int(rng.integers(lo, hi + 1))
    ii, jj = np.nonzero(
        free & ~cv2.dilate(keep.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    )
    for k in range(n_people if len(ii) else 0):
        pick = int(rng.integers(len(ii)))
        x, y = plan.centre_of(int(ii[pick]), int(jj[pick]))
        person = Box(
            x - 0.22,
            y - 0.15,
            x + 0.22,
            y + 0.15,
            0.0,
            1.6 + 0.2 * rng.random(),
            scene.person[k % len(scene.person)],
            int(plan.rooms[ii[pick], jj[pick]]),
            "person",
            True,
        )
        if _fits(scene, person, free, person.room):
            out.append(person)
    return out


def _fits(scene: Scene, box: Box, free: npt.NDArray[np.bool_], room: int) -> bool:
    plan = scene.plan
    i0, j0 = plan.cell_of(box.x0, box.y0)
    i1, j1 = plan.cell_of(box.x1, box.y1)
    h, w = plan.shape
    if i0 < 0 or j0 < 0 or i1 >= h or j1 >= w:
        return False
    region = (slice(i0, i1 + 1), slice(j0, j1 + 1))
    return bool(free[region].all() and (plan.rooms[region] == room).all())
