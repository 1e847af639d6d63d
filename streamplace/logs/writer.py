"""Writing MCAP logs: frames of one or more sequences, zstd chunks, atomic on disk."""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import register_schema

from streamplace import __version__
from streamplace.atomic import atomic_file, check_output
from streamplace.cold import Pose
from streamplace.errors import UsageError
from streamplace.logs.topics import (
    FLOORPLAN_METADATA,
    FORMAT_VERSION,
    IMAGE_TOPIC,
    LABEL_SCHEMA,
    LABEL_TOPIC,
    LOG_METADATA,
    MAP_FRAME,
    ODOM_FRAME,
    ODOM_TOPIC,
    POSE_TOPIC,
    SCHEMAS,
    SEQUENCE_METADATA,
    FrameRecord,
    RawMessage,
    encode_image,
    encode_label,
    encode_pose,
)

# --------------------------------------------------------------------------- writing


@dataclass(frozen=True)
class SequenceMeta:
    """What a log records about each packed sequence."""

    dataset: str  #: "COLD" or "COLD twin"
    lab: str
    sequence: str  #: e.g. "seq1_cloudy1"
    condition: str
    part: str
    source: str  #: the folder it was packed from

    @property
    def key(self) -> str:
        return f"{self.lab}/{self.sequence}"

    def record(self, start_ns: int, end_ns: int, *, frames: int | None = None) -> dict[str, str]:
        """Its ``streamplace.sequence`` metadata record: these fields, the frames written
        (a log file's record states them; a log in memory's does not) and the time span."""
        doc = {
            "dataset": self.dataset,
            "lab": self.lab,
            "sequence": self.sequence,
            "condition": self.condition,
            "part": self.part,
            "source": self.source,
        }
        if frames is not None:
            doc["frames"] = str(frames)
        return {**doc, "start_ns": str(start_ns), "end_ns": str(end_ns)}


_CHUNK_SIZE = 1024 * 1024  # ~20 COLD frames: fine-grained seeking and recovery


