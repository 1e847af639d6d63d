"""Fuzz the COLD text parsers (places.lst, odom.tdf): arbitrary bytes, and lines built from
the pieces of real ones. Allowed: frames with finite poses, in-range times, in time order,
each image once, or a DatasetError with one line that names the file."""

from __future__ import annotations

import math

import pytest
from fuzzkit import outcome, scratch
from hypothesis import given
from hypothesis import strategies as st

from streamplace.cold import MAX_STAMP_NS, Pose, format_image_name, iter_places, read_odometry
from streamplace.errors import DatasetError

NUMBERS = st.one_of(
    st.from_regex(r"-?\d{1,4}(\.\d{0,7})?", fullmatch=True),
    st.sampled_from(["nan", "inf", "-inf", "1e400", "9" * 400, "", "-", ".", "1_0", "١٢"]),
)
LABELS = st.one_of(
    st.sampled_from(["CR-A", "PA-B", "2PO1-A", "1PO", "KT-A", "LAB-Z", "cr-a", "", "CR-A-B"]),
    st.text(max_size=8),
)


@st.composite
def image_names(draw: st.DrawFn) -> str:
    if draw(st.booleans()):
        sec = draw(st.integers(0, 2**66))
        usec = draw(st.integers(0, 999_999))
        pose = Pose(*(draw(st.floats(allow_nan=True, allow_infinity=True)) for _ in range(3)))
        try:
            return format_image_name(sec * 1_000_000_000 + usec * 1_000, pose)
        except ValueError:
            return "t0.0_x0_y0_a0.jpeg"
    sec, usec = (
        draw(st.from_regex(r"\d{1,25}", fullmatch=True)),
        draw(st.from_regex(r"\d{1,7}", fullmatch=True)),
    )
    x, y, a = draw(NUMBERS), draw(NUMBERS), draw(NUMBERS)
    return f"t{sec}.{usec}_x{x}_y{y}_a{a}." + draw(st.sampled_from(["jpeg", "jpg", "png"]))


places_lines = st.lists(
    st.one_of(
        st.tuples(image_names(), LABELS).map(lambda t: f"{t[0]} {t[1]}"),
        st.text(max_size=40),
    ),
    max_size=12,
)
separators = st.sampled_from(["\n", "\r\n", "\r", "\n\n"])


def check_places(data: bytes) -> None:
    path = scratch("seq/localization/places.lst", data)

    def parse() -> list[object]:
        return list(iter_places(path, path.parent))

    frames = outcome(parse, DatasetError)
    if frames is None:
        return
    last = -1
    names = set()
    for frame in frames:
        assert all(math.isfinite(v) for v in frame.pose)  # type: ignore[attr-defined]
        assert 0 <= frame.stamp_ns <= MAX_STAMP_NS  # type: ignore[attr-defined]
        assert frame.stamp_ns >= last  # type: ignore[attr-defined]
        last = frame.stamp_ns  # type: ignore[attr-defined]
        assert frame.image_name not in names  # type: ignore[attr-defined]
        names.add(frame.image_name)  # type: ignore[attr-defined]


@given(st.binary(max_size=600))
def test_places_arbitrary_bytes(data: bytes) -> None:
    check_places(data)


@given(places_lines, separators, st.sampled_from(["utf-8", "latin-1"]))
@pytest.mark.slow
def test_places_built_lines(lines: list[str], sep: str, encoding: str) -> None:
    check_places(sep.join(lines).encode(encoding, "replace"))


odom_fields = st.lists(
    st.one_of(NUMBERS, st.from_regex(r"[+-]?\d{1,22}", fullmatch=True), st.text(max_size=5)),
    min_size=0,
    max_size=14,
)


def check_odometry(data: bytes) -> None:
    path = scratch("seq/odom_scans/odom.tdf", data)
    samples = outcome(lambda: list(read_odometry(path)), DatasetError)
    for sample in samples or []:
        assert all(math.isfinite(v) for v in sample.pose)
        assert 0 <= sample.stamp_ns <= MAX_STAMP_NS


@given(st.binary(max_size=600))
def test_odometry_arbitrary_bytes(data: bytes) -> None:
    check_odometry(data)


@given(st.lists(odom_fields, max_size=8), separators)
@pytest.mark.slow
def test_odometry_built_lines(rows: list[list[str]], sep: str) -> None:
    check_odometry(sep.join(" ".join(r) for r in rows).encode("utf-8", "surrogatepass"))
