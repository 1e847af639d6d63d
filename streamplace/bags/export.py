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
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from streamplace.atomic import commit, refuse_link, remove_stale, temp_name, write_error
from streamplace.bags.rooms import ROOMS_FILE, format_rooms, read_rooms, segments
from streamplace.cold import TWIN_MARKER, ColdFrame, OdomSample, Pose, open_sequence
from streamplace.errors import DatasetError, UsageError
from streamplace.jpeg import check_frame_size, check_jpeg
from streamplace.logs.topics import yaw_to_quaternion

#: The recording kinds :func:`export_sequence` writes.
ExportFormat = Literal["rosbag2", "rosbag2-sqlite3", "rosbag1"]
FORMATS: tuple[ExportFormat, ...] = get_args(ExportFormat)

#: The topics of an exported drive, as a robot with a camera, wheels and AMCL records them.
IMAGE_TOPIC = "/camera/image_raw/compressed"
ODOM_TOPIC = "/odom"
POSE_TOPIC = "/amcl_pose"
IMAGE_TYPE = "sensor_msgs/msg/CompressedImage"
ODOM_TYPE = "nav_msgs/msg/Odometry"
POSE_TYPE = "geometry_msgs/msg/PoseWithCovarianceStamped"
#: The frames the messages name.
MAP_FRAME, ODOM_FRAME, BASE_FRAME, CAMERA_FRAME = "map", "odom", "base_link", "camera"

#: The ``custom_data`` key of a rosbag2 folder this module wrote (its value: JSON, where
#: the drive came from).
EXPORT_KEY = "streamplace.export"
#: The ``callerid`` of every connection of a ROS 1 bag this module wrote.
CALLERID = "/streamplace_export"
#: The ROS 1 bag's first line.
_ROSBAG1_MAGIC = b"#ROSBAG V2.0\n"

#: Name endings: a ROS 1 bag; the rooms file beside it.
BAG_SUFFIX = ".bag"
ROOMS_SUFFIX = ".rooms.csv"
#: Endings that name a file, refused for a rosbag2 folder.
_FILE_SUFFIXES = (".bag", ".mcap", ".db3")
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


def _checked_format(fmt: str) -> ExportFormat:
    for known in FORMATS:
        if fmt == known:
            return known
    raise UsageError(f"--format {fmt}: give one of {', '.join(FORMATS)}")


def rooms_path(out: Path, fmt: str) -> Path:
    """Where the rooms file of the recording ``out`` goes: ``<out>/ROOMS.csv`` in a rosbag2
    folder, ``<name>.rooms.csv`` beside a ROS 1 ``<name>.bag``."""
    out = Path(out)
    if _checked_format(fmt) == "rosbag1":
        return out.with_name(out.stem + ROOMS_SUFFIX)
    return out / ROOMS_FILE


# --- checking the output ---------------------------------------------------------------


def check_export(
    out: Path,
    fmt: str,
    *,
    force: bool = False,
    inputs: Sequence[Path] = (),
) -> None:
    """Refuse, in one :class:`UsageError` line, an output :func:`export_sequence` must not
    write (module docstring, "Outputs"): a name of the wrong kind, one inside an input
    sequence folder of ``inputs`` or holding one, a symbolic link, an existing output
    without ``force`` or, with it, one this module did not write in the same kind, a folder
    that does not exist or takes no new files. Stale
    temporaries of stopped runs beside it are removed (with a warning)."""
    kind = _checked_format(fmt)
    out = Path(out)
    _check_name(out, kind)
    for source in inputs:
        if _within(out, Path(source)):
            raise UsageError(
                f"{out}: the output would be inside the input sequence folder {source}; "
                "choose another"
            )
        if _within(Path(source), out):
            raise UsageError(f"{out}: holds the input sequence folder {source}; choose another")
    _check_recording(out, kind, force)
    rooms = rooms_path(out, kind) if kind == "rosbag1" else None
    if rooms is not None:
        _check_rooms_file(rooms, force)
    folder = out.parent
    if not folder.is_dir():
        raise UsageError(f"{out}: output folder {folder} does not exist")
    remove_stale(out)
    if rooms is not None:
        remove_stale(rooms)
    _probe(out)


def _check_name(out: Path, kind: ExportFormat) -> None:
    if kind == "rosbag1" and out.suffix != BAG_SUFFIX:
        raise UsageError(
            f"{out}: a ROS 1 recording is a .bag file; give a name ending in .bag "
            "(pack and info know a ROS 1 bag by it)"
        )
    if kind != "rosbag1" and out.suffix in _FILE_SUFFIXES:
        raise UsageError(
            f"{out}: a rosbag2 recording is a folder; give a folder name, not one ending in "
            f"{out.suffix}" + (" (or --format rosbag1)" if out.suffix == BAG_SUFFIX else "")
        )
    if out.name in ("", ".", ".."):
        raise UsageError(f"{out}: give the name of the recording to write")


