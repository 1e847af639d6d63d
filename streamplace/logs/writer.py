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
    LABEL_SCHEMA_NAME,
    LABEL_TOPIC,
    LOG_METADATA,
    MAP_FRAME,
    ODOM_FRAME,
    ODOM_TOPIC,
    POSE_TOPIC,
    SEQUENCE_METADATA,
    FrameRecord,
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
        label_schema = self._writer.register_schema(
            name=LABEL_SCHEMA_NAME, encoding="jsonschema", data=json.dumps(LABEL_SCHEMA).encode()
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
        before the first frame is dropped, as :meth:`add_sequence` drops it."""
        first = self._frames
        start_ns = end_ns = -1
        odom_seq = 0
        early: list[tuple[int, Pose]] = []  # readings before the first frame arrives
        for item in items:
            if isinstance(item, FrameRecord):
                if start_ns < 0:
                    if item.stamp_ns < self._last_ns:
                        raise UsageError(
                            f"{meta.source}: sequence {meta.key} starts before the previous ends"
                        )
                    start_ns = item.stamp_ns
                    for t, pose in early:  # those at the first frame's time are kept
                        if t >= start_ns:
                            self._write_odom(t, pose, odom_seq)
                            odom_seq += 1
                self._write_frame(item, meta.key)
                end_ns = item.stamp_ns
            elif start_ns < 0:
                early.append(item)
            elif item[0] >= start_ns:
                self._write_odom(item[0], item[1], odom_seq)
                odom_seq += 1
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
        data = encode_pose(stamp_ns, pose, ODOM_FRAME)
        self._writer.add_message(self._odom, stamp_ns, data, stamp_ns, seq)

    def _write_frame(self, rec: FrameRecord, sequence: str) -> None:
        t, i = rec.stamp_ns, self._frames
        self._writer.add_message(self._image, t, encode_image(t, rec.jpeg), t, i)
        self._writer.add_message(self._pose, t, encode_pose(t, rec.pose, MAP_FRAME), t, i)
        if rec.label is not None:
            self._writer.add_message(
                self._label, t, encode_label(rec.label, sequence, rec.image_name), t, i
            )
            self._labels[rec.label.text] = self._labels.get(rec.label.text, 0) + 1
        self._frames += 1
        self._last_ns = t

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
                SEQUENCE_METADATA,
                {
                    "dataset": meta.dataset,
                    "lab": meta.lab,
                    "sequence": meta.sequence,
                    "condition": meta.condition,
                    "part": meta.part,
                    "source": meta.source,
                    "frames": str(count),
                    "start_ns": str(start_ns),
                    "end_ns": str(end_ns),
                },
            )
        for sequence, outline in self._floorplans:
            self._writer.add_metadata(FLOORPLAN_METADATA, {"sequence": sequence, "json": outline})
        for name, doc in self._records:
            self._writer.add_metadata(name, doc)
        self._writer.finish()  # type: ignore[no-untyped-call]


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
