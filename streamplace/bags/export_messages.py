"""The ROS messages of a drive :mod:`.export` writes: its topics, their types and frames,
and the messages in the order they are written.

- :data:`IMAGE_TOPIC`, :data:`ODOM_TOPIC`, :data:`POSE_TOPIC`, their types and the frames
  the messages name (:mod:`.export`'s docstring says what each message holds);
- ``_Messages``: each message built with the rosbags type store of ROS 1 (Noetic) or ROS 2
  (Humble) and serialized for it (ROS 1 headers count ``seq`` from 0 per topic);
- ``_write_drive``: every message of a drive through a writer function, in time order,
  at one time odometry first, then the frame's pose, then its image; each frame's JPEG is
  checked as ``pack`` checks it before it is written (a
  :class:`~streamplace.errors.DatasetError` line otherwise); ``_topics``: the topics in the
  order their connections are added.

Nothing here opens an output: the writer function given is the only thing written to.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from streamplace.cold import ColdFrame, OdomSample, Pose
from streamplace.jpeg import check_frame_size, check_jpeg
from streamplace.logs.topics import yaw_to_quaternion

#: The topics of an exported drive, as a robot with a camera, wheels and AMCL records them.
IMAGE_TOPIC = "/camera/image_raw/compressed"
ODOM_TOPIC = "/odom"
POSE_TOPIC = "/amcl_pose"
IMAGE_TYPE = "sensor_msgs/msg/CompressedImage"
ODOM_TYPE = "nav_msgs/msg/Odometry"
POSE_TYPE = "geometry_msgs/msg/PoseWithCovarianceStamped"
#: The frames the messages name.
MAP_FRAME, ODOM_FRAME, BASE_FRAME, CAMERA_FRAME = "map", "odom", "base_link", "camera"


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
    """Every message of the drive, in time order (:mod:`.export`'s docstring)."""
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
