"""MCAP files of other tools with Foxglove schemas (:mod:`streamplace.bags.foxglove`),
written here with the real mcap writer on topic names of their own, in protobuf and in JSON
encoding: what is one, its topics, its messages converted and in log-time order, lazily, and
every error as one line naming the file (and the topic and message), each beside a control
that reads."""

from __future__ import annotations

import base64
import inspect
import json
import math
import os
import tracemalloc
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.Odometry_pb2 import Odometry
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer
from mcap_protobuf.schema import register_schema
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from streamplace.bags.foxglove import foxglove_messages, foxglove_topics, is_foxglove_mcap
from streamplace.bags.messages import (
    IMAGE,
    ODOM,
    POSE,
    BagMessage,
    CompressedPicture,
    PoseReading,
    RawPicture,
    TopicInfo,
)
from streamplace.errors import RecordingError, StreamplaceWarning, TruncatedLogError
from streamplace.logs.topics import yaw_to_quaternion

# --------------------------------------------------------------------------- recordings

JPEG_T = "/front_cam/jpeg"
RAW_T = "/rear_cam/raw"
POSE_T = "/slam/pose_in_map"
ODOM_T = "/base/odometry"
LOG_T = "/diagnostics/log"

SCHEMAS = {
    JPEG_T: "foxglove.CompressedImage",
    RAW_T: "foxglove.RawImage",
    POSE_T: "foxglove.PoseInFrame",
    ODOM_T: "foxglove.Odometry",
    LOG_T: "foxglove.Log",
}
CLASSES: dict[str, Any] = {
    "foxglove.CompressedImage": CompressedImage,
    "foxglove.RawImage": RawImage,
    "foxglove.PoseInFrame": PoseInFrame,
    "foxglove.Odometry": Odometry,
    "foxglove.Log": Log,
}

T0 = 1_700_000_000_000_000_000
MS = 1_000_000

#: One message: topic, log time, and what it holds (a neutral value, a log line, or the
#: payload itself as bytes).
Entry = tuple[str, int, Any]


def jpeg(k: int) -> bytes:
    return b"\xff\xd8\xff\xe0" + bytes([k]) * 50 + bytes(range(256)) + b"\xff\xd9"


def drive() -> list[Entry]:
    """Three camera frames of each kind, their map poses, odometry at twice the rate and a
    log line, in log-time order (no two at one time)."""
    out: list[Entry] = []
    for k in range(3):
        t = T0 + k * 100 * MS
        stamp = None if k == 1 else t - 3 * MS  # the second image has no timestamp
        out.append((JPEG_T, t, CompressedPicture(stamp, jpeg(k), "jpeg")))
        out.append((POSE_T, t + 1 * MS, PoseReading(t, 1.5 + k, -2.25 * k, 0.3 * k - 2.0, "map")))
        raw = bytes(range(k, k + 32))  # 4x2 rgb8 rows padded to 16 bytes
        out.append((RAW_T, t + 2 * MS, RawPicture(t + 2 * MS, 4, 2, "rgb8", 16, False, raw)))
        for j in range(2):
            tj = t + 3 * MS + j * 50 * MS
            out.append((ODOM_T, tj, PoseReading(tj, 0.1 * k, 0.01 * j, 3.0 - k, "odom")))
    out.append((LOG_T, T0 + 7 * MS, "camera started"))
    return sorted(out, key=lambda e: e[1])


def encode(schema: str, value: Any, encoding: str) -> bytes:
    """A message as a recorder of ``encoding`` writes it."""
    if isinstance(value, bytes):
        return value
    if encoding == "protobuf":
        return _protobuf(schema, value)
    return json.dumps(_json(schema, value)).encode()


