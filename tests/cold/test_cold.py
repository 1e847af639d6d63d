from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from builders import synthetic_rows, write_sequence
from hypothesis import given
from hypothesis import strategies as st

from streamplace.cold import (
    PlaceLabel,
    Pose,
    format_image_name,
    iter_places,
    open_sequence,
    parse_image_name,
    read_odometry,
)
from streamplace.errors import DatasetError

REAL_SEQUENCES = {
    # lab/sequence: (frames, labels with counts) as documented in PROVENANCE.md
    "freiburg/seq1_cloudy1": (
        1459,
        {"CR-A": 741, "PA-A": 202, "2PO1-A": 157, "ST-A": 153, "TL-A": 206},
    ),
    "freiburg/seq2_cloudy1": (
        2146,
        {
            "CR-A": 1017,
            "PA-A": 227,
            "LO-A": 146,
            "2PO1-A": 187,
            "2PO2-A": 115,
            "1PO-A": 138,
            "ST-A": 138,
            "TL-A": 178,
        },
    ),
    "freiburg/seq3_cloudy1": (
        2236,
        {"CR-B": 760, "2PO-B": 549, "1PO-B": 400, "ST-B": 256, "TL-B": 271},
    ),
    "saarbruecken/seq1_cloudy1": (997, {"CR-A": 700, "2PO-A": 129, "PA-A": 168}),
    "saarbruecken/seq2_cloudy1": (
        2815,
        {
            "CR-A": 1018,
            "TR-A": 563,
            "RL-A": 245,
            "1PO-A": 126,
            "2PO-A": 109,
            "CNR-A": 489,
            "PA-A": 162,
            "TL-A": 103,
        },
    ),
    "saarbruecken/seq3_cloudy1": (858, {"CR-B": 319, "TL-B": 314, "1PO-B": 131, "PA-B": 94}),
    "saarbruecken/seq4_cloudy1": (
        1371,
        {"CR-B": 695, "TL-B": 302, "KT-B": 174, "1PO-B": 115, "PA-B": 85},
    ),
}


@pytest.mark.parametrize("key", sorted(REAL_SEQUENCES))
def test_real_label_files_parse(cold_samples: Path, key: str) -> None:
    seq = open_sequence(cold_samples / key)
    frames = list(seq.frames())
    n, counts = REAL_SEQUENCES[key]
    assert len(frames) == n
    got: dict[str, int] = {}
    for f in frames:
        got[f.label.text] = got.get(f.label.text, 0) + 1
    assert got == counts
    assert seq.info.lab == key.split("/")[0]
    assert seq.info.condition == "cloudy" and seq.info.condition_index == 1
    assert seq.info.part == ("B" if key.endswith(("seq3_cloudy1", "seq4_cloudy1")) else "A")
    stamps = [f.stamp_ns for f in frames]
    assert stamps == sorted(stamps)
    dt = [(b - a) / 1e9 for a, b in itertools.pairwise(stamps)]
    median = sorted(dt)[len(dt) // 2]
    assert 0.19 < median < 0.22  # about 5 fps
    # Every name round-trips through the formatter at the lab's decimals.
    decimals = len(frames[0].image_name.split("_x")[1].split("_")[0].split(".")[1])
    for f in frames:
        assert format_image_name(f.stamp_ns, f.pose, decimals) == f.image_name


def test_real_timing_gap_is_kept(cold_samples: Path) -> None:
    frames = list(open_sequence(cold_samples / "freiburg/seq1_cloudy1").frames())
    dt = [(b.stamp_ns - a.stamp_ns) / 1e9 for a, b in itertools.pairwise(frames)]
    biggest = max(dt)
    assert 300 < biggest < 340  # the ~336 s gap in ST-A
    assert frames[dt.index(biggest)].label.text == "ST-A"


def test_integer_coordinates_parse() -> None:
    name = "t1150000123.456789_x22_y-3_a0.5.jpeg"
    parsed = parse_image_name(name)
    assert parsed.pose == Pose(22.0, -3.0, 0.5)
    assert parsed.stamp_ns == 1_150_000_123_456_789_000


@given(
    sec=st.integers(0, 2_000_000_000),
    usec=st.integers(0, 999_999),
    x=st.floats(-1e3, 1e3),
    y=st.floats(-1e3, 1e3),
    a=st.floats(-3.2, 3.2),
)
def test_image_name_round_trip(sec: int, usec: int, x: float, y: float, a: float) -> None:
    stamp = sec * 1_000_000_000 + usec * 1_000
    name = format_image_name(stamp, Pose(x, y, a), decimals=7)
    back = parse_image_name(name)
    assert back.stamp_ns == stamp
    assert back.pose == pytest.approx(Pose(x, y, a), abs=1e-7)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("2PO1-A", ("2PO", "1", "A", "2PO1")),
        ("CR-B", ("CR", "", "B", "CR")),
        ("1PO-A", ("1PO", "", "A", "1PO")),
        ("CNR-A", ("CNR", "", "A", "CNR")),
        ("LAB", ("LAB", "", "", "LAB")),  # Ljubljana: no part
        ("PA2", ("PA", "2", "", "PA2")),
    ],
)
def test_label_parse(text: str, expected: tuple[str, str, str, str]) -> None:
    label = PlaceLabel.parse(text)
    assert (label.category, label.instance, label.part, label.room) == expected