def _within(path: Path, folder: Path) -> bool:
    """Whether ``path`` is ``folder`` or inside it (both resolved through links)."""
    inner, outer = _resolved(path), _resolved(folder)
    return inner == outer or outer in inner.parents


def _resolved(path: Path) -> Path:
    try:
        return path.resolve()
    except (OSError, RuntimeError):
        return Path(os.path.abspath(path))


def _check_recording(out: Path, kind: ExportFormat, force: bool) -> None:
    refuse_link(out, folder=True)
    if not out.exists():
        return
    if not force:
        raise UsageError(f"{out}: output exists; pass --force to replace it")
    if kind == "rosbag1":
        if is_exported_rosbag1(out):
            return
        what = "a ROS 1 bag streamplace exported"
    else:
        if is_exported_rosbag2(out):
            return
        what = "a rosbag2 folder streamplace exported"
    raise UsageError(
        f"{out}: not {what}; --force replaces only such an output, so it is left as it is: "
        "choose another -o"
    )


def _check_rooms_file(path: Path, force: bool) -> None:
    refuse_link(path, folder=True)
    if path.is_dir():
        raise UsageError(f"{path}: is a folder, where the rooms file goes; choose another -o")
    if not path.exists():
        return
    if not force:
        raise UsageError(f"{path}: output exists; pass --force to replace it")
    if not path.is_file():
        raise UsageError(f"{path}: is not a regular file, where the rooms file goes")
    try:
        read_rooms(path)
    except DatasetError:
        raise UsageError(
            f"{path}: not a rooms file; --force replaces only a rooms file here, so it is "
            "left as it is: choose another -o"
        ) from None


def _probe(out: Path) -> None:
    """A temporary folder made and removed beside ``out``: a folder that takes no new files
    is refused before any work."""
    probe = out.parent / temp_name(out)
    try:
        probe.mkdir()
    except OSError as exc:
        raise _cannot_write(out, exc) from None
    probe.rmdir()


def _cannot_write(out: Path, exc: OSError) -> UsageError:
    return UsageError(f"{out}: cannot write here: {exc.strerror or type(exc).__name__}")


def is_exported_rosbag2(path: Path) -> bool:
    """Whether ``path`` is a rosbag2 folder this module wrote: its ``metadata.yaml`` (a
    regular file) holds :data:`EXPORT_KEY` in ``custom_data``."""
    from ruamel.yaml import YAML

    path = Path(path)
    meta = path / "metadata.yaml"
    if path.is_symlink() or not path.is_dir() or meta.is_symlink() or not meta.is_file():
        return False
    try:
        doc = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))
        custom = doc["rosbag2_bagfile_information"]["custom_data"]
        return isinstance(custom, dict) and EXPORT_KEY in custom
    except Exception:  # unreadable, not YAML, another layout: not one of ours
        return False


def is_exported_rosbag1(path: Path) -> bool:
    """Whether ``path`` is a ROS 1 bag this module wrote: a regular file that rosbags opens,
    every connection's ``callerid`` :data:`CALLERID`."""
    from rosbags.rosbag1 import Reader

    path = Path(path)
    if path.is_symlink() or not path.is_file():
        return False
    try:
        with path.open("rb") as f:
            if f.read(len(_ROSBAG1_MAGIC)) != _ROSBAG1_MAGIC:
                return False
        with Reader(path) as reader:
            connections = list(reader.connections)
            return bool(connections) and all(
                getattr(c.ext, "callerid", None) == CALLERID for c in connections
            )
    except Exception:  # a damaged or foreign file: not one of ours
        return False


# --- the messages ----------------------------------------------------------------------