def _protobuf(schema: str, value: Any) -> bytes:
    msg = CLASSES[schema]()
    if isinstance(value, str):
        msg.message = value
        return bytes(msg.SerializeToString())
    if value.stamp_ns is not None:
        msg.timestamp.FromNanoseconds(value.stamp_ns)
    if isinstance(value, CompressedPicture):
        msg.frame_id, msg.data, msg.format = "cam", value.data, value.format
    elif isinstance(value, RawPicture):
        msg.frame_id = "cam"
        msg.width, msg.height, msg.encoding = value.width, value.height, value.encoding
        msg.step, msg.data = value.step, value.data
    else:
        msg.frame_id = value.frame_id
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = value.x, value.y, 0.5
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = yaw_to_quaternion(value.yaw)
    return bytes(msg.SerializeToString())


def _json(schema: str, value: Any) -> dict[str, Any]:
    if isinstance(value, str):
        return {"level": 2, "message": value, "name": "cam", "file": "", "line": 0}
    doc: dict[str, Any] = {}
    if value.stamp_ns is not None:
        doc["timestamp"] = {"sec": value.stamp_ns // 10**9, "nsec": value.stamp_ns % 10**9}
    if isinstance(value, CompressedPicture):
        doc |= {"frame_id": "cam", "data": b64(value.data), "format": value.format}
    elif isinstance(value, RawPicture):
        doc |= {"frame_id": "cam", "width": value.width, "height": value.height}
        doc |= {"encoding": value.encoding, "step": value.step, "data": b64(value.data)}
    else:
        qx, qy, qz, qw = yaw_to_quaternion(value.yaw)
        doc["frame_id"] = value.frame_id
        doc["pose"] = {
            "position": {"x": value.x, "y": value.y, "z": 0.5},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
        }
    return doc


def b64(data: bytes) -> str:
    return base64.b64encode(data).decode()


#: Writer options of each layout of file: what each leaves out of the summary.
LAYOUTS: dict[str, dict[str, Any]] = {
    "indexed": {},
    # no summary section at all (summary_start 0), as a streaming recorder may write
    "no summary": {
        "repeat_channels": False,
        "repeat_schemas": False,
        "use_statistics": False,
        "use_summary_offsets": False,
        "index_types": IndexType.NONE,
    },
    "no statistics": {"use_statistics": False},
    "no message index": {"index_types": IndexType.CHUNK | IndexType.METADATA},
    "unchunked": {"use_chunking": False},
}


def write_mcap(
    path: Path,
    entries: Sequence[Entry],
    *,
    encoding: str = "protobuf",
    layout: str = "indexed",
    profile: str = "",
    library: str = "a recorder 1.0",
    compression: CompressionType = CompressionType.ZSTD,
    chunk_size: int = 1 << 20,
    message_encodings: dict[str, str] | None = None,
    schemas: dict[str, str] | None = None,
    metadata: dict[str, dict[str, str]] | None = None,
) -> Path:
    """An MCAP of ``entries``, written in the order given, one channel a topic.
    ``message_encodings``/``schemas``: a topic's channel declared otherwise."""
    names = {**SCHEMAS, **(schemas or {})}
    with path.open("wb") as f:
        writer = Writer(f, compression=compression, chunk_size=chunk_size, **LAYOUTS[layout])
        writer.start(profile=profile, library=library)
        channels: dict[str, int] = {}
        for topic, t, value in entries:
            if topic not in channels:
                name = names[topic]
                if encoding == "protobuf" and name in CLASSES:
                    schema_id = register_schema(writer, CLASSES[name])
                else:
                    doc = {"title": name, "type": "object"}
                    schema_id = writer.register_schema(name, "jsonschema", json.dumps(doc).encode())
                message_encoding = (message_encodings or {}).get(topic, encoding)
                channels[topic] = writer.register_channel(topic, message_encoding, schema_id)
            writer.add_message(channels[topic], t, encode(names[topic], value, encoding), t, 0)
        for name, record in (metadata or {}).items():
            writer.add_metadata(name, record)
        writer.finish()
    return path


def expected_topics(entries: Sequence[Entry]) -> list[TopicInfo]:
    kinds = {JPEG_T: IMAGE, RAW_T: IMAGE, POSE_T: POSE, ODOM_T: ODOM, LOG_T: None}
    out = []
    for topic in sorted({e[0] for e in entries}):
        times = [t for name, t, _ in entries if name == topic]
        out.append(
            TopicInfo(topic, SCHEMAS[topic], kinds[topic], len(times), min(times), max(times))
        )
    return out


def read_all(path: Path, topics: Sequence[str], **options: Any) -> list[BagMessage]:
    return list(foxglove_messages(path, topics, **options))


def assert_converted(got: Sequence[BagMessage], entries: Sequence[Entry]) -> None:
    """``got`` holds ``entries``' values (yaw through its quaternion, to rounding)."""
    assert [(m.topic, m.log_time_ns) for m in got] == [(e[0], e[1]) for e in entries]
    for message, (_, _, value) in zip(got, entries, strict=True):
        if isinstance(value, PoseReading):
            assert isinstance(message.value, PoseReading)
            assert message.value._replace(yaw=0.0) == value._replace(yaw=0.0)
            assert message.value.yaw == pytest.approx(value.yaw, abs=1e-12)
        else:
            assert message.value == value


def one_line(exc: pytest.ExceptionInfo[BaseException], *fragments: str) -> str:
    text = str(exc.value)
    assert "\n" not in text and text.strip() == text, text
    for fragment in fragments:
        assert fragment in text, text
    return text


READ = [JPEG_T, RAW_T, POSE_T, ODOM_T]
ENCODINGS = ["protobuf", "json"]


# --------------------------------------------------------------------------- topics


@pytest.mark.parametrize("encoding", ENCODINGS)
@pytest.mark.parametrize("layout", ["indexed", "no statistics", "no message index", "unchunked"])
def test_topics_names_kinds_counts_and_times(tmp_path: Path, encoding: str, layout: str) -> None:
    """From the index when it has all of it, else by a pass over the data section (none of
    these layouts is damage: no warning)."""
    entries = drive()
    path = write_mcap(tmp_path / "drive.mcap", entries, encoding=encoding, layout=layout)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        topics = foxglove_topics(path)
    assert list(topics) == expected_topics(entries)
    assert {t.name: t.kind for t in topics} == {
        JPEG_T: IMAGE,
        RAW_T: IMAGE,
        POSE_T: POSE,
        ODOM_T: ODOM,
        LOG_T: None,
    }


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_topics_of_a_file_without_summary_are_counted_with_a_note(
    tmp_path: Path, encoding: str
) -> None:
    entries = drive()
    path = write_mcap(tmp_path / "stream.mcap", entries, encoding=encoding, layout="no summary")
    with pytest.warns(StreamplaceWarning, match="no summary section"):
        topics = foxglove_topics(path)
    assert list(topics) == expected_topics(entries)


def test_topics_times_span_chunks_written_out_of_order(tmp_path: Path) -> None:
    """First and last times come from every chunk's message index, not the first chunk's."""
    entries = drive()
    scrambled = entries[5:] + entries[:5]
    path = write_mcap(tmp_path / "late.mcap", scrambled, chunk_size=1)
    assert list(foxglove_topics(path)) == expected_topics(entries)


def test_channels_of_one_topic_and_schema_are_one_topic(tmp_path: Path) -> None:
    path = tmp_path / "two.mcap"
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start("", "a recorder")
        schema = register_schema(writer, CompressedImage)
        first = writer.register_channel(JPEG_T, "protobuf", schema)
        second = writer.register_channel(JPEG_T, "protobuf", schema)
        data = encode(SCHEMAS[JPEG_T], CompressedPicture(T0, jpeg(0), "jpeg"), "protobuf")
        writer.add_message(second, T0 + 5, data, T0 + 5)
        writer.add_message(first, T0 + 9, data, T0 + 9)
        writer.add_message(second, T0 + 1, data, T0 + 1)
        writer.finish()
    assert foxglove_topics(path) == (
        TopicInfo(JPEG_T, "foxglove.CompressedImage", IMAGE, 3, T0 + 1, T0 + 9),
    )
    assert [m.log_time_ns for m in foxglove_messages(path, [JPEG_T])] == [T0 + 1, T0 + 5, T0 + 9]


def test_a_schema_or_encoding_not_read_has_no_kind(tmp_path: Path) -> None:
    entries = [(JPEG_T, T0, b"\x00"), (RAW_T, T0 + 1, b"{}"), (POSE_T, T0 + 2, b"{}")]
    path = write_mcap(
        tmp_path / "other.mcap",
        entries,
        encoding="json",
        message_encodings={JPEG_T: "flatbuffer"},
        schemas={RAW_T: "foxglove.PosesInFrame", POSE_T: "foxglove.LocationFix"},
    )
    assert [(t.name, t.msgtype, t.kind) for t in foxglove_topics(path)] == [
        (JPEG_T, "foxglove.CompressedImage", None),
        (RAW_T, "foxglove.PosesInFrame", None),
        (POSE_T, "foxglove.LocationFix", None),
    ]


# --------------------------------------------------------------------------- messages


@pytest.mark.parametrize("encoding", ENCODINGS)
@pytest.mark.parametrize("layout", ["indexed", "no summary", "unchunked"])
def test_messages_are_converted_with_their_values(
    tmp_path: Path, encoding: str, layout: str
) -> None:
    entries = drive()
    path = write_mcap(tmp_path / "drive.mcap", entries, encoding=encoding, layout=layout)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StreamplaceWarning)  # "no summary" says so
        got = read_all(path, READ)
    assert_converted(got, [e for e in entries if e[0] in READ])
    assert got[0].value == CompressedPicture(T0 - 3 * MS, jpeg(0), "jpeg")
    assert isinstance(got[1].value, PoseReading) and got[1].value.frame_id == "map"
    assert any(isinstance(m.value, CompressedPicture) and m.value.stamp_ns is None for m in got)


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_only_the_topics_asked_for_are_read(tmp_path: Path, encoding: str) -> None:
    entries = drive()
    path = write_mcap(tmp_path / "drive.mcap", entries, encoding=encoding)
    assert_converted(read_all(path, [RAW_T]), [e for e in entries if e[0] == RAW_T])
    assert read_all(path, []) == []
    assert read_all(path, ["/no/such/topic"]) == []
    # a single topic given as a string is that topic, not its characters
    assert len(read_all(path, POSE_T)) == 3


