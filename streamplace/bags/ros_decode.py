"""The ROS message types :mod:`.recording` reads, and the conversion of one deserialized
message into a neutral reading (:mod:`.messages`), as :mod:`.foxglove_decode` is for
Foxglove MCAP.

- :data:`KINDS`: the ROS 2 type names read, by kind (ROS 1 types come back from rosbags
  under these names): ``sensor_msgs`` images, compressed or raw; ``PoseStamped`` and
  ``PoseWithCovarianceStamped`` a map pose; ``nav_msgs/Odometry`` odometry;
  ``std_msgs/String`` a room label;
- :func:`convert`: a message as a :class:`CompressedPicture`, :class:`RawPicture`,
  :class:`PoseReading` or :class:`TextReading` (None for a type not read); a pose that is
  not finite is a :class:`~streamplace.errors.RecordingError`. A header stamp of zero is a
  ``stamp_ns`` of None. Pure functions: no file is read here.
"""

from __future__ import annotations

import math
from typing import Any

from streamplace.bags.messages import (
    IMAGE,
    ODOM,
    POSE,
    TEXT,
    CompressedPicture,
    PoseReading,
    RawPicture,
    Reading,
    TextReading,
)
from streamplace.errors import RecordingError

#: The ROS message types streamplace reads, by kind.
KINDS: dict[str, str] = {
    "sensor_msgs/msg/CompressedImage": IMAGE,
    "sensor_msgs/msg/Image": IMAGE,
    "geometry_msgs/msg/PoseStamped": POSE,
    "geometry_msgs/msg/PoseWithCovarianceStamped": POSE,
    "nav_msgs/msg/Odometry": ODOM,
    "std_msgs/msg/String": TEXT,
}


def convert(msg: Any, msgtype: str) -> Reading | None:
    """A deserialized ROS message as streamplace's type (None: a type it does not read)."""
    if msgtype == "sensor_msgs/msg/CompressedImage":
        return CompressedPicture(_stamp(msg), bytes(msg.data), str(msg.format))
    if msgtype == "sensor_msgs/msg/Image":
        return RawPicture(
            _stamp(msg),
            int(msg.width),
            int(msg.height),
            str(msg.encoding),
            int(msg.step),
            bool(msg.is_bigendian),
            bytes(msg.data),
        )
    if (
        msgtype == "nav_msgs/msg/Odometry"
        or msgtype == "geometry_msgs/msg/PoseWithCovarianceStamped"
    ):
        return _pose(msg, msg.pose.pose)
    if msgtype == "geometry_msgs/msg/PoseStamped":
        return _pose(msg, msg.pose)
    if msgtype == "std_msgs/msg/String":
        return TextReading(None, str(msg.data))
    return None


def _pose(msg: Any, pose: Any) -> PoseReading:
    p, q = pose.position, pose.orientation
    x, y, qx, qy, qz, qw = float(p.x), float(p.y), float(q.x), float(q.y), float(q.z), float(q.w)
    finite = math.isfinite
    if not (finite(x) and finite(y) and finite(qx) and finite(qy) and finite(qz) and finite(qw)):
        raise RecordingError("a pose that is not finite")
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return PoseReading(_stamp(msg), x, y, yaw, str(msg.header.frame_id))


def _stamp(msg: Any) -> int | None:
    stamp = msg.header.stamp
    ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return ns if ns > 0 else None