@pytest.mark.parametrize("bad", ["XX-A", "2PO1-", "cr-a", "2PO1-AB", ""])
def test_label_rejects(bad: str) -> None:
    with pytest.raises(ValueError, match="not a COLD room label"):
        PlaceLabel.parse(bad)


def test_official_layout(tmp_path: Path) -> None:
    seq_dir = tmp_path / "cold-saarbruecken" / "part_b" / "seq3_night2"
    write_sequence(seq_dir, synthetic_rows(4, labels=("CR-B",)))
    info = open_sequence(seq_dir).info
    assert (info.lab, info.name, info.number, info.condition, info.condition_index, info.part) == (
        "saarbruecken",
        "seq3_night2",
        3,
        "night",
        2,
        "B",
    )
    assert info.path_kind == "standard"


def test_flattened_layout_part_from_labels(small_sequence: Path) -> None:
    seq = open_sequence(small_sequence)
    assert seq.info.lab == "freiburg" and seq.info.part == "A"
    assert seq.labels() == ["CR-A", "PA-A"]
    assert seq.has_odometry()
    odom = list(seq.odometry())
    assert len(odom) == 40 and odom[3].pose == pytest.approx(Pose(0.3, 0.0, 0.03))


def test_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"nope/seq1_cloudy1: no such sequence folder"):
        open_sequence(tmp_path / "nope" / "seq1_cloudy1")


def test_bad_folder_name(tmp_path: Path) -> None:
    (tmp_path / "lab" / "run1" / "localization").mkdir(parents=True)
    with pytest.raises(DatasetError, match="is not a COLD sequence"):
        open_sequence(tmp_path / "lab" / "run1")


def test_missing_places(tmp_path: Path) -> None:
    (tmp_path / "lab" / "seq1_cloudy1").mkdir(parents=True)
    with pytest.raises(DatasetError, match=r"no localization/places.lst"):
        open_sequence(tmp_path / "lab" / "seq1_cloudy1")


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        ("t1.000001_x0_y0_a0.jpeg", "expected '<image name> <room label>'"),
        ("t1.000001_x0_y0_a0.jpeg CR-A extra", "expected '<image name> <room label>'"),
        ("image1.jpeg CR-A", "is not a COLD image name"),
        ("t1.000001_x0_y0_a0.jpeg KITCHEN", "is not a COLD room label"),
        ("t1.000001_xNaN_y0_a0.jpeg CR-A", "is not a COLD image name"),
    ],
)
def test_malformed_places_line_names_file_and_line(tmp_path: Path, line: str, reason: str) -> None:
    places = tmp_path / "places.lst"
    places.write_text("t0.000001_x0_y0_a0.jpeg CR-A\n" + line + "\n")
    with pytest.raises(DatasetError) as info:
        list(iter_places(places, tmp_path))
    assert str(info.value).startswith(f"{places}:2: ")
    assert reason in str(info.value)


def test_time_going_backwards(tmp_path: Path) -> None:
    places = tmp_path / "places.lst"
    places.write_text("t5.000000_x0_y0_a0.jpeg CR-A\nt4.000000_x0_y0_a0.jpeg CR-A\n")
    with pytest.raises(DatasetError, match=r"places.lst:2: time goes backwards"):
        list(iter_places(places, tmp_path))


def test_missing_image_read(small_sequence: Path) -> None:
    frame = next(open_sequence(small_sequence).frames())
    frame.image_path.unlink()
    with pytest.raises(DatasetError, match=r"image listed in places\.lst is missing"):
        frame.read_jpeg()


def test_malformed_odometry(tmp_path: Path) -> None:
    tdf = tmp_path / "odom.tdf"
    tdf.write_text("ODOMETRY 0 0 1 2 3 0 0 0.1 0.2 0 0.3\nODOMETRY 0 0 1 x\n")
    with pytest.raises(DatasetError, match=r"odom.tdf:2: odometry record has 5 fields"):
        list(read_odometry(tdf))


def test_image_listed_twice(tmp_path: Path) -> None:
    places = tmp_path / "places.lst"
    line = "t5.000000_x0_y0_a0.jpeg CR-A\n"
    places.write_text(line + "t6.000000_x0_y0_a0.jpeg CR-A\n" + line)
    with pytest.raises(
        DatasetError,
        match=r"places.lst:3: image t5.000000_x0_y0_a0.jpeg is listed twice \(first on line 1\)",
    ):
        list(iter_places(places, tmp_path))
