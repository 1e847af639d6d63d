"""MCAP logs of COLD sequences (:mod:`.topics` holds the topic contract).

- :mod:`.topics`: topics, schemas, metadata names and each message's encoding;
- :mod:`.writer`: :func:`create_log`, atomic on disk;
- :mod:`.reader`: lazy raw messages (:func:`iter_raw`), decoding as a separate step
  (:func:`decode_frames`, :func:`iter_frames`);
- :mod:`.scanner`: the hand-written scan of the data section: :func:`check_log`, the
  index's CRC, :class:`Recovery` for damaged files;
- :mod:`.pack`: COLD folders into logs; :mod:`.info`: a log's summary.
"""

from __future__ import annotations

from streamplace.logs.reader import (
    decode_frames,
    frame_count,
    frames_stated,
    iter_frames,
    iter_raw,
    label_set_stated,
    parts_of,
    read_metadata,
    sequence_spans,
    spans_of,
)
from streamplace.logs.scanner import Recovery, check_log
from streamplace.logs.topics import (
    CAMERA_FRAME,
    FLOORPLAN_METADATA,
    FORMAT_VERSION,
    FRAME_TOPICS,
    IMAGE_TOPIC,
    LABEL_SCHEMA,
    LABEL_SCHEMA_NAME,
    LABEL_TOPIC,
    LOG_METADATA,
    MAP_FRAME,
    MCAP_MAGIC,
    ODOM_FRAME,
    ODOM_TOPIC,
    POSE_TOPIC,
    RESULTS_METADATA,
    SCHEMAS,
    SEQUENCE_METADATA,
    FrameRecord,
    LogFrame,
    RawMessage,
    decode_image,
    decode_label,
    decode_pose,
    encode_image,
    encode_label,
    encode_pose,
    is_results_log,
    quaternion_to_yaw,
    yaw_to_quaternion,
)
from streamplace.logs.writer import (
    LogWriter,
    SequenceMeta,
    create_log,
    stream_messages,
    stream_metadata,
)

__all__ = [
    "CAMERA_FRAME",
    "FLOORPLAN_METADATA",
    "FORMAT_VERSION",
    "FRAME_TOPICS",
    "IMAGE_TOPIC",
    "LABEL_SCHEMA",
    "LABEL_SCHEMA_NAME",
    "LABEL_TOPIC",
    "LOG_METADATA",
    "MAP_FRAME",
    "MCAP_MAGIC",
    "ODOM_FRAME",
    "ODOM_TOPIC",
    "POSE_TOPIC",
    "RESULTS_METADATA",
    "SCHEMAS",
    "SEQUENCE_METADATA",
    "FrameRecord",
    "LogFrame",
    "LogWriter",
    "RawMessage",
    "Recovery",
    "SequenceMeta",
    "check_log",
    "create_log",
    "decode_frames",
    "decode_image",
    "decode_label",
    "decode_pose",
    "encode_image",
    "encode_label",
    "encode_pose",
    "frame_count",
    "frames_stated",
    "is_results_log",
    "iter_frames",
    "iter_raw",
    "label_set_stated",
    "parts_of",
    "quaternion_to_yaw",
    "read_metadata",
    "sequence_spans",
    "spans_of",
    "stream_messages",
    "stream_metadata",
    "yaw_to_quaternion",
]