@pytest.mark.parametrize("chunk_size", [1, 1 << 20], ids=["chunk a message", "one chunk"])
def test_messages_come_in_log_time_order_across_topics(tmp_path: Path, chunk_size: int) -> None:
    """Written scrambled (across overlapping chunks, or inside one), read in time order;
    messages of one time come in file order."""
    entries = [e for e in drive() if e[0] in READ]
    order = np.random.default_rng(7).permutation(len(entries))
    scrambled = [entries[i] for i in order]
    tie = [
        (POSE_T, T0 + 500 * MS, PoseReading(None, 9.0, 9.0, 0.0, "map")),
        (JPEG_T, T0 + 500 * MS, CompressedPicture(None, jpeg(9), "png")),
    ]
    path = write_mcap(tmp_path / "scrambled.mcap", scrambled + tie, chunk_size=chunk_size)
    got = read_all(path, READ)
    assert_converted(got, entries + tie)
    times = [m.log_time_ns for m in got]
    assert times == sorted(times)


@pytest.mark.parametrize("compression", [CompressionType.LZ4, CompressionType.NONE])
@pytest.mark.parametrize("layout", ["indexed", "no summary"])
def test_lz4_and_uncompressed_chunks_are_read(
    tmp_path: Path, compression: CompressionType, layout: str
) -> None:
    entries = drive()
    path = write_mcap(tmp_path / "c.mcap", entries, layout=layout, compression=compression)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StreamplaceWarning)
        assert_converted(read_all(path, READ), [e for e in entries if e[0] in READ])
        assert list(foxglove_topics(path)) == expected_topics(entries)


