"""Robot recordings for the bag tests, written with rosbags' own writers (no ROS needed):
a drive through the rooms of :mod:`replaylab`, as a robot records it.

Topics: ``/camera/image_raw/compressed`` (``sensor_msgs/CompressedImage``, JPEG) or
``/camera/image_raw`` (``sensor_msgs/Image``, ``rgb8`` with padded rows), ``/odom``
(``nav_msgs/Odometry``, at twice the camera's rate), ``/amcl_pose``
(``geometry_msgs/PoseWithCovarianceStamped``, the map pose, once a frame) and ``/room``
(``std_msgs/String``, at each change of room)."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
from replaylab import ROOMS, ROUTE, room_jpeg
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

Kind = Literal["mcap", "sqlite3", "rosbag1"]
#: The first message's time: 2023-11-14T22:13:20Z.
T0 = 1_700_000_000_000_000_000
STEP_NS = 200_000_000  #: 5 frames a second
IMAGE = "/camera/image_raw/compressed"
RAW = "/camera/image_raw"
ODOM, POSE, ROOM = "/odom", "/amcl_pose", "/room"


def _stamp(ts: Any, t_ns: int) -> Any:
    return ts.types["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def _header(ts: Any, t_ns: int, frame: str, ros1: bool) -> Any:
    header = ts.types["std_msgs/msg/Header"]
    if ros1:
        return header(seq=0, stamp=_stamp(ts, t_ns), frame_id=frame)
    return header(stamp=_stamp(ts, t_ns), frame_id=frame)


def _pose(ts: Any, x: float, y: float, yaw: float) -> Any:
    t = ts.types
    return t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=t["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
        ),
    )


def drive_messages(
    ts: Any,
    ros1: bool,
    *,
    raw: bool = False,
    both: bool = False,
    route: list[int] = ROUTE,
    seed: int = 2,
) -> Iterator[tuple[str, str, int, Any]]:
    """(topic, type, log time, message) of one drive, in time order."""
    rng = np.random.default_rng(seed)
    t = ts.types
    last_room = None
    for i, room in enumerate(route):
        now = T0 + i * STEP_NS
        x, y, yaw = 0.1 * i, 0.05 * i, 0.01 * i
        for k in (0, 1):  # odometry at twice the camera's rate, before the frame
            at = now - k * STEP_NS // 2
            odom = t["nav_msgs/msg/Odometry"](
                header=_header(ts, at, "odom", ros1),
                child_frame_id="base_link",
                pose=t["geometry_msgs/msg/PoseWithCovariance"](
                    pose=_pose(ts, x * 0.9, y * 0.9, yaw), covariance=np.zeros(36)
                ),
                twist=t["geometry_msgs/msg/TwistWithCovariance"](
                    twist=t["geometry_msgs/msg/Twist"](
                        linear=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                        angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                    ),
                    covariance=np.zeros(36),
                ),
            )
            if i or not k:
                yield ODOM, "nav_msgs/msg/Odometry", at, odom
        if room != last_room:
            yield ROOM, "std_msgs/msg/String", now, t["std_msgs/msg/String"](data=ROOMS[room])
            last_room = room
        pose = t["geometry_msgs/msg/PoseWithCovarianceStamped"](
            header=_header(ts, now, "map", ros1),
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=_pose(ts, x, y, yaw), covariance=np.zeros(36)
            ),
        )
        yield POSE, "geometry_msgs/msg/PoseWithCovarianceStamped", now, pose
        jpeg = room_jpeg(room, i, rng)
        if raw or both:
            rgb = cv2.cvtColor(cv2.imdecode(np.frombuffer(jpeg, np.uint8), 1), cv2.COLOR_BGR2RGB)
            h, w = rgb.shape[:2]
            step = w * 3 + 8  # padded rows
            rows = np.zeros((h, step), np.uint8)
            rows[:, : w * 3] = rgb.reshape(h, w * 3)
            image = t["sensor_msgs/msg/Image"](
                header=_header(ts, now, "camera", ros1),
                height=h,
                width=w,
                encoding="rgb8",
                is_bigendian=0,
                step=step,
                data=rows.reshape(-1),
            )
            yield RAW, "sensor_msgs/msg/Image", now, image
        if not raw or both:
            image = t["sensor_msgs/msg/CompressedImage"](
                header=_header(ts, now, "camera", ros1),
                format="jpeg",
                data=np.frombuffer(jpeg, np.uint8),
            )
            yield IMAGE, "sensor_msgs/msg/CompressedImage", now, image


def write_bag(
    path: Path,
    kind: Kind = "mcap",
    *,
    raw: bool = False,
    both: bool = False,
    route: list[int] = ROUTE,
    seed: int = 2,
) -> Path:
    """A recording of one drive at ``path``: a rosbag2 folder (``mcap``, ``sqlite3``) or a
    ROS 1 ``.bag`` file. Returns the path to give streamplace."""
    if kind == "rosbag1":
        ts = get_typestore(Stores.ROS1_NOETIC)
        with Writer1(path) as writer:
            conns: dict[str, Any] = {}
            for topic, msgtype, t_ns, msg in drive_messages(
                ts, True, raw=raw, both=both, route=route, seed=seed
            ):
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
                writer.write(conns[topic], t_ns, ts.serialize_ros1(msg, msgtype))
        return path
    ts = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
    with Writer2(path, version=9, storage_plugin=plugin) as writer2:
        conns = {}
        for topic, msgtype, t_ns, msg in drive_messages(
            ts, False, raw=raw, both=both, route=route, seed=seed
        ):
            if topic not in conns:
                conns[topic] = writer2.add_connection(topic, msgtype, typestore=ts)
            writer2.write(conns[topic], t_ns, ts.serialize_cdr(msg, msgtype))
    return path


#: A message's change in :func:`rewrite_bag`: (topic, type, its number on its topic, CDR
#: bytes, the reader that deserializes them) to (type, CDR bytes) written instead.
Change = Callable[[str, str, int, bytes, Any], tuple[str, bytes]]


def rewrite_bag(source: Path, out: Path, change: Change) -> Path:
    """The rosbag2 recording ``source`` written again into the rosbag2 MCAP folder ``out``
    by rosbags' writer, each message through ``change``."""
    from streamplace.bags.recording_checks import open_recording

    ts = get_typestore(Stores.ROS2_HUMBLE)
    with open_recording([source]) as recording:
        reader = recording._reader
        with Writer2(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            conns: dict[str, Any] = {}
            counts: dict[str, int] = {}
            for connection, t_ns, raw in reader.messages():
                topic = connection.topic
                number = counts[topic] = counts.get(topic, -1) + 1
                msgtype, data = change(topic, connection.msgtype, number, raw, reader)
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
                writer.write(conns[topic], t_ns, data)
    return out
