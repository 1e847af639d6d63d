"""Fuzz the strict JPEG check and decoder: arbitrary bytes, and mutations of valid JPEGs.
Allowed: a decoded image of the size the header gives, or a DatasetError with one line
naming the source. What the check passes, every decode passes too."""

from __future__ import annotations

import functools

import numpy as np
from builders import make_jpeg
from fuzzkit import mutated, outcome
from hypothesis import given
from hypothesis import strategies as st

from streamplace.classifier.features import tiny_image
from streamplace.errors import DatasetError
from streamplace.jpeg import SCALES, check_jpeg, decode_gray, jpeg_size


@functools.cache
def valid_jpegs() -> tuple[bytes, ...]:
    return (make_jpeg(0), make_jpeg(1, (120, 160)))


def check(data: bytes, scale: int) -> None:
    source = "std_cam/fuzz.jpeg"
    passed = outcome(lambda: check_jpeg(data, source) or True, DatasetError)
    gray = outcome(lambda: decode_gray(data, source, scale=scale), DatasetError)
    tiny = outcome(lambda: tiny_image(data, source=source), DatasetError)
    if passed:
        assert gray is not None and tiny is not None, "the check passed what a decode refuses"
    if gray is not None:
        size = jpeg_size(data)
        assert size is not None
        width, height = size
        assert gray.shape == (-(-height // scale), -(-width // scale))
        assert gray.dtype == np.uint8
    if tiny is not None:
        assert tiny.shape == (24, 32) and np.isfinite(tiny).all()


@given(st.binary(max_size=400), st.sampled_from(SCALES))
def test_arbitrary_bytes(data: bytes, scale: int) -> None:
    check(b"\xff\xd8" + data if len(data) % 2 else data, scale)


@given(st.data(), st.sampled_from(SCALES))
def test_mutated_jpegs(data: st.DataObject, scale: int) -> None:
    base = data.draw(st.sampled_from(valid_jpegs()))
    check(data.draw(mutated(base)), scale)