def test_json_fields_left_out_take_protobufs_defaults(tmp_path: Path) -> None:
    entries = [(POSE_T, T0, b"{}"), (JPEG_T, T0 + 1, b'{"timestamp": {"sec": 0, "nsec": 0}}')]
    path = write_mcap(tmp_path / "sparse.mcap", entries, encoding="json")
    assert [m.value for m in read_all(path, READ)] == [
        PoseReading(None, 0.0, 0.0, 0.0, ""),
        CompressedPicture(None, b"", ""),  # a zero time is none
    ]


def test_messages_is_a_lazy_generator(tmp_path: Path) -> None:
    """Nothing is opened before the first message is asked for; then one at a time."""
    missing = foxglove_messages(tmp_path / "missing.mcap", READ)
    assert inspect.isgenerator(missing)
    with pytest.raises(RecordingError) as exc:
        next(missing)
    one_line(exc, "missing.mcap", "no such log file")
    path = write_mcap(tmp_path / "drive.mcap", drive())
    messages = foxglove_messages(path, READ)
    assert next(messages).topic == JPEG_T
    assert next(messages).topic == POSE_T
    assert inspect.isgenerator(messages)
    messages.close()  # the file is closed with it


@pytest.mark.parametrize("layout", ["indexed", "no summary"])
def test_memory_stays_flat_in_the_files_size(tmp_path: Path, layout: str) -> None:
    """80 images of 256 KiB (20 MiB, in chunks of about 512 KiB): reading them all holds
    a few chunks at most."""
    rng = np.random.default_rng(3)
    entries: list[Entry] = [
        (JPEG_T, T0 + k * MS, CompressedPicture(T0, rng.bytes(256 * 1024), "jpeg"))
        for k in range(80)
    ]
    path = write_mcap(tmp_path / "big.mcap", entries, layout=layout, chunk_size=512 * 1024)
    assert path.stat().st_size > 20 * 1024 * 1024
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StreamplaceWarning)
        tracemalloc.start()
        try:
            n = sum(1 for _ in foxglove_messages(path, [JPEG_T]))
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    assert n == 80
    assert peak < 6 * 1024 * 1024, peak


