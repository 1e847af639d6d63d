"""A COLD sequence folder (a twin render, or a real sequence) written as a robot records a
drive: a ROS recording, with the drive's room labels in a ``ROOMS.csv`` (:mod:`.rooms`), so
that the path a robot's own recording takes (``info``, ``pack --labels``, ``train``,
``replay``) can be tried end to end on a drive anyone can render.

:func:`export_sequence` reads the folder with :func:`streamplace.cold.open_sequence` and
writes, in one of :data:`FORMATS`:

- ``rosbag2``: a rosbag2 folder (``metadata.yaml`` and one ``.mcap``), what ``ros2 bag
  record`` writes by default since Iron; ``rosbag2-sqlite3``: the same with one ``.db3``
  (the default before); ``rosbag1``: one ROS 1 ``.bag`` file;
- the topics (:data:`IMAGE_TOPIC`, :data:`ODOM_TOPIC`, :data:`POSE_TOPIC`):

  - ``/camera/image_raw/compressed``, ``sensor_msgs/CompressedImage``, format ``jpeg``:
    each frame's JPEG bytes unchanged, ``frame_id`` ``camera``;
  - ``/odom``, ``nav_msgs/Odometry``: each reading of the sequence's ``odom.tdf`` (when it
    has one), at its own time, ``frame_id`` ``odom``, ``child_frame_id`` ``base_link``;
    the twist and the covariances are zero (COLD records neither);
  - ``/amcl_pose``, ``geometry_msgs/PoseWithCovarianceStamped``: each frame's map pose
    (from its image name), once a frame, ``frame_id`` ``map``, covariance zero;

- every ``header.stamp`` is the capture time, and every log time is the same time. At
  one time, odometry is written first, then the pose, then the image (and ROS 1
  connections are added in that order), and the readers keep that order: a frame's pose and
  odometry are then the ones ``pack`` joins to it (the latest at or before its time);
- ROS 1 headers count ``seq`` from 0 per topic, and every connection's ``callerid`` is
  :data:`CALLERID`; a rosbag2 folder's ``metadata.yaml`` holds, in ``custom_data``, the key
  :data:`EXPORT_KEY` (where the drive came from, as JSON). These marks tell a recording
  this module wrote, the only kind ``--force`` replaces.

The labels (:func:`rooms_path`)
-------------------------------

The frames' labels as intervals (:func:`.rooms.segments`: each frame's room holds until the
next frame, the last one's for one frame interval), in seconds from the recording's first
message: the first frame, or the first odometry reading when ``odom.tdf`` starts earlier.
``pack RECORDING --labels ROOMS`` then labels every frame as the folder does. Where:

- a rosbag2 recording is a folder: ``<out>/ROOMS.csv``, inside it (rosbag2's readers read
  only the files ``metadata.yaml`` lists), so the labels go wherever the folder goes;
- a ROS 1 recording is one file, ``<name>.bag``: ``<name>.rooms.csv`` beside it.

Outputs
-------

A ``rosbag1`` output must end in ``.bag`` (what ``pack`` and ``info`` take for a ROS 1
bag); a rosbag2 output is a folder name, not one ending in ``.bag``, ``.mcap`` or ``.db3``.
An output inside the sequence folder, or holding it, is refused; so is an output (or the
rooms file beside a ``.bag``) that is a symbolic link. An existing output is refused unless
``force``; ``force`` replaces only a recording this module wrote in the same kind
(a folder with the :data:`EXPORT_KEY` mark for rosbag2, storage either; a ``.bag`` whose
connections all carry :data:`CALLERID` for rosbag1), and beside a ``.bag`` only a file that
reads as a rooms file: anything else is refused, left as it is.

Everything is written under temporary names beside the target (``.<name>.<pid>.<random>
.partial``, :mod:`streamplace.atomic`), and renamed into place at the end, all or none: an
error or Ctrl-C leaves no output and the target as it was; with ``force`` the previous
output is moved aside first and put back if a rename fails. Every frame's JPEG is checked
as ``pack`` checks it (a complete JPEG, at least the 32x24 tiny image) before it is written,
and ``odom.tdf`` is read whole first, so a recording written always packs.

``streamplace export SEQ_DIR -o OUT --format F`` (:mod:`streamplace.cli.twin`) is this
module on the command line.

Modules
-------

This module writes: :func:`export_sequence`, the rosbag2 and ROS 1 writers, and the
renames into place. The formats, names, marks and the checks of an output are in
:mod:`.export_checks`; the topics and the messages of a drive in :mod:`.export_messages`.
A caller imports each name from its home (:data:`~.export_checks.FORMATS`,
:func:`~.export_checks.rooms_path`, :func:`~.export_checks.check_export`, the topics of
:mod:`.export_messages`, the type :data:`~.export_checks.ExportFormat`...).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from streamplace.atomic import commit, temp_name, write_error
from streamplace.bags.export_checks import (
    CALLERID,
    EXPORT_KEY,
    ExportFormat,
    _cannot_write,
    _checked_format,
    check_export,
    rooms_path,
)
from streamplace.bags.export_messages import _Messages, _topics, _write_drive
from streamplace.bags.rooms import ROOMS_FILE, format_rooms, segments
from streamplace.cold import TWIN_MARKER, ColdFrame, OdomSample, open_sequence
from streamplace.errors import DatasetError

__all__ = ["ExportReport", "export_sequence"]

#: The interval of a lone frame's room: COLD's frame spacing, seconds.
_LONE_FRAME_S = 0.204


@dataclass(frozen=True)
class ExportReport:
    """What :func:`export_sequence` wrote."""

    output: Path  #: the recording (a rosbag2 folder, or a ``.bag`` file)
    rooms: Path  #: its ``ROOMS.csv``
    format: str  #: one of :data:`FORMATS`
    frames: int  #: images (and map poses) written
    odometry: int  #: odometry readings written
    intervals: int  #: intervals in the rooms file
    start_ns: int  #: the log time of the first message (``ROOMS.csv`` counts from it)
    end_ns: int  #: the log time of the last message
    bytes: int  #: the recording's size on disk (its rooms file not counted)


# --- writing ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _Drive:
    """What a recording of one sequence holds: its frames and odometry, the ``places.lst``
    the frames came from, its rooms file's text and where it came from
    (:data:`EXPORT_KEY`'s JSON)."""

    frames: Sequence[ColdFrame]
    odometry: Sequence[OdomSample]
    places: Path
    rooms_text: str
    source: dict[str, object]


def export_sequence(
    seq_dir: Path, out: Path, fmt: ExportFormat, *, force: bool = False
) -> ExportReport:
    """Write the COLD sequence folder ``seq_dir`` as the recording ``out`` in ``fmt``, with
    its rooms file (:func:`rooms_path`); see the module docstring. Bad input is one
    :class:`DatasetError` line (the folder's, as :func:`open_sequence` and
    :meth:`ColdFrame.read_jpeg` say it), an output that must not be written one
    :class:`UsageError` line (:func:`check_export`), a failed write one
    :class:`~streamplace.errors.OutputError` line; none leaves an output."""
    kind = _checked_format(fmt)
    out = Path(out)
    seq = open_sequence(seq_dir)
    check_export(out, kind, force=force, inputs=[seq.info.path])
    frames = list(seq.frames())
    if not frames:
        raise DatasetError(f"{seq.places_path}: lists no frames")
    odometry = list(seq.odometry()) if seq.has_odometry() else []
    start_ns = min(frames[0].stamp_ns, odometry[0].stamp_ns if odometry else frames[0].stamp_ns)
    end_ns = max(frames[-1].stamp_ns, odometry[-1].stamp_ns if odometry else frames[-1].stamp_ns)
    times = [(f.stamp_ns - start_ns) / 1e9 for f in frames]
    try:
        intervals = segments(
            times,
            [f.label.text for f in frames],
            end_s=times[0] + _LONE_FRAME_S if len(frames) == 1 else None,
        )
        rooms_text = format_rooms(intervals)
    except ValueError as exc:
        raise DatasetError(f"{seq.places_path}: its labels make no rooms file: {exc}") from None
    info = seq.info
    source: dict[str, object] = {
        "generator": "streamplace.bags.export",
        "source": str(info.path),
        "dataset": "COLD twin" if (info.path / TWIN_MARKER).is_file() else "COLD",
        "lab": info.lab,
        "sequence": info.name,
        "frames": len(frames),
    }
    rooms = rooms_path(out, kind)
    write = _write_rosbag1 if kind == "rosbag1" else _write_rosbag2
    try:
        write(out, kind, _Drive(frames, odometry, seq.places_path, rooms_text, source), force)
    except OSError as exc:
        raise write_error(out, exc) from None
    return ExportReport(
        output=out,
        rooms=rooms,
        format=kind,
        frames=len(frames),
        odometry=len(odometry),
        intervals=len(intervals),
        start_ns=start_ns,
        end_ns=end_ns,
        bytes=_size(out),
    )


def _write_rosbag2(out: Path, kind: ExportFormat, drive: _Drive, force: bool) -> None:
    """The rosbag2 folder, its ``ROOMS.csv`` inside: written as ``<work>/<name>`` (rosbags
    names its storage file after the folder, so the file gets the output's name) in a
    temporary folder beside ``out``, then renamed into place."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    work = out.parent / temp_name(out)
    try:
        work.mkdir(mode=0o777)  # umask applies
    except OSError as exc:
        raise _cannot_write(out, exc) from None
    try:
        bag = work / out.name
        plugin = StoragePlugin.MCAP if kind == "rosbag2" else StoragePlugin.SQLITE3
        messages = _Messages(ros1=False)
        with Writer(bag, version=9, storage_plugin=plugin) as writer:
            writer.set_custom_data(EXPORT_KEY, json.dumps(drive.source, sort_keys=True))
            connections = {
                topic: writer.add_connection(topic, msgtype, typestore=messages.store)
                for topic, msgtype in _topics(drive.odometry)
            }

            def write(topic: str, t_ns: int, data: bytes | memoryview) -> None:
                writer.write(connections[topic], t_ns, data)

            _write_drive(write, messages, drive.frames, drive.odometry, drive.places)
        _write_text(bag / ROOMS_FILE, drive.rooms_text)
        for path in bag.iterdir():
            _fsync(path)
        _place([(bag, out)], force)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _write_rosbag1(out: Path, kind: ExportFormat, drive: _Drive, force: bool) -> None:
    """The ``.bag`` and the rooms file beside it, each under a temporary name beside its
    target, then both renamed into place."""
    from rosbags.rosbag1 import Writer

    rooms = rooms_path(out, kind)
    tmp_bag = out.parent / temp_name(out)
    tmp_rooms = rooms.parent / temp_name(rooms)
    try:
        messages = _Messages(ros1=True)
        with Writer(tmp_bag) as writer:
            connections = {
                topic: writer.add_connection(
                    topic, msgtype, typestore=messages.store, callerid=CALLERID
                )
                for topic, msgtype in _topics(drive.odometry)
            }

            def write(topic: str, t_ns: int, data: bytes | memoryview) -> None:
                writer.write(connections[topic], t_ns, data)

            _write_drive(write, messages, drive.frames, drive.odometry, drive.places)
        _fsync(tmp_bag)
        _write_text(tmp_rooms, drive.rooms_text)
        _fsync(tmp_rooms)
        _place([(tmp_bag, out), (tmp_rooms, rooms)], force)
    finally:
        tmp_bag.unlink(missing_ok=True)
        tmp_rooms.unlink(missing_ok=True)


def _write_text(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # umask applies
    with os.fdopen(fd, "wb") as stream:
        stream.write(text.encode("utf-8"))


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _place(pairs: Sequence[tuple[Path, Path]], force: bool) -> None:
    """Rename each temporary onto its target, all or none. With ``force`` an existing
    target (checked to be a previous output) is first moved aside under a temporary name,
    put back if a rename fails, removed at the end; without it, a target that appeared
    meanwhile is refused (:func:`streamplace.atomic.commit`) and the ones already placed are
    taken away again."""
    aside: list[tuple[Path, Path]] = []
    placed: list[Path] = []
    try:
        if force:
            for _, target in pairs:
                if target.exists() or target.is_symlink():
                    old = target.parent / temp_name(target)
                    os.rename(target, old)
                    aside.append((old, target))
        for tmp, target in pairs:
            commit(tmp, target, force=False)
            placed.append(target)
    except BaseException:
        for target in placed:
            _remove(target)
        for old, target in aside:
            with contextlib.suppress(OSError):
                os.rename(old, target)
        raise
    for old, _ in aside:
        _remove(old)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.iterdir() if p.is_file() and p.name != ROOMS_FILE)
    return path.stat().st_size
