"""Fuzz the MCAP reader: arbitrary bytes, and mutations of a valid log.

Allowed: the exact messages and metadata of the original log (damage that no check can see
must not change what is read), or a RecordingError (UsageError for nothing) with one line.
A recovery never fails on a file that starts like MCAP, and finds no more than was there.
"""

from __future__ import annotations

import functools

from builders import synthetic_rows, write_sequence
from fuzzkit import SCRATCH, mutated, outcome, scratch
from hypothesis import given
from hypothesis import strategies as st

from streamplace.errors import RecordingError
from streamplace.logs import MCAP_MAGIC, iter_frames, iter_raw, read_metadata
from streamplace.logs.info import summarize
from streamplace.logs.pack import pack


@functools.cache
def base_log() -> bytes:
    seq = write_sequence(SCRATCH / "freiburg" / "seq1_cloudy1", synthetic_rows(8))
    out = SCRATCH / "base.mcap"
    if not out.exists():
        pack([seq], out, progress=False)
    return out.read_bytes()


@functools.cache
def base_content() -> tuple[object, object]:
    path = scratch("base-copy.mcap", base_log())
    return list(iter_raw(path)), read_metadata(path)


def read_everything(data: bytes) -> tuple[object, object, int] | None:
    path = scratch("fuzz.mcap", data)

    def read() -> tuple[object, object, int]:
        return list(iter_raw(path)), read_metadata(path), sum(1 for _ in iter_frames(path))

    return outcome(read, RecordingError)


def recover(data: bytes) -> None:
    path = scratch("recover.mcap", data)
    summary = outcome(lambda: summarize(path, recover=True), RecordingError)
    if summary is not None:
        assert summary.frames <= 8
        assert sum(summary.labels.values()) <= summary.frames


bytes_like_mcap = st.one_of(
    st.binary(max_size=512),
    st.binary(max_size=512).map(lambda b: MCAP_MAGIC + b),
    st.binary(max_size=512).map(lambda b: MCAP_MAGIC + b + MCAP_MAGIC),
)


@given(bytes_like_mcap)
def test_arbitrary_bytes(data: bytes) -> None:
    read_everything(data)
    recover(data)


@given(st.data())
def test_mutated_log_reads_exactly_or_fails(data: st.DataObject) -> None:
    damaged = data.draw(mutated(base_log()))
    result = read_everything(damaged)
    if result is not None:
        messages, metadata, frames = result
        assert (messages, metadata) == base_content()
        assert frames == 8
    recover(damaged)