# --------------------------------------------------------------------------- what is one


def rosbags_mcap(folder: Path) -> Path:
    """A ROS 2 MCAP recording (profile ros2, CDR messages), as rosbags writes it."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    types = ts.types
    stamp = types["builtin_interfaces/msg/Time"](sec=T0 // 10**9, nanosec=0)
    header = types["std_msgs/msg/Header"](stamp=stamp, frame_id="cam")
    data = np.frombuffer(jpeg(0), np.uint8)
    msg = types["sensor_msgs/msg/CompressedImage"](header=header, format="jpeg", data=data)
    with Writer2(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection(JPEG_T, msg.__msgtype__, typestore=ts)
        writer.write(connection, T0, ts.serialize_cdr(msg, msg.__msgtype__))
    return next(folder.glob("*.mcap"))


@pytest.mark.parametrize("encoding", ENCODINGS)
@pytest.mark.parametrize("layout", ["indexed", "no summary"])
def test_a_foxglove_mcap_is_one(tmp_path: Path, encoding: str, layout: str) -> None:
    path = write_mcap(tmp_path / "drive.mcap", drive(), encoding=encoding, layout=layout)
    assert is_foxglove_mcap(path)
    raw_only = write_mcap(tmp_path / "raw.mcap", [e for e in drive() if e[0] == RAW_T])
    assert is_foxglove_mcap(raw_only)


def test_a_truncated_foxglove_mcap_is_one_and_reading_it_says_so(tmp_path: Path) -> None:
    path = write_mcap(tmp_path / "drive.mcap", drive(), chunk_size=1)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    assert is_foxglove_mcap(cut)
    with pytest.raises(TruncatedLogError) as exc:
        foxglove_topics(cut)
    one_line(exc, str(cut), "truncated MCAP file")


def test_a_ros2_mcap_is_not_one(tmp_path: Path) -> None:
    """rosbags' own MCAP (profile ros2, CDR), and a file of Foxglove protobuf images that
    states the ros2 profile: both are read as ROS recordings elsewhere."""
    bag = rosbags_mcap(tmp_path / "rosbag")
    assert not is_foxglove_mcap(bag)
    assert not is_foxglove_mcap(bag.parent)  # the rosbag2 folder
    stated = write_mcap(tmp_path / "ros2.mcap", drive(), profile="ros2")
    assert not is_foxglove_mcap(stated)
    control = write_mcap(tmp_path / "control.mcap", drive())
    assert is_foxglove_mcap(control)


def test_a_ros2_mcap_read_here_says_what_it_is(tmp_path: Path) -> None:
    bag = rosbags_mcap(tmp_path / "rosbag")
    with pytest.warns(StreamplaceWarning, match="no CRC"):  # rosbags writes none
        topics = foxglove_topics(bag)
    assert topics[0][:3] == (JPEG_T, "sensor_msgs/msg/CompressedImage", None)
    with pytest.warns(StreamplaceWarning, match="no CRC"), pytest.raises(RecordingError) as exc:
        read_all(bag, [JPEG_T])
    one_line(exc, str(bag), JPEG_T, "message 0", "'cdr'", "ROS")


def test_streamplaces_own_logs_are_not_one(tmp_path: Path) -> None:
    """Its logs are Foxglove MCAP too, read with their topic contract elsewhere: told by the
    library the header names, a streamplace schema, or a streamplace metadata record, also
    when the file is truncated or has no summary."""
    own = write_mcap(tmp_path / "own.mcap", drive(), library="streamplace 0.1.0")
    assert not is_foxglove_mcap(own)
    cut = tmp_path / "own-cut.mcap"
    cut.write_bytes(own.read_bytes()[:-100])
    assert not is_foxglove_mcap(cut)
    labelled = [("/place/label", T0 - 1, b"{}"), *drive()]  # its channels come first
    label_schema = {"/place/label": "streamplace.PlaceLabel"}
    for layout in ("indexed", "no summary"):
        path = write_mcap(
            tmp_path / f"labelled-{layout}.mcap", labelled, layout=layout, schemas=label_schema
        )
        assert not is_foxglove_mcap(path), layout
    recorded = write_mcap(
        tmp_path / "meta.mcap", drive(), metadata={"streamplace.log": {"frames": "3"}}
    )
    assert not is_foxglove_mcap(recorded)
    control = write_mcap(tmp_path / "other.mcap", drive(), metadata={"robot": {"name": "r2"}})
    assert is_foxglove_mcap(control)


def test_files_without_foxglove_images_are_not_one(tmp_path: Path) -> None:
    poses = write_mcap(tmp_path / "poses.mcap", [e for e in drive() if e[0] == POSE_T])
    flat = write_mcap(
        tmp_path / "flat.mcap",
        [(JPEG_T, T0, b"\x00")],
        message_encodings={JPEG_T: "flatbuffer"},
    )
    (tmp_path / "text.mcap").write_text("not an mcap file at all\n")
    (tmp_path / "empty.mcap").write_bytes(b"")
    (tmp_path / "magic.mcap").write_bytes(b"\x89MCAP0\r\n")
    (tmp_path / "folder.mcap").mkdir()
    for path in [poses, flat, *(tmp_path / n for n in ("text", "empty", "magic", "folder"))]:
        assert not is_foxglove_mcap(path.with_suffix(".mcap")), path
    assert not is_foxglove_mcap(tmp_path / "missing.mcap")
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "pipe.mcap")
        assert not is_foxglove_mcap(tmp_path / "pipe.mcap")  # and does not block


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize("layout", ["indexed", "no summary"])
def test_a_protobuf_message_that_does_not_decode(tmp_path: Path, layout: str) -> None:
    entries = drive()
    at = [i for i, e in enumerate(entries) if e[0] == JPEG_T][1]
    bad = [*entries]
    bad[at] = (JPEG_T, entries[at][1], b"\x12\x05ab")  # data claims 5 bytes, holds 2
    path = write_mcap(tmp_path / "bad.mcap", bad, layout=layout)
    messages = foxglove_messages(path, READ)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StreamplaceWarning)
        assert next(messages).topic == JPEG_T  # message 0 reads
        with pytest.raises(RecordingError) as exc:
            list(messages)
    one_line(exc, str(path), JPEG_T, "message 1", "does not decode", "foxglove.CompressedImage")
    control = write_mcap(tmp_path / "good.mcap", entries, layout=layout)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StreamplaceWarning)
        assert len(read_all(control, READ)) == 15


@pytest.mark.parametrize(
    ("topic", "payload", "why"),
    [
        (JPEG_T, b'{"data": "AAAA', "JSONDecodeError"),
        (JPEG_T, b'{"data": "not base64!"}', "Error"),
        (JPEG_T, b'{"data": [255, 216]}', "data is not a base64 string"),
        (RAW_T, b'{"width": "4"}', "width is not an integer"),
        (RAW_T, b'{"height": -2}', "height is not an integer >= 0"),
        (POSE_T, b"[1, 2]", "not a JSON object"),
        (POSE_T, b'{"pose": {"position": {"x": "1"}}}', "x is not a number"),
        (POSE_T, b'{"pose": {"position": {"x": NaN}}}', "not finite"),
        (ODOM_T, b'{"timestamp": {"sec": 1, "nsec": 2000000000}}', "nsec"),
        (ODOM_T, b'{"frame_id": 7}', "frame_id is not a string"),
        (ODOM_T, b"\xff\xfe", "JSONDecodeError"),
    ],
)
def test_a_json_message_that_does_not_decode(
    tmp_path: Path, topic: str, payload: bytes, why: str
) -> None:
    entries = [e for e in drive() if e[0] == topic]
    path = write_mcap(
        tmp_path / "bad.mcap", [entries[0], (topic, entries[1][1], payload)], encoding="json"
    )
    with pytest.raises(RecordingError) as exc:
        read_all(path, [topic])
    one_line(exc, str(path), topic, "message 1", "does not decode", SCHEMAS[topic], why)
    control = write_mcap(tmp_path / "good.mcap", entries, encoding="json")
    assert_converted(read_all(control, [topic]), entries)


def test_a_protobuf_pose_that_is_not_finite(tmp_path: Path) -> None:
    entries = [(POSE_T, T0, PoseReading(T0, math.nan, 0.0, 0.0, "map"))]
    path = write_mcap(tmp_path / "nan.mcap", entries)
    with pytest.raises(RecordingError) as exc:
        read_all(path, [POSE_T])
    one_line(exc, str(path), POSE_T, "message 0", "not finite")


def test_an_unknown_encoding_or_schema(tmp_path: Path) -> None:
    entries = drive()
    path = write_mcap(tmp_path / "fb.mcap", entries, message_encodings={RAW_T: "flatbuffer"})
    assert len(read_all(path, [JPEG_T, POSE_T])) == 6  # control: the other topics read
    with pytest.raises(RecordingError) as exc:
        read_all(path, READ)
    one_line(exc, str(path), RAW_T, "message 0", "'flatbuffer'", "protobuf, json")
    with pytest.raises(RecordingError) as exc:
        read_all(path, [LOG_T])
    one_line(exc, str(path), LOG_T, "message 0", "'foxglove.Log'", "not one streamplace reads")


def test_a_file_without_index_whose_times_run_backwards(tmp_path: Path) -> None:
    """Read in file order (no index to sort by), a message earlier than the one before it
    is refused, never yielded out of order; the same file with its index reads sorted."""
    entries = [e for e in drive() if e[0] in READ]
    swapped = [entries[1], entries[0], *entries[2:]]
    path = write_mcap(tmp_path / "swapped.mcap", swapped, layout="no summary")
    with pytest.warns(StreamplaceWarning), pytest.raises(RecordingError) as exc:
        read_all(path, READ)
    one_line(exc, str(path), JPEG_T, "message 0", "earlier than the message read before it")
    indexed = write_mcap(tmp_path / "indexed.mcap", swapped)
    assert_converted(read_all(indexed, READ), entries)
    in_order = write_mcap(tmp_path / "in-order.mcap", entries, layout="no summary")
    with pytest.warns(StreamplaceWarning):
        assert_converted(read_all(in_order, READ), entries)


def chunk_bytes_at(path: Path) -> int:
    """The offset of a byte inside the compressed data of the file's second chunk."""
    data = path.read_bytes()
    first = data.index(b"zstd") + 4
    return data.index(b"zstd", first) + 40


