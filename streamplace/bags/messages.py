"""The messages of a robot's own recording, as streamplace reads them: one small neutral
type per kind, whatever the container (ROS 1 ``.bag``, rosbag2 MCAP or sqlite3, a Foxglove
MCAP) and the encoding (CDR, ROS 1, protobuf, JSON).

A reader (:mod:`.recording` for ROS, :mod:`.foxglove` for Foxglove MCAP) lists the
recording's topics (:class:`TopicInfo`) and yields :class:`BagMessage` records in log-time
order; each message of a kind streamplace reads is converted to one of:

- :class:`CompressedPicture`: ``sensor_msgs/CompressedImage``, ``foxglove.CompressedImage``;
- :class:`RawPicture`: ``sensor_msgs/Image``, ``foxglove.RawImage``;
- :class:`PoseReading`: ``nav_msgs/Odometry``, ``geometry_msgs/PoseStamped``,
  ``PoseWithCovarianceStamped``, ``foxglove.PoseInFrame``: the planar pose (x, y and the
  yaw of the orientation quaternion);
- :class:`TextReading`: ``std_msgs/String`` (a room label topic).

Decoding a picture into the JPEG bytes the classifier reads is a separate step
(:mod:`.images`), so that listing or skipping frames costs no decode.
"""

from __future__ import annotations

from typing import NamedTuple

#: The kinds of message streamplace reads, by what they are for: camera frames, the map
#: pose (``PoseStamped``, ``PoseWithCovarianceStamped``, ``foxglove.PoseInFrame``),
#: odometry (``nav_msgs/Odometry``) and text (a room label topic).
IMAGE, POSE, ODOM, TEXT = "image", "pose", "odom", "text"


class TopicInfo(NamedTuple):
    """One topic of a recording."""

    name: str  #: the topic, e.g. ``/camera/image_raw/compressed``
    msgtype: str  #: its type as the recording names it, e.g. ``sensor_msgs/msg/CompressedImage``
    kind: str | None  #: :data:`IMAGE`, :data:`POSE`, :data:`ODOM`, :data:`TEXT`; None: not read
    messages: int  #: how many messages it holds
    first_ns: int | None  #: log time of its first message (None: none)
    last_ns: int | None  #: log time of its last message


class CompressedPicture(NamedTuple):
    """A compressed image: its bytes (JPEG or PNG, told by their first bytes, never by the
    ``format`` text, which recorders fill in loosely)."""

    stamp_ns: int | None  #: ``header.stamp`` / ``timestamp`` (None: the message has none)
    data: bytes
    format: str  #: what the message says it is (kept for messages only)


class RawPicture(NamedTuple):
    """An uncompressed image: ``height`` rows of ``step`` bytes, ``encoding`` as ROS names
    it (``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8``, ``mono16``, ``bayer_*8``)."""

    stamp_ns: int | None
    width: int
    height: int
    encoding: str
    step: int  #: bytes per row, at least ``width`` times the bytes of a pixel (rows may be padded)
    big_endian: bool  #: for ``mono16``: byte order of each pixel
    data: bytes


class PoseReading(NamedTuple):
    """A planar pose: metres and radians, in the frame the message names."""

    stamp_ns: int | None
    x: float
    y: float
    yaw: float
    frame_id: str


class TextReading(NamedTuple):
    """A text message (``std_msgs/String``): a room label, on a label topic."""

    stamp_ns: int | None
    text: str


Reading = CompressedPicture | RawPicture | PoseReading | TextReading


class BagMessage(NamedTuple):
    """One message of a recording, converted: its topic, log time and content."""

    topic: str
    log_time_ns: int
    value: Reading


#: The times a recording's frames are read by: the log time, or the header stamp.
TIMES = ("log", "header")