class LogWriter:
    """Writes frames of one or more sequences into an MCAP log with zstd chunks.

    Use :func:`create_log`, which writes to a temporary file beside the target and renames
    it into place only when the log is finished: an interrupted or failed pack never
    leaves a complete-looking file at the target.
    """

    def __init__(self, stream: IO[bytes]) -> None:
        # enable_data_crcs: the DataEnd record's CRC covers the data section, the only check
        # on the metadata records (they are not in chunks); the mcap writer leaves it 0.
        self._writer = Writer(
            stream,
            chunk_size=_CHUNK_SIZE,
            compression=CompressionType.ZSTD,
            enable_data_crcs=True,
        )
        self._writer.start(profile="", library=f"streamplace {__version__}")
        self._image = self._protobuf_channel(IMAGE_TOPIC, CompressedImage)
        self._pose = self._protobuf_channel(POSE_TOPIC, PoseInFrame)
        self._frame_channels = {IMAGE_TOPIC: self._image, POSE_TOPIC: self._pose}
        label_schema = self._writer.register_schema(
            name=SCHEMAS[LABEL_TOPIC], encoding="jsonschema", data=json.dumps(LABEL_SCHEMA).encode()
        )
        self._label = self._writer.register_channel(LABEL_TOPIC, "json", label_schema)
        self._odom: int | None = None
        self._frames = 0
        self._last_ns = -1
        self._labels: dict[str, int] = {}
        self._sequences: list[tuple[SequenceMeta, int, int, int]] = []
        self._floorplans: list[tuple[str, str]] = []
        self._records: list[tuple[str, dict[str, str]]] = []

    def _protobuf_channel(self, topic: str, cls: Any) -> int:
        schema_id = register_schema(self._writer, cls)
        return int(self._writer.register_channel(topic, "protobuf", schema_id))

    @property
    def frame_count(self) -> int:
        return self._frames

    def add_sequence(
        self,
        meta: SequenceMeta,
        frames: Iterable[FrameRecord],
        odometry: Iterable[tuple[int, Pose]],
    ) -> int:
        """Write a sequence's frames with its odometry merged in; return the frames written.

        Sequences must follow each other in time: a sequence that starts before the previous
        one ended is refused (their messages would interleave on a timeline).
        """
        first = self._frames
        start_ns = end_ns = -1
        readings = iter(odometry)
        pending = next(readings, None)
        odom_seq = 0
        for rec in frames:
            if start_ns < 0:
                if rec.stamp_ns < self._last_ns:
                    previous = self._sequences[-1][0].key if self._sequences else "?"
                    raise UsageError(
                        f"{meta.source}: sequence {meta.key} starts before {previous} ends; "
                        "pack sequences that overlap in time into separate logs"
                    )
                start_ns = rec.stamp_ns
            # Odometry is merged in time order; readings before the first frame are dropped.
            while pending is not None and pending[0] <= rec.stamp_ns:
                if pending[0] >= start_ns:
                    self._write_odom(pending[0], pending[1], odom_seq)
                    odom_seq += 1
                pending = next(readings, None)
            self._write_frame(rec, meta.key)
            end_ns = rec.stamp_ns
        count = self._frames - first
        if count:
            self._sequences.append((meta, count, start_ns, end_ns))
        return count

    def add_stream(
        self, meta: SequenceMeta, items: Iterable[FrameRecord | tuple[int, Pose]]
    ) -> int:
        """Write a sequence whose frames and odometry readings ``(time, pose)`` come as one
        stream in time order (a recording read once); return the frames written. Odometry
        before the first frame is dropped, as :meth:`add_sequence` drops it; the messages
        are those of :func:`stream_messages`."""
        first = self._frames
        start_ns = end_ns = -1
        for item in _stream(items):
            if isinstance(item, FrameRecord):
                if start_ns < 0:
                    if item.stamp_ns < self._last_ns:
                        raise UsageError(
                            f"{meta.source}: sequence {meta.key} starts before the previous ends"
                        )
                    start_ns = item.stamp_ns
                self._write_frame(item, meta.key)
                end_ns = item.stamp_ns
            else:
                self._write_odom(*item)
        count = self._frames - first
        if count:
            self._sequences.append((meta, count, start_ns, end_ns))
        return count

    def add_record(self, name: str, doc: dict[str, str]) -> None:
        """A metadata record of the caller's (e.g. what a recording was imported from),
        written with the others at the end."""
        self._records.append((name, dict(doc)))

    def _write_odom(self, stamp_ns: int, pose: Pose, seq: int) -> None:
        if self._odom is None:
            self._odom = self._protobuf_channel(ODOM_TOPIC, PoseInFrame)
        self._emit(self._odom, odom_message(stamp_ns, pose, seq))

    def _write_frame(self, rec: FrameRecord, sequence: str) -> None:
        for msg in frame_messages(rec, self._frames, sequence):
            channel = self._label if msg.topic == LABEL_TOPIC else self._frame_channels[msg.topic]
            self._emit(channel, msg)
        if rec.label is not None:
            self._labels[rec.label.text] = self._labels.get(rec.label.text, 0) + 1
        self._frames += 1
        self._last_ns = rec.stamp_ns

    def _emit(self, channel: int, msg: RawMessage) -> None:
        t = msg.log_time_ns
        self._writer.add_message(channel, t, msg.data, t, msg.sequence)

    def add_floorplan(self, sequence: str, outline: str) -> None:
        """Record a sequence's floor-plan outline (JSON text), written with the metadata."""
        self._floorplans.append((sequence, outline))

    def finish(self) -> None:
        """Write the metadata, the index and the footer."""
        datasets = sorted({m.dataset for m, *_ in self._sequences})
        self._writer.add_metadata(
            LOG_METADATA,
            {
                "format": "streamplace-log",
                "format_version": str(FORMAT_VERSION),
                "dataset": ",".join(datasets),
                "label_set": json.dumps(sorted(self._labels)),
                "sequences": json.dumps([m.key for m, *_ in self._sequences]),
                "frames": str(self._frames),
            },
        )
        for meta, count, start_ns, end_ns in self._sequences:
            self._writer.add_metadata(
                SEQUENCE_METADATA, meta.record(start_ns, end_ns, frames=count)
            )
        for sequence, outline in self._floorplans:
            self._writer.add_metadata(FLOORPLAN_METADATA, {"sequence": sequence, "json": outline})
        for name, doc in self._records:
            self._writer.add_metadata(name, doc)
        self._writer.finish()  # type: ignore[no-untyped-call]