def test_a_corrupt_chunk(tmp_path: Path) -> None:
    entries = drive()
    path = write_mcap(tmp_path / "drive.mcap", entries, chunk_size=1)
    data = bytearray(path.read_bytes())
    data[chunk_bytes_at(path)] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError) as exc:
        read_all(bad, READ)
    one_line(exc, str(bad), "corrupt MCAP file")
    # recover: what comes before the damage, in log-time order, then a warning
    with pytest.warns(StreamplaceWarning, match="reading stopped") as caught:
        got = read_all(bad, READ, recover=True)
    assert len(caught) == 1 and "\n" not in str(caught[0].message)
    read = [e for e in entries if e[0] in READ]
    assert_converted(got, read[: len(got)])
    assert_converted(read_all(path, READ), read)  # control


def test_a_damaged_summary_is_read_around(tmp_path: Path) -> None:
    entries = drive()
    path = write_mcap(tmp_path / "drive.mcap", entries)
    data = bytearray(path.read_bytes())
    at = data.rindex(JPEG_T.encode()) + 2  # the summary's copy of the channel
    data[at] = ord("F")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.warns(StreamplaceWarning, match="does not match the footer's CRC"):
        assert list(foxglove_topics(bad)) == expected_topics(entries)
    with pytest.warns(StreamplaceWarning, match="does not match the footer's CRC"):
        assert_converted(read_all(bad, READ), [e for e in entries if e[0] in READ])


