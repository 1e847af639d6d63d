"""The log format: topics, schemas, metadata names, and each message's encoding.

Topic contract (input logs), one message of each per frame, all at ``log_time`` = capture time:

=================  ==============================  ==========================================
topic              schema                          content
=================  ==============================  ==========================================
``/camera/image``  ``foxglove.CompressedImage``    the original JPEG bytes, frame ``std_cam``
``/robot/pose``    ``foxglove.PoseInFrame``        localization pose, frame ``map``
``/place/label``   ``streamplace.PlaceLabel``      JSON: ground-truth room and the image name
``/robot/odom``    ``foxglove.PoseInFrame``        wheel odometry at its own times, frame ``odom``
=================  ==============================  ==========================================

The three per-frame messages share the MCAP message ``sequence`` field: the frame's index in
the log, which is how :func:`iter_frames` joins them (nothing makes capture times unique,
so time alone is not a key). Metadata records: ``streamplace.log`` once,
``streamplace.sequence`` per packed sequence. A replay's results log holds
``streamplace.results`` and no ``streamplace.log`` (:func:`is_results_log`, the test that
replay, train and evaluate share).

Reading follows the mcap library's split: :func:`iter_raw` yields raw messages lazily,
:func:`decode_frames` turns them into :class:`LogFrame` records.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame

from streamplace.cold import PlaceLabel, Pose

IMAGE_TOPIC = "/camera/image"
POSE_TOPIC = "/robot/pose"
ODOM_TOPIC = "/robot/odom"
LABEL_TOPIC = "/place/label"
FRAME_TOPICS = (IMAGE_TOPIC, POSE_TOPIC, LABEL_TOPIC)

CAMERA_FRAME = "std_cam"
MAP_FRAME = "map"
ODOM_FRAME = "odom"

LOG_METADATA = "streamplace.log"
#: The record that marks a replay's results log (``replay -o``), which is not a recording.
RESULTS_METADATA = "streamplace.results"
SEQUENCE_METADATA = "streamplace.sequence"
#: A twin sequence's floor-plan outline (walls and room names, map frame; keys ``sequence``
#: and ``json``), copied by ``pack`` from the sequence's ``twin.json``.
FLOORPLAN_METADATA = "streamplace.floorplan"
FORMAT_VERSION = 1

LABEL_SCHEMA_NAME = "streamplace.PlaceLabel"
LABEL_SCHEMA = {
    "title": LABEL_SCHEMA_NAME,
    "description": "Ground-truth room of a COLD frame",
    "type": "object",
    "properties": {
        "label": {"type": "string", "description": "COLD label, e.g. 2PO1-A"},
        "room": {"type": "string", "description": "label without part, e.g. 2PO1"},
        "category": {"type": "string", "description": "room category code, e.g. 2PO"},
        "part": {"type": "string", "description": "lab part A/B, empty for Ljubljana"},
        "sequence": {"type": "string", "description": "the sequence, e.g. freiburg/seq1_cloudy1"},
        "image": {"type": "string", "description": "the original COLD image name"},
    },
    "required": ["label", "room", "category", "part", "sequence", "image"],
}
#: Each topic's schema name, as the log's schema records state it.
SCHEMAS = {
    IMAGE_TOPIC: "foxglove.CompressedImage",
    POSE_TOPIC: "foxglove.PoseInFrame",
    ODOM_TOPIC: "foxglove.PoseInFrame",
    LABEL_TOPIC: LABEL_SCHEMA_NAME,
}

MCAP_MAGIC = b"\x89MCAP0\r\n"


class FrameRecord(NamedTuple):
    """What the writer needs of one frame."""

    stamp_ns: int
    jpeg: bytes
    pose: Pose
    label: PlaceLabel | None  #: None: no /place/label message (an unlabelled frame)
    image_name: str


@dataclass(frozen=True)
class LogFrame:
    """One frame read back from a log."""

    index: int  #: frame index in the log, from 0
    log_time_ns: int  #: capture time, ns since the Unix epoch
    jpeg: bytes  #: the original JPEG bytes
    pose: Pose  #: localization pose (map frame)
    label: PlaceLabel | None  #: ground truth, None when the log has none for this frame
    sequence: str  #: "<lab>/<sequence name>"
    image_name: str  #: the original COLD image name ("" when unknown)
    odom: Pose | None  #: latest wheel odometry of this sequence at or before this frame
    odom_time_ns: int | None  #: when that odometry reading was taken

    @property
    def map_pose(self) -> Pose | None:
        """The frame's own map pose: None where its pose is its odometry or (0, 0, 0), as a
        recording without map poses gives its frames (:mod:`streamplace.bags.frames`)."""
        pose = self.pose
        if tuple(pose) == (0.0, 0.0, 0.0) or (self.odom is not None and self.odom == pose):
            return None
        return pose


class RawMessage(NamedTuple):
    """A message as stored: topic, schema name, times and the undecoded payload."""

    topic: str
    schema: str
    log_time_ns: int
    sequence: int
    data: bytes


# --------------------------------------------------------------------------- conversions


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about +z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """The heading of a quaternion, assuming rotation about z (planar robot)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _stamp(msg: Any, stamp_ns: int) -> None:
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    msg.timestamp.seconds = sec
    msg.timestamp.nanos = nsec


def encode_pose(stamp_ns: int, pose: Pose, frame_id: str) -> bytes:
    msg = PoseInFrame()
    _stamp(msg, stamp_ns)
    msg.frame_id = frame_id
    msg.pose.position.x = pose.x
    msg.pose.position.y = pose.y
    msg.pose.position.z = 0.0
    qx, qy, qz, qw = yaw_to_quaternion(pose.yaw)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = qx, qy, qz, qw
    return bytes(msg.SerializeToString())


def decode_pose(data: bytes) -> Pose:
    msg = PoseInFrame()
    msg.ParseFromString(data)
    o = msg.pose.orientation
    return Pose(msg.pose.position.x, msg.pose.position.y, quaternion_to_yaw(o.x, o.y, o.z, o.w))


def encode_image(stamp_ns: int, jpeg: bytes) -> bytes:
    msg = CompressedImage()
    _stamp(msg, stamp_ns)
    msg.frame_id = CAMERA_FRAME
    msg.format = "jpeg"
    msg.data = jpeg
    return bytes(msg.SerializeToString())


def decode_image(data: bytes) -> bytes:
    msg = CompressedImage()
    msg.ParseFromString(data)
    return bytes(msg.data)


def encode_label(label: PlaceLabel, sequence: str, image_name: str) -> bytes:
    doc = {
        "label": label.text,
        "room": label.room,
        "category": label.category,
        "part": label.part,
        "sequence": sequence,
        "image": image_name,
    }
    return json.dumps(doc, separators=(",", ":")).encode()


def decode_label(data: bytes) -> tuple[PlaceLabel, str, str]:
    """(label, sequence, image name) of a ``/place/label`` payload."""
    doc = json.loads(data)
    return PlaceLabel.parse(doc["label"]), str(doc["sequence"]), str(doc.get("image", ""))


def is_results_log(metadata: list[tuple[str, dict[str, str]]]) -> bool:
    """Whether a log's metadata records are a results log's (the results record, no
    recording's record): what replay, train and evaluate refuse or skip as a recording."""
    names = {name for name, _ in metadata}
    return RESULTS_METADATA in names and LOG_METADATA not in names
