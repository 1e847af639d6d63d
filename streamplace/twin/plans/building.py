"""One building per COLD lab part, from all the label files of that part.

COLD trains on one sequence and tests on the other sequences of the same lab part: other
days, other light, the same building (Ullah et al. 2007; thesis section 2.2). The label
files of one part share one pose frame (the median distance from a pose to the nearest
pose of the same room in another sequence of the part is 0.04-0.23 m in the files at hand),
so their union outlines one floor; parts A and B of a lab are other floors, in other frames,
and never go into one building.

A :class:`Building` is that floor: a :class:`~streamplace.twin.plans.grid.FloorPlan` grown around
the union of the part's paths (:func:`~streamplace.twin.plans.grown.plan_from_paths`), in a
*building frame* turned by the paths' dominant orientation so that walls run along the
grid. Poses go from the map frame of the label files into the building frame with
:meth:`Building.to_plan`; the image names keep the map poses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import numpy.typing as npt

from streamplace.cold import ColdFrame, Pose, SequenceInfo, open_sequence
from streamplace.errors import DatasetError, UsageError
from streamplace.twin.plans.grid import FloorPlan
from streamplace.twin.plans.grown import FloorplanConfig, densify_path, plan_from_paths
from streamplace.twin.plans.rectilinear import dominant_orientation

#: The label files of one part must agree to within this (median distance from a pose to
#: the nearest pose of the same room in another file), metres.
MAX_OFFSET = 0.5
#: Poses further than this from every pose of the same room in the other file are where
#: the paths do not overlap (one drive went further into the room); metres.
OVERLAP = 2.0


@dataclass(frozen=True)
class LabelFile:
    """A real ``places.lst`` and the sequence it belongs to."""

    places: Path
    info: SequenceInfo
    frames: tuple[ColdFrame, ...]


@dataclass(frozen=True, eq=False)
class Building:
    """The floor of one lab part, built from the label files in ``sources``."""

    plan: FloorPlan  #: in the building frame
    rotation: float  #: the building frame is the map frame turned by -rotation (radians)
    part: str  #: "A", "B", or "" (Ljubljana)
    sources: tuple[LabelFile, ...]  #: in order of sequence number
    offset: float  #: the largest median pose offset between two of its files, metres

    def to_plan(self, pose: Pose) -> Pose:
        """A map-frame pose (as in the label files) in the building frame."""
        return turn(pose, -self.rotation)

    def to_map(self, pose: Pose) -> Pose:
        """The inverse of :meth:`to_plan`."""
        return turn(pose, self.rotation)

    def label_at(self, pose: Pose) -> str | None:
        """The room label at a map-frame pose; None outside every room."""
        p = self.to_plan(pose)
        room = self.plan.room_at(p.x, p.y)
        return self.plan.labels[room] if room >= 0 else None

    def on_free_floor(self, pose: Pose) -> bool:
        """Whether a map-frame pose stands on free floor (in a room, not in a wall)."""
        p = self.to_plan(pose)
        i, j = self.plan.cell_of(p.x, p.y)
        h, w = self.plan.shape
        return 0 <= i < h and 0 <= j < w and bool(self._free[i, j])

    @cached_property
    def _free(self) -> npt.NDArray[np.bool_]:
        return self.plan.free()

    def fits(self, pose: Pose, label: str) -> bool:
        """Whether a map-frame pose lies on free floor inside the room ``label``."""
        return self.on_free_floor(pose) and self.label_at(pose) == label

    def path_cells(self, poses: Sequence[Pose], max_link: float = 0.6) -> npt.NDArray[np.float64]:
        """Points every half cell along map-frame ``poses``, in the building frame (consecutive
        poses further apart than ``max_link`` are not joined)."""
        xy = np.array([[q.x, q.y] for q in map(self.to_plan, poses)], dtype=np.float64)
        pts, _ = densify_path(
            xy, np.zeros(len(xy), np.int64), step=self.plan.resolution / 2, max_link=max_link
        )
        return pts


def turn(pose: Pose, angle: float) -> Pose:
    """``pose`` turned by ``angle`` radians about the origin (unchanged for 0)."""
    if angle == 0.0:
        return pose
    c, s = math.cos(angle), math.sin(angle)
    return Pose(c * pose.x - s * pose.y, s * pose.x + c * pose.y, pose.yaw + angle)


def read_label_file(places: Path) -> LabelFile:
    """Open a real label file ``<lab>/seq<N>_<cond><K>/localization/places.lst``."""
    if places.name != "places.lst" or places.parent.name != "localization":
        raise UsageError(
            f"{places}: {{places}} must be <lab>/seq<N>_<cond><K>/localization/places.lst "
            "or a lab folder",
            "places",
        )
    if not places.is_file():
        raise DatasetError(f"{places}: no such label file")
    sequence = open_sequence(places.parent.parent)
    frames = tuple(sequence.frames())
    if not frames:
        raise DatasetError(f"{places}: label file has no frames")
    return LabelFile(places, sequence.info, frames)


def find_label_files(folder: Path) -> list[Path]:
    """Every ``*/localization/places.lst`` below a lab folder (official or flattened
    layout), sorted; :class:`DatasetError` when there is none."""
    found = sorted(p for p in folder.rglob("places.lst") if p.parent.name == "localization")
    if not found:
        raise DatasetError(f"{folder}: no <seq>/localization/places.lst below this folder")
    return found


def group_by_part(files: Sequence[LabelFile]) -> list[list[LabelFile]]:
    """The files grouped by (lab, part), groups and files in a fixed order."""
    groups: dict[tuple[str, str], list[LabelFile]] = {}
    for f in files:
        groups.setdefault((f.info.lab, f.info.part), []).append(f)
    return [sorted(g, key=_order) for _, g in sorted(groups.items())]


def _order(f: LabelFile) -> tuple[int, str, int, str]:
    return (f.info.number, f.info.condition, f.info.condition_index, str(f.places))


def check_one_part(files: Sequence[LabelFile]) -> str:
    """The lab part all ``files`` belong to; :class:`UsageError` naming the files when they
    come from different labs or parts (other floors, other pose frames)."""
    labs = sorted({f.info.lab for f in files})
    if len(labs) > 1:
        names = ", ".join(f"{f.places} ({f.info.lab})" for f in files)
        raise UsageError(f"label files of different labs cannot make one building: {names}")
    for f in files:
        parts = {fr.label.part for fr in f.frames}
        if len(parts) > 1:
            found = ", ".join(sorted(parts))
            raise DatasetError(f"{f.places}: labels of several lab parts ({found})")
    parts_of = {f.info.part for f in files}
    if len(parts_of) > 1:
        names = ", ".join(f"{f.places} (part {f.info.part or 'none'})" for f in files)
        raise UsageError(f"label files of different lab parts cannot make one building: {names}")
    return files[0].info.part


def pose_offset(a: Sequence[ColdFrame], b: Sequence[ColdFrame]) -> float | None:
    """How far the paths ``a`` and ``b`` disagree where they overlap: the median, over the
    poses of ``a`` in rooms that ``b`` also visits, of the distance to the nearest pose of
    the same room in ``b``, leaving out poses more than :data:`OVERLAP` from it (parts of a
    room only one drive reached). None when they share no room."""
    found: list[npt.NDArray[np.float64]] = []
    rooms_b: dict[str, list[tuple[float, float]]] = {}
    for f in b:
        rooms_b.setdefault(f.label.text, []).append((f.pose.x, f.pose.y))
    rooms_a: dict[str, list[tuple[float, float]]] = {}
    for f in a:
        rooms_a.setdefault(f.label.text, []).append((f.pose.x, f.pose.y))
    for label, pts in sorted(rooms_a.items()):
        if label not in rooms_b:
            continue
        pa = np.array(pts)
        pb = np.array(rooms_b[label])
        nearest = np.full(len(pa), np.inf)
        for k in range(0, len(pb), 512):
            chunk = pb[k : k + 512]
            d = np.hypot(pa[:, None, 0] - chunk[None, :, 0], pa[:, None, 1] - chunk[None, :, 1])
            nearest = np.minimum(nearest, d.min(axis=1))
        found.append(nearest[nearest <= OVERLAP])
    if not found:
        return None
    near = np.concatenate(found)
    if near.size == 0:
        return math.inf
    return float(np.median(near))


def check_agreement(files: Sequence[LabelFile]) -> float:
    """The largest :func:`pose_offset` between two of ``files`` (both ways); 0.0 for one
    file. Files that share no room give no figure."""
    worst = 0.0
    for i, fa in enumerate(files):
        for fb in files[i + 1 :]:
            for x, y in ((fa, fb), (fb, fa)):
                off = pose_offset(x.frames, y.frames)
                if off is not None:
                    worst = max(worst, off)
    return worst


def build(
    files: Sequence[LabelFile],
    *,
    force_merge: bool = False,
    config: FloorplanConfig | None = None,
) -> Building:
    """One building from the label files of one lab part.

    :class:`UsageError` when the files come from different labs or parts, or when they
    disagree by more than :data:`MAX_OFFSET` (the measured offset in the message) unless
    ``force_merge``."""
    if not files:
        raise UsageError("a building needs at least one label file")
    part = check_one_part(files)
    ordered = sorted(files, key=_order)
    offset = check_agreement(ordered)
    if offset > MAX_OFFSET and not force_merge:
        names = ", ".join(str(f.places) for f in ordered)
        raise UsageError(
            f"label files do not share one pose frame (poses of one room lie {offset:.2f} m "
            f"apart, more than {MAX_OFFSET} m): {names}; use {{force_merge}} to build one "
            "building anyway",
            "force_merge",
        )
    xy = [np.array([[f.pose.x, f.pose.y] for f in lf.frames], np.float64) for lf in ordered]
    rotation = dominant_orientation(xy)
    paths = [
        [
            ColdFrame(f.index, f.stamp_ns, turn(f.pose, -rotation), f.label, f.image_path)
            for f in lf.frames
        ]
        for lf in ordered
    ]
    plan = plan_from_paths(ordered[0].info.lab, paths, config)
    return Building(plan, rotation, part, tuple(ordered), offset)
