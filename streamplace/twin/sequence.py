"""Write a rendered sequence in the COLD layout (Ullah et al. 2007).

The output is what :func:`streamplace.cold.open_sequence` reads, with no special case::

    <root>/<lab>/seq<N>_<cond><K>/std_cam/t<sec>.<usec>_x<x>_y<y>_a<yaw>.jpeg
    <root>/<lab>/seq<N>_<cond><K>/localization/places.lst
    <root>/<lab>/seq<N>_<cond><K>/odom_scans/odom.tdf
    <root>/<lab>/seq<N>_<cond><K>/twin.json        how it was made (marks a twin sequence)

Everything is written into a hidden sibling folder first and renamed into place at the
end, so an interrupted render never looks like a complete sequence.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from streamplace.atomic import atomic_folder
from streamplace.cold import (
    SEQUENCE_RE,
    TWIN_MARKER,
    ColdFrame,
    Pose,
    format_image_name,
    format_odom_line,
    format_places_line,
)
from streamplace.errors import UsageError
from streamplace.twin.routes.motion import Tour
from streamplace.twin.routes.redrive import RedrivenRun

#: Renders the camera image at a pose, turning at ``yaw_rate`` rad/s, as JPEG bytes.
FrameRenderer = Callable[[Pose, float], bytes]

#: Frames further apart than this are a pause in the recording: no turning across it.
_GAP_S = 1.0


class TwinFrame(NamedTuple):
    """One frame to render and record."""

    name: str  #: image file name in std_cam (COLD form)
    stamp_ns: int  #: capture time, ns
    pose: Pose  #: true pose, map frame
    yaw_rate: float  #: rad/s at capture, for motion blur
    label: str  #: ground-truth room label
    odom: Pose  #: wheel odometry at capture, odometry frame


def _frames_along(
    stamps_ns: npt.NDArray[np.int64],
    poses: npt.NDArray[np.float64],
    rates: npt.NDArray[np.float64],
    labels: Sequence[str],
    odometry: npt.NDArray[np.float64],
) -> list[TwinFrame]:
    """Frames at new times and poses, named with :func:`streamplace.cold.format_image_name`."""
    out = []
    for k in range(len(stamps_ns)):
        pose = Pose(*(float(v) for v in poses[k]))
        stamp = int(stamps_ns[k])
        out.append(
            TwinFrame(
                name=format_image_name(stamp, pose),
                stamp_ns=stamp,
                pose=pose,
                yaw_rate=float(rates[k]),
                label=labels[k],
                odom=Pose(*(float(v) for v in odometry[k])),
            )
        )
    return out


def frames_from_tour(tour: Tour, odometry: npt.NDArray[np.float64]) -> list[TwinFrame]:
    """Frames of a planned tour, named with :func:`streamplace.cold.format_image_name`."""
    if len(odometry) != len(tour.stamps_ns):
        raise ValueError("odometry must have one pose per tour frame")
    return _frames_along(tour.stamps_ns, tour.poses, tour.yaw_rates, tour.labels, odometry)


def frames_from_cold(
    frames: Sequence[ColdFrame], odometry: npt.NDArray[np.float64]
) -> list[TwinFrame]:
    """Frames of a real label file, keeping every image name and label exactly."""
    if len(odometry) != len(frames):
        raise ValueError("odometry must have one pose per frame")
    rates = yaw_rates(
        np.array([f.stamp_ns for f in frames], dtype=np.int64),
        np.array([f.pose.yaw for f in frames], dtype=np.float64),
    )
    return [
        TwinFrame(
            name=f.image_name,
            stamp_ns=f.stamp_ns,
            pose=f.pose,
            yaw_rate=float(rates[k]),
            label=f.label.text,
            odom=Pose(*(float(v) for v in odometry[k])),
        )
        for k, f in enumerate(frames)
    ]


def frames_from_drive(
    frames: Sequence[ColdFrame], drive: RedrivenRun, odometry: npt.NDArray[np.float64]
) -> list[TwinFrame]:
    """Frames of another run along a real label file: each recorded frame's label, at the
    run's own time and pose (so a name of its own)."""
    if not len(frames) == len(drive.stamps_ns) == len(odometry):
        raise ValueError("the drive and the odometry must have one pose per frame")
    rates = yaw_rates(drive.stamps_ns, drive.poses[:, 2])
    labels = [f.label.text for f in frames]
    return _frames_along(drive.stamps_ns, drive.poses, rates, labels, odometry)


