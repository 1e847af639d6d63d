"""The Foxglove schemas and message encodings :mod:`.foxglove` reads, and the conversion
of one message's bytes into a neutral reading (:mod:`.messages`).

- :data:`KINDS`: the schemas read, by kind (``foxglove.CompressedImage`` and
  ``foxglove.RawImage`` images, ``foxglove.PoseInFrame`` a pose, ``foxglove.Odometry``
  odometry); :data:`ENCODINGS`: the message encodings read (``protobuf``, ``json``);
  ``_kind`` a channel's kind, None for any other schema or encoding;
- ``_converter``: the function that converts a channel's messages, chosen once per channel
  by its schema and encoding; a schema or an encoding not read here is a
  :class:`~streamplace.errors.RecordingError` naming the message given.

A converter takes the message's bytes and returns a :class:`CompressedPicture`, a
:class:`RawPicture` or a :class:`PoseReading`; a message that does not decode raises one of
``_DECODE_ERRORS`` (a protobuf error, bad JSON or base64, a field of the wrong type, a
pose that is not finite), which the reader turns into one line naming the file, the topic
and the message. ``protobuf`` is decoded with the classes of ``foxglove_schemas_protobuf``;
``json`` follows Foxglove's JSON schemas (times ``{"sec", "nsec"}``, bytes base64, an
absent field protobuf's default). A time of zero, or none, is a ``stamp_ns`` of None; a
``RawImage`` is little-endian (``big_endian`` False). Pure functions: no file is read here.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Callable, Mapping
from typing import Any

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.Odometry_pb2 import Odometry
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.message import DecodeError

from streamplace.bags.messages import (
    IMAGE,
    ODOM,
    POSE,
    CompressedPicture,
    PoseReading,
    RawPicture,
    Reading,
)
from streamplace.errors import RecordingError
from streamplace.logs.topics import quaternion_to_yaw

COMPRESSED_IMAGE = "foxglove.CompressedImage"
RAW_IMAGE = "foxglove.RawImage"
POSE_IN_FRAME = "foxglove.PoseInFrame"
ODOMETRY = "foxglove.Odometry"

#: The Foxglove schemas read here, by kind.
KINDS: dict[str, str] = {
    COMPRESSED_IMAGE: IMAGE,
    RAW_IMAGE: IMAGE,
    POSE_IN_FRAME: POSE,
    ODOMETRY: ODOM,
}

#: The message encodings read here.
ENCODINGS = ("protobuf", "json")


def _kind(schema: str, encoding: str) -> str | None:
    return KINDS.get(schema) if encoding in ENCODINGS else None


# --------------------------------------------------------------------------- conversion

_DECODE_ERRORS: tuple[type[BaseException], ...] = (
    DecodeError,
    ValueError,  # json, base64 (binascii.Error), UnicodeDecodeError, the checks below
    KeyError,
    TypeError,
    RecursionError,
    OverflowError,
)


def _converter(where: str, schema: str, encoding: str) -> Callable[[bytes], Reading]:
    """The function that converts a channel's messages; :class:`RecordingError` (``where``
    names the first message) when it has a schema or an encoding not read here."""
    if encoding not in ENCODINGS:
        hint = " (a ROS 2 message: read the file as a ROS recording)" if encoding == "cdr" else ""
        raise RecordingError(
            f"{where}: message encoding {encoding!r} is not one read here "
            f"({', '.join(ENCODINGS)}){hint}"
        )
    table = _PROTOBUF if encoding == "protobuf" else _JSON
    convert = table.get(schema)
    if convert is None:
        raise RecordingError(
            f"{where}: schema {schema or 'none'!r} is not one streamplace reads "
            f"({', '.join(KINDS)})"
        )
    return convert


def _stamp(sec: int, nsec: int) -> int | None:
    ns = sec * 1_000_000_000 + nsec
    return ns if ns > 0 else None


def _planar(
    stamp: int | None, x: float, y: float, q: tuple[float, float, float, float], frame: str
) -> PoseReading:
    if not all(math.isfinite(v) for v in (x, y, *q)):
        raise ValueError("a pose that is not finite")
    return PoseReading(stamp, x, y, quaternion_to_yaw(*q), frame)


# protobuf


def _pb_stamp(msg: Any) -> int | None:
    if not msg.HasField("timestamp"):
        return None
    return _stamp(int(msg.timestamp.seconds), int(msg.timestamp.nanos))


def _pb_compressed(data: bytes) -> Reading:
    msg = CompressedImage()
    msg.ParseFromString(data)
    return CompressedPicture(_pb_stamp(msg), bytes(msg.data), str(msg.format))


def _pb_raw(data: bytes) -> Reading:
    msg = RawImage()
    msg.ParseFromString(data)
    return RawPicture(
        _pb_stamp(msg),
        int(msg.width),
        int(msg.height),
        str(msg.encoding),
        int(msg.step),
        False,
        bytes(msg.data),
    )


def _pb_pose(cls: Any) -> Callable[[bytes], Reading]:
    def convert(data: bytes) -> Reading:
        msg = cls()
        msg.ParseFromString(data)
        p, o = msg.pose.position, msg.pose.orientation
        q = (float(o.x), float(o.y), float(o.z), float(o.w))
        return _planar(_pb_stamp(msg), float(p.x), float(p.y), q, str(msg.frame_id))

    return convert


_PROTOBUF: dict[str, Callable[[bytes], Reading]] = {
    COMPRESSED_IMAGE: _pb_compressed,
    RAW_IMAGE: _pb_raw,
    POSE_IN_FRAME: _pb_pose(PoseInFrame),
    ODOMETRY: _pb_pose(Odometry),
}

# JSON


def _json_doc(data: bytes) -> dict[str, Any]:
    doc = json.loads(data)
    if not isinstance(doc, dict):
        raise ValueError("not a JSON object")
    return doc


def _obj(doc: Mapping[str, Any], key: str) -> dict[str, Any] | None:
    value = doc.get(key)
    if value is not None and not isinstance(value, dict):
        raise ValueError(f"{key} is not an object")
    return value


def _int(doc: Mapping[str, Any], key: str) -> int:
    value = doc.get(key, 0)
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{key} is not an integer >= 0")
    return value


def _float(doc: Mapping[str, Any], key: str) -> float:
    value = doc.get(key, 0.0)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{key} is not a number")
    return float(value)


def _str(doc: Mapping[str, Any], key: str) -> str:
    value = doc.get(key, "")
    if not isinstance(value, str):
        raise ValueError(f"{key} is not a string")
    return value


def _bytes(doc: Mapping[str, Any], key: str) -> bytes:
    value = doc.get(key, "")
    if not isinstance(value, str):
        raise ValueError(f"{key} is not a base64 string")
    return base64.b64decode(value, validate=True)


def _json_stamp(doc: Mapping[str, Any]) -> int | None:
    time = _obj(doc, "timestamp")
    if time is None:
        return None
    sec, nsec = _int(time, "sec"), _int(time, "nsec")
    if nsec > 999_999_999:
        raise ValueError("timestamp.nsec is over 999999999")
    return _stamp(sec, nsec)


def _json_compressed(data: bytes) -> Reading:
    doc = _json_doc(data)
    return CompressedPicture(_json_stamp(doc), _bytes(doc, "data"), _str(doc, "format"))


def _json_raw(data: bytes) -> Reading:
    doc = _json_doc(data)
    return RawPicture(
        _json_stamp(doc),
        _int(doc, "width"),
        _int(doc, "height"),
        _str(doc, "encoding"),
        _int(doc, "step"),
        False,
        _bytes(doc, "data"),
    )


def _json_pose(data: bytes) -> Reading:
    doc = _json_doc(data)
    pose = _obj(doc, "pose") or {}
    p = _obj(pose, "position") or {}
    o = _obj(pose, "orientation") or {}
    q = (_float(o, "x"), _float(o, "y"), _float(o, "z"), _float(o, "w"))
    return _planar(_json_stamp(doc), _float(p, "x"), _float(p, "y"), q, _str(doc, "frame_id"))


_JSON: dict[str, Callable[[bytes], Reading]] = {
    COMPRESSED_IMAGE: _json_compressed,
    RAW_IMAGE: _json_raw,
    POSE_IN_FRAME: _json_pose,
    ODOMETRY: _json_pose,
}