class _Messages:
    """The ROS messages of a drive, built and serialized for ROS 1 or ROS 2."""

    def __init__(self, ros1: bool) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.ros1 = ros1
        self.store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        self.types: dict[str, Any] = dict(self.store.types)
        self._seq: dict[str, int] = {}

    def serialize(self, msg: object, msgtype: str) -> bytes | memoryview:
        if self.ros1:
            return self.store.serialize_ros1(msg, msgtype)
        return self.store.serialize_cdr(msg, msgtype)

    def _header(self, topic: str, t_ns: int, frame_id: str) -> Any:
        sec, nanosec = divmod(t_ns, 1_000_000_000)
        stamp = self.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
        header = self.types["std_msgs/msg/Header"]
        if not self.ros1:
            return header(stamp=stamp, frame_id=frame_id)
        seq = self._seq[topic] = self._seq.get(topic, -1) + 1
        return header(seq=seq % 2**32, stamp=stamp, frame_id=frame_id)

    def _pose(self, pose: Pose) -> Any:
        t = self.types
        qx, qy, qz, qw = yaw_to_quaternion(pose.yaw)
        return t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=pose.x, y=pose.y, z=0.0),
            orientation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )

    def _with_covariance(self, pose: Pose) -> Any:
        return self.types["geometry_msgs/msg/PoseWithCovariance"](
            pose=self._pose(pose), covariance=np.zeros(36, np.float64)
        )

    def image(self, t_ns: int, jpeg: bytes) -> bytes | memoryview:
        msg = self.types[IMAGE_TYPE](
            header=self._header(IMAGE_TOPIC, t_ns, CAMERA_FRAME),
            format="jpeg",
            data=np.frombuffer(jpeg, np.uint8),
        )
        return self.serialize(msg, IMAGE_TYPE)

    def map_pose(self, t_ns: int, pose: Pose) -> bytes | memoryview:
        msg = self.types[POSE_TYPE](
            header=self._header(POSE_TOPIC, t_ns, MAP_FRAME), pose=self._with_covariance(pose)
        )
        return self.serialize(msg, POSE_TYPE)

    def odometry(self, t_ns: int, pose: Pose) -> bytes | memoryview:
        t = self.types
        zero = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        msg = t[ODOM_TYPE](
            header=self._header(ODOM_TOPIC, t_ns, ODOM_FRAME),
            child_frame_id=BASE_FRAME,
            pose=self._with_covariance(pose),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
                covariance=np.zeros(36, np.float64),
            ),
        )
        return self.serialize(msg, ODOM_TYPE)


#: Writes one message: (topic, log time, serialized bytes).
_Write = Callable[[str, int, bytes | memoryview], None]


def _timeline(
    frames: Sequence[ColdFrame], odometry: Sequence[OdomSample]
) -> Iterator[ColdFrame | OdomSample]:
    """Frames and odometry readings in time order, the readings at a frame's time first."""
    k = 0
    for frame in frames:
        while k < len(odometry) and odometry[k].stamp_ns <= frame.stamp_ns:
            yield odometry[k]
            k += 1
        yield frame
    yield from odometry[k:]


def _write_drive(
    write: _Write,
    messages: _Messages,
    frames: Sequence[ColdFrame],
    odometry: Sequence[OdomSample],
    places: Path,
) -> None:
    """Every message of the drive, in time order (module docstring)."""
    for item in _timeline(frames, odometry):
        if isinstance(item, OdomSample):
            write(ODOM_TOPIC, item.stamp_ns, messages.odometry(item.stamp_ns, item.pose))
            continue
        jpeg = item.read_jpeg()
        check_jpeg(jpeg, item.image_path)
        check_frame_size(jpeg, f"{item.image_path} ({places}:{item.line})")
        write(POSE_TOPIC, item.stamp_ns, messages.map_pose(item.stamp_ns, item.pose))
        write(IMAGE_TOPIC, item.stamp_ns, messages.image(item.stamp_ns, jpeg))


def _topics(odometry: Sequence[OdomSample]) -> list[tuple[str, str]]:
    """(topic, type) in the order their connections are added: at one time, the order the
    messages are written (ROS 1 readers break ties by it)."""
    topics = [(POSE_TOPIC, POSE_TYPE), (IMAGE_TOPIC, IMAGE_TYPE)]
    return ([(ODOM_TOPIC, ODOM_TYPE)] if odometry else []) + topics


# --- writing ---------------------------------------------------------------------------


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
        write(out, kind, frames, odometry, seq.places_path, rooms_text, source, force)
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


def _write_rosbag2(
    out: Path,
    kind: ExportFormat,
    frames: Sequence[ColdFrame],
    odometry: Sequence[OdomSample],
    places: Path,
    rooms_text: str,
    source: dict[str, object],
    force: bool,
) -> None:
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
            writer.set_custom_data(EXPORT_KEY, json.dumps(source, sort_keys=True))
            connections = {
                topic: writer.add_connection(topic, msgtype, typestore=messages.store)
                for topic, msgtype in _topics(odometry)
            }

            def write(topic: str, t_ns: int, data: bytes | memoryview) -> None:
                writer.write(connections[topic], t_ns, data)

            _write_drive(write, messages, frames, odometry, places)
        _write_text(bag / ROOMS_FILE, rooms_text)
        for path in bag.iterdir():
            _fsync(path)
        _place([(bag, out)], force)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _write_rosbag1(
    out: Path,
    kind: ExportFormat,
    frames: Sequence[ColdFrame],
    odometry: Sequence[OdomSample],
    places: Path,
    rooms_text: str,
    source: dict[str, object],
    force: bool,
) -> None:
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
                for topic, msgtype in _topics(odometry)
            }

            def write(topic: str, t_ns: int, data: bytes | memoryview) -> None:
                writer.write(connections[topic], t_ns, data)

            _write_drive(write, messages, frames, odometry, places)
        _fsync(tmp_bag)
        _write_text(tmp_rooms, rooms_text)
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