def test_a_damaged_message_index_is_read_around(tmp_path: Path) -> None:
    """The message index records (where topics' times come from) lie in the data section,
    which the summary's CRC does not cover: one that is not what the chunk index says is
    noticed, and the data section counted instead."""
    entries = drive()
    path = write_mcap(tmp_path / "drive.mcap", entries, chunk_size=1)
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    offset = next(iter(summary.chunk_indexes[3].message_index_offsets.values()))
    data = bytearray(path.read_bytes())
    data[offset] ^= 0xFF  # the record's opcode
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.warns(StreamplaceWarning, match="message index record is damaged"):
        assert list(foxglove_topics(bad)) == expected_topics(entries)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert list(foxglove_topics(path)) == expected_topics(entries)  # control


def cut_copies(path: Path, out: Path) -> Iterator[Path]:
    size = path.stat().st_size
    for fraction in (0.2, 0.4, 0.999):  # the last cut is in the summary section
        cut = out / f"cut-{fraction}.mcap"
        cut.write_bytes(path.read_bytes()[: int(size * fraction)])
        yield cut


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_a_truncated_file_is_refused_or_recovered(tmp_path: Path, encoding: str) -> None:
    """Refused by default (one line), as streamplace's own logs are; ``recover`` reads every
    complete chunk before the cut, then warns where reading stopped."""
    entries = drive()
    path = write_mcap(tmp_path / "drive.mcap", entries, encoding=encoding, chunk_size=1)
    read = [e for e in entries if e[0] in READ]
    counts = []
    for cut in cut_copies(path, tmp_path):
        with pytest.raises(TruncatedLogError) as exc:
            read_all(cut, READ)
        one_line(exc, str(cut), "truncated MCAP file")
        with pytest.raises(TruncatedLogError) as exc:
            foxglove_topics(cut)
        one_line(exc, str(cut), "truncated MCAP file")
        with pytest.warns(StreamplaceWarning, match="reading stopped") as caught:
            got = read_all(cut, READ, recover=True)
        assert len(caught) == 1
        assert_converted(got, read[: len(got)])
        with pytest.warns(StreamplaceWarning, match="reading stopped"):
            topics = foxglove_topics(cut, recover=True)
        assert sum(t.messages for t in topics if t.name in READ) == len(got)
        counts.append(len(got))
    assert 0 < counts[0] < counts[1] < counts[2] == len(read)
    assert_converted(read_all(path, READ), read)  # control
