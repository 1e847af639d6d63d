"""Per-frame values sent to Rerun in columns of many frames (``send_columns``): the two
timelines (:func:`set_time`), the buffer of rows per entity (:class:`Columns`) and each
entity's Arrow encoding, the bar charts' built directly in Arrow (``_bar_rows``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pyarrow as pa  # type: ignore[import-untyped]  # comes with rerun-sdk
import rerun as rr
from numpy.typing import NDArray

from streamplace.viewer import paths as P  # noqa: N812


def set_time(rec: rr.RecordingStream, frame: int, log_time_ns: int) -> None:
    """Set both timelines, ``frame`` and ``capture_time`` (message time), for the next logs."""
    rec.set_time(P.FRAME_TIMELINE, sequence=frame)
    rec.set_time(P.TIME_TIMELINE, timestamp=np.datetime64(log_time_ns, "ns"))


#: Frames per column batch when writing a file (the sink's speed; the data are the same).
COLUMN_FRAMES = 64


class _ArrowBatch:
    """A component batch of ready Arrow data, for :class:`rerun.ComponentColumn`."""

    def __init__(self, array: pa.Array) -> None:
        self.array = array

    def as_arrow_array(self) -> pa.Array:
        return self.array


_TENSOR_TYPE: pa.DataType | None = None


def _bar_rows(values: NDArray[np.float64]) -> _ArrowBatch:
    """Rows of 1-D float64 bar chart values as one Arrow TensorData array.

    ``rr.BarChart`` converts one tensor at a time (about 0.3 ms each) and its ``columns``
    takes no batch of tensors; this builds the same Arrow data for many rows at once.
    """
    global _TENSOR_TYPE
    if _TENSOR_TYPE is None:
        template = rr.components.TensorDataBatch(rr.encodings.TensorData(array=np.zeros(2)))
        _TENSOR_TYPE = template.as_arrow_array().type
    typ = _TENSOR_TYPE
    n, k = values.shape
    union = typ.field("buffer").type
    members = [union.field(i).name for i in range(union.num_fields)]
    f64 = members.index("F64")
    children = [
        pa.ListArray.from_arrays(
            pa.array(np.arange(0, n * k + 1, k, dtype=np.int32)),
            pa.array(values.ravel()),
            type=union.field(i).type,
        )
        if i == f64
        else pa.array([], type=union.field(i).type)
        for i in range(union.num_fields)
    ]
    codes = pa.py_buffer(np.full(n, union.type_codes[f64], dtype=np.int8).tobytes())
    offsets = pa.py_buffer(np.arange(n, dtype=np.int32).tobytes())
    buffer = pa.Array.from_buffers(union, n, [None, codes, offsets], children=children)
    shape = pa.ListArray.from_arrays(
        pa.array(np.arange(n + 1, dtype=np.int32)),
        pa.array(np.full(n, k, dtype=np.uint64)),
        type=typ.field("shape").type,
    )
    names = pa.nulls(n, typ.field("names").type)
    return _ArrowBatch(pa.StructArray.from_arrays([shape, names, buffer], fields=list(typ)))


class Columns:
    """The per-frame values of each entity, sent with ``send_columns`` every ``size``
    frames (and at the end): one call per entity instead of one per frame."""

    def __init__(self, rec: rr.RecordingStream, size: int) -> None:
        self.rec = rec
        self.size = size
        self.rows: dict[str, tuple[list[int], list[int], list[Any]]] = {}
        self.pending = 0

    def add(self, entity: str, at: tuple[int, int], value: Any) -> None:
        frames, times, values = self.rows.setdefault(entity, ([], [], []))
        frames.append(at[0])
        times.append(at[1])
        values.append(value)
        if entity == P.CAMERA:
            self.pending += 1

    def flush_if_full(self) -> None:
        if self.pending >= self.size:
            self.flush()

    def flush(self) -> None:
        for entity, (frames, times, values) in self.rows.items():
            if not frames:
                continue
            indexes = [
                rr.TimeColumn(P.FRAME_TIMELINE, sequence=frames),
                rr.TimeColumn(P.TIME_TIMELINE, timestamp=np.array(times, dtype="datetime64[ns]")),
            ]
            self.rec.send_columns(entity, indexes=indexes, columns=_columns_of(entity, values))
        self.rows = {}
        self.pending = 0


def _columns_of(entity: str, values: list[Any]) -> Any:
    if entity == P.CAMERA:
        return rr.EncodedImage.columns(blob=values, media_type=["image/jpeg"] * len(values))
    if entity in (P.POSTERIOR_BARS, P.BELIEF_BARS):
        return [rr.ComponentColumn(rr.BarChart.descriptor_values(), _bar_rows(np.array(values)))]
    if entity in (P.POSTERIOR_SERIES, P.BELIEF_SERIES, P.CONFIDENCE, P.ENTROPY):
        return rr.Scalars.columns(scalars=np.array(values, dtype=np.float64))
    if entity == P.POSE:
        return rr.Points2D.columns(
            positions=np.array([p for p, _ in values]), class_ids=[c for _, c in values]
        )
    if entity == P.HEADING:
        return rr.Arrows2D.columns(
            origins=np.array([o for o, _, _ in values]),
            vectors=np.array([v for _, v, _ in values]),
            class_ids=[c for _, _, c in values],
        )
    if entity.startswith(P.TRACKS + "/"):
        return rr.StateChange.columns(state=values)
    raise AssertionError(f"no columns for {entity}")