def yaw_rates(
    stamps_ns: npt.NDArray[np.int64], yaws: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Turning rate at each frame (rad/s): the mean of the wrapped yaw change over the
    neighbouring intervals, ignoring intervals longer than a second (pauses)."""
    n = len(stamps_ns)
    out = np.zeros(n)
    if n < 2:
        return out
    dt = np.diff(stamps_ns).astype(np.float64) / 1e9
    dyaw = np.angle(np.exp(1j * np.diff(yaws)))
    ok = (dt > 0) & (dt <= _GAP_S)
    rate = np.where(ok, dyaw / np.where(ok, dt, 1.0), 0.0)
    weight = ok.astype(np.float64)
    total = np.zeros(n)
    count = np.zeros(n)
    total[:-1] += rate
    total[1:] += rate
    count[:-1] += weight
    count[1:] += weight
    np.divide(total, count, out=out, where=count > 0)
    return out


def subset(
    frames: Sequence[TwinFrame],
    *,
    start: int = 0,
    end: int | None = None,
    every: int = 1,
    max_frames: int | None = None,
) -> list[TwinFrame]:
    """Frames ``start:end:every`` (frame indices from 0, ``end`` excluded), at most
    ``max_frames`` of them: a short clip of a sequence. Indices count from the start only;
    a negative one is refused (a slice would count it from the end)."""
    for name, value in (("start", start), ("end", end)):
        if value is not None and value < 0:
            raise UsageError(f"{{{name}}} must be a frame index >= 0, got {value}", name)
    if every < 1:
        raise UsageError(f"{{every}} must be at least 1, got {every}", "every")
    if max_frames is not None and max_frames < 1:
        raise UsageError(f"{{max_frames}} must be at least 1, got {max_frames}", "max_frames")
    chosen = list(frames[start:end:every])
    if max_frames is not None:
        chosen = chosen[:max_frames]
    if not chosen:
        raise UsageError(
            f"the frame range start={start} end={end} every={every} selects none of "
            f"{len(frames)} frames"
        )
    return chosen


def write_sequence(
    root: Path | str,
    lab: str,
    name: str,
    frames: Iterable[TwinFrame],
    render: FrameRenderer,
    *,
    force: bool = False,
    on_frame: Callable[[int], None] | None = None,
    meta: Mapping[str, object] | None = None,
) -> Path:
    """Render ``frames`` and write them as ``<root>/<lab>/<name>`` in the COLD layout.

    ``name`` must be ``seq<N>_<cond><K>``. An existing sequence folder is a
    :class:`UsageError` unless ``force``, which replaces it. ``on_frame(k)`` is called after
    each image (for a progress bar). ``meta`` (JSON values) goes into ``twin.json`` with the
    frame count. Returns the sequence folder.
    """
    if not SEQUENCE_RE.match(name):
        raise UsageError(f"{name}: sequence name must be seq<N>_<cloudy|night|sunny><K>")
    if not lab or "/" in lab or lab.startswith("."):
        raise UsageError(f"{lab!r}: lab name must be a plain folder name")
    target = Path(root) / lab / name
    if target.exists() and not force:
        raise UsageError(f"{target}: sequence folder exists (use {{force}} to replace it)", "force")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(
            f"{target.parent}: cannot make the output folder: {exc.strerror}"
        ) from None
    # streamplace.atomic: a pid-named temporary folder (stale ones removed), the usual
    # permissions, no replacing a folder that appeared meanwhile unless force
    with atomic_folder(target, force=force) as work:
        count = _write_into(work, frames, render, on_frame)
        doc = {"generator": "streamplace.twin", "lab": lab, "sequence": name, "frames": count}
        doc.update(meta or {})
        (work / TWIN_MARKER).write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n", "utf-8")
    return target


def _write_into(
    folder: Path,
    frames: Iterable[TwinFrame],
    render: FrameRenderer,
    on_frame: Callable[[int], None] | None,
) -> int:
    images = folder / "std_cam"
    images.mkdir()
    (folder / "localization").mkdir()
    (folder / "odom_scans").mkdir()
    places: list[str] = []
    odom: list[str] = []
    seen: set[str] = set()
    last_ns = -1
    for k, frame in enumerate(frames):
        if frame.name in seen:
            raise ValueError(f"frame {k}: image name {frame.name} occurs twice")
        if frame.stamp_ns < last_ns:
            raise ValueError(f"frame {k}: time goes backwards")
        if not all(math.isfinite(v) for v in frame.pose):
            raise ValueError(f"frame {k}: pose is not finite")
        seen.add(frame.name)
        last_ns = frame.stamp_ns
        (images / frame.name).write_bytes(render(frame.pose, frame.yaw_rate))
        places.append(format_places_line(frame.name, frame.label) + "\n")
        odom.append(format_odom_line(frame.stamp_ns, frame.odom) + "\n")
        if on_frame is not None:
            on_frame(k)
    if not places:
        raise ValueError("no frames to write")
    with (folder / "localization" / "places.lst").open("w", encoding="utf-8", newline="\n") as f:
        f.writelines(places)
    with (folder / "odom_scans" / "odom.tdf").open("w", encoding="utf-8", newline="\n") as f:
        f.writelines(odom)
    return len(places)