def frame_messages(rec: FrameRecord, index: int, sequence: str) -> list[RawMessage]:
    """The messages a log holds for frame ``index`` of ``sequence`` ("<lab>/<sequence>"):
    its image, its pose and, when it has one, its label, all at its time."""
    t = rec.stamp_ns
    out = [
        RawMessage(IMAGE_TOPIC, SCHEMAS[IMAGE_TOPIC], t, index, encode_image(t, rec.jpeg)),
        RawMessage(POSE_TOPIC, SCHEMAS[POSE_TOPIC], t, index, encode_pose(t, rec.pose, MAP_FRAME)),
    ]
    if rec.label is not None:
        data = encode_label(rec.label, sequence, rec.image_name)
        out.append(RawMessage(LABEL_TOPIC, SCHEMAS[LABEL_TOPIC], t, index, data))
    return out


def odom_message(stamp_ns: int, pose: Pose, seq: int) -> RawMessage:
    """The message a log holds for odometry reading ``seq`` of a sequence."""
    data = encode_pose(stamp_ns, pose, ODOM_FRAME)
    return RawMessage(ODOM_TOPIC, SCHEMAS[ODOM_TOPIC], stamp_ns, seq, data)


def stream_messages(
    meta: SequenceMeta, items: Iterable[FrameRecord | tuple[int, Pose]]
) -> Iterator[RawMessage]:
    """The messages :meth:`LogWriter.add_stream` writes for ``meta``'s sequence, in the
    order it writes them (which is the order :func:`~streamplace.logs.iter_raw` reads them
    back: log time, ties in file order), without writing them: a log in memory, for
    :func:`~streamplace.logs.decode_frames` to read."""
    frames = 0
    for item in _stream(items):
        if isinstance(item, FrameRecord):
            yield from frame_messages(item, frames, meta.key)
            frames += 1
        else:
            yield odom_message(*item)


def stream_metadata(meta: SequenceMeta) -> list[tuple[str, dict[str, str]]]:
    """The metadata records :func:`~streamplace.logs.decode_frames` reads, of the log
    :func:`stream_messages` gives: ``meta``'s sequence record, its time span open at both
    ends (the file's states its first and last frame times, and no frame or odometry
    reading of the stream lies outside them, so either span reads the same frames: an
    unlabelled frame is of the sequence, no reading is of an earlier one)."""
    return [(SEQUENCE_METADATA, meta.record(-(2**63), 2**63 - 1))]


def _stream(
    items: Iterable[FrameRecord | tuple[int, Pose]],
) -> Iterator[FrameRecord | tuple[int, Pose, int]]:
    """The frames and odometry readings of one sequence as a log holds them: odometry
    before the first frame dropped (those at its time kept), each reading numbered."""
    started = False
    start_ns = odom_seq = 0
    early: list[tuple[int, Pose]] = []  # readings before the first frame arrives
    for item in items:
        if isinstance(item, FrameRecord):
            if not started:
                started = True
                for t, pose in early:
                    if t >= item.stamp_ns:
                        yield t, pose, odom_seq
                        odom_seq += 1
                start_ns = item.stamp_ns
            yield item
        elif not started:
            early.append(item)
        elif item[0] >= start_ns:
            yield item[0], item[1], odom_seq
            odom_seq += 1


@contextmanager
def create_log(
    path: Path, *, force: bool = False, inputs: Iterable[Path] = ()
) -> Iterator[LogWriter]:
    """Open a :class:`LogWriter` whose file appears at ``path`` only once it is complete.

    An existing ``path`` is refused unless ``force``, and so is one that resolves to one of
    ``inputs``; without ``force``, a file that appears at ``path`` while the log is written
    (another run) is not replaced. On any exception (including KeyboardInterrupt and a
    terminating signal) the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    check_output(path, force=force, inputs=inputs)
    with atomic_file(path, force=force) as stream:
        writer = LogWriter(stream)
        yield writer
        writer.finish()
