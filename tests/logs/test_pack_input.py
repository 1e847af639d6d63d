"""``pack`` on sequence folders that are not what COLD holds: labels without a part, an
odom.tdf that is a folder, empty or runs backwards, sequence number 0, frames too small to
be camera frames, two frames at one time, the same sequence twice, an empty places.lst.

Each case goes through the command line: exit code, one ``streamplace:`` line naming the
file (and the line) and what is wrong, and an existing output left byte for byte."""

from __future__ import annotations

from pathlib import Path

import pytest
from builders import make_jpeg, synthetic_rows, write_sequence
from click.testing import CliRunner

from streamplace.classifier.features import TINY_HEIGHT, TINY_WIDTH
from streamplace.cli import main
from streamplace.cold import Pose, format_odom_line, open_sequence
from streamplace.logs import iter_frames, read_metadata

T0 = 1_150_000_123_456_789_000
#: What an output that a refused pack must leave alone holds beforehand.
KEEP = b"an earlier log, to be kept\n"


def refused(tmp_path: Path, seqs: list[Path], code: int, *fragments: str) -> str:
    """Pack ``seqs`` with --force over an existing output: the exit ``code``, one line
    holding every fragment, and the output's bytes as they were."""
    out = tmp_path / "out.mcap"
    out.write_bytes(KEEP)
    args = ["pack", *map(str, seqs), "-o", str(out), "--force"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == code, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("streamplace: ") and "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    assert out.read_bytes() == KEEP
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []
    return lines[0]


def packs(tmp_path: Path, seqs: list[Path]) -> Path:
    out = tmp_path / f"ok{len(list(tmp_path.glob('ok*.mcap')))}.mcap"
    result = CliRunner().invoke(main, ["pack", *map(str, seqs), "-o", str(out)])
    assert result.exit_code == 0, result.output
    return out


def odom_lines(n: int) -> list[str]:
    return [format_odom_line(T0 + 100_000_000 * k, Pose(0.1 * k, 0.0, 0.0)) for k in range(n)]


# --------------------------------------------------------------------- part of a lab


def test_labels_without_a_part_are_refused_outside_ljubljana(tmp_path: Path) -> None:
    """Defect: freiburg labels CR, PA (no -A/-B) in a folder without part_<a|b> packed as a
    sequence of no part."""
    seq = write_sequence(
        tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(6, labels=("CR", "PA"))
    )
    refused(tmp_path, [seq], 1, "places.lst:1:", "label CR has no part", "CR-A or CR-B")
    # the official lab folder without its part level, likewise
    official = write_sequence(
        tmp_path / "cold-saarbruecken" / "seq1_cloudy1", synthetic_rows(6, labels=("CR", "PA"))
    )
    refused(tmp_path, [official], 1, "places.lst:1:", "label CR has no part", "saarbruecken")
    # Ljubljana's labels have no part
    ljubljana = write_sequence(
        tmp_path / "ljubljana" / "seq1_cloudy1", synthetic_rows(6, labels=("CR", "PA"))
    )
    meta = dict(read_metadata(packs(tmp_path, [ljubljana])))
    assert meta["streamplace.sequence"]["part"] == ""
    # a lab COLD does not have may label without parts, as long as it does so throughout
    own = write_sequence(
        tmp_path / "mylab" / "seq1_cloudy1", synthetic_rows(6, labels=("CR", "PA"))
    )
    meta = dict(read_metadata(packs(tmp_path, [own])))
    assert meta["streamplace.sequence"]["part"] == ""


def test_labels_with_a_part_are_refused_in_ljubljana(tmp_path: Path) -> None:
    """Defect: Ljubljana, which COLD records without parts, packed as part A."""
    seq = write_sequence(tmp_path / "ljubljana" / "seq1_cloudy1", synthetic_rows(6))
    refused(tmp_path, [seq], 1, "places.lst:1:", "label CR-A has a part", "ljubljana has no parts")
    official = write_sequence(
        tmp_path / "cold-ljubljana" / "part_a" / "seq1_cloudy1", synthetic_rows(6)
    )
    refused(tmp_path, [official], 1, "label CR-A in folder part_a", "ljubljana has no parts")


def test_a_label_without_a_part_later_in_a_part_sequence_names_its_line(tmp_path: Path) -> None:
    rows = synthetic_rows(6)
    rows[4] = (rows[4][0], "PA")
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", rows)
    refused(tmp_path, [seq], 1, "places.lst:5:", "labelled PA, but the sequence is part A")


# ----------------------------------------------------------------------------- odom.tdf


def odometry_case(tmp_path: Path, case: str) -> Path:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(6))
    folder = seq / "odom_scans"
    if case == "odom_scans a file":
        folder.write_text("not a folder\n")
        return seq
    folder.mkdir()
    tdf = folder / "odom.tdf"
    if case == "a folder":
        tdf.mkdir()
    elif case == "empty":
        tdf.write_bytes(b"")
    elif case == "comments only":
        tdf.write_text("# CURE odometry\n\n")
    elif case == "backwards":
        lines = odom_lines(8)
        lines[5], lines[6] = lines[6], lines[5]
        tdf.write_text("".join(line + "\n" for line in lines))
    return seq


@pytest.mark.parametrize(
    ("case", "fragments"),
    [
        ("a folder", ("odom_scans/odom.tdf: a folder, not an odometry file",)),
        ("empty", ("odom_scans/odom.tdf: no odometry readings in the file",)),
        ("comments only", ("odom_scans/odom.tdf: no odometry readings in the file",)),
        ("backwards", ("odom.tdf:7: odometry time goes backwards", "the reading on line 6")),
        ("odom_scans a file", ("seq1_cloudy1/odom_scans: a file, not the folder of odom.tdf",)),
    ],
)
def test_odometry_that_is_not_readings_in_time_order_is_refused(
    tmp_path: Path, case: str, fragments: tuple[str, ...]
) -> None:
    """Defect: an odom.tdf that was a folder, empty or out of time order packed without a
    word (a folder or an empty file as no odometry, backwards readings written as they
    came)."""
    refused(tmp_path, [odometry_case(tmp_path, case)], 1, *fragments)


def test_odometry_with_equal_times_and_without_odom_tdf_packs(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(6))
    (seq / "odom_scans").mkdir()
    lines = odom_lines(8)
    (seq / "odom_scans" / "odom.tdf").write_text(
        "".join(x + "\n" for x in [*lines[:3], *lines[2:]])
    )
    assert len(list(open_sequence(seq).odometry())) == 9
    packs(tmp_path, [seq])
    bare = write_sequence(tmp_path / "b" / "freiburg" / "seq1_cloudy1", synthetic_rows(6))
    assert not open_sequence(bare).has_odometry()
    assert all(f.odom is None for f in iter_frames(packs(tmp_path, [bare])))


# ---------------------------------------------------------------------- sequence names


@pytest.mark.parametrize(
    ("name", "fragment"),
    [
        ("seq0_cloudy1", "has sequence number 0"),
        ("seq1_cloudy0", "has run number 0"),
        ("seq01_night1", "has sequence number 01"),
    ],
)
def test_sequence_and_run_numbers_count_from_one(tmp_path: Path, name: str, fragment: str) -> None:
    """Defect: seq0_cloudy1 packed as sequence 0 (COLD counts sequences from 1)."""
    seq = write_sequence(tmp_path / "freiburg" / name, synthetic_rows(4))
    refused(tmp_path, [seq], 1, f"{name}: folder name", fragment, "from 1")


# --------------------------------------------------------------------------- frame size


def test_the_smallest_frame_is_the_tiny_image() -> None:
    from streamplace.jpeg import MIN_FRAME_HEIGHT, MIN_FRAME_WIDTH

    assert (MIN_FRAME_WIDTH, MIN_FRAME_HEIGHT) == (TINY_WIDTH, TINY_HEIGHT)


@pytest.mark.parametrize("shape", [(12, 16), (1, 1), (24, 31), (23, 32), (480, 20)])
def test_frames_smaller_than_the_tiny_image_are_refused(
    tmp_path: Path, shape: tuple[int, int]
) -> None:
    """Defect: a 16x12 (or 1x1) JPEG among 640x480 frames packed, and train enlarged it into
    a tiny image."""
    rows = synthetic_rows(6)
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", rows)
    (seq / "std_cam" / rows[3][0]).write_bytes(make_jpeg(3, shape))
    height, width = shape
    refused(
        tmp_path,
        [seq],
        1,
        rows[3][0],
        "places.lst:4",
        f"image is {width}x{height}, smaller than the 32x24 tiny image",
    )


def test_frames_of_the_tiny_size_and_larger_pack(tmp_path: Path) -> None:
    rows = synthetic_rows(4)
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", rows)
    for k, shape in enumerate([(24, 32), (480, 640), (25, 33), (600, 40)]):
        (seq / "std_cam" / rows[k][0]).write_bytes(make_jpeg(k, shape))
    assert len(list(iter_frames(packs(tmp_path, [seq])))) == 4


# ------------------------------------------------------------------- the hostile pass


def test_two_frames_at_one_time_are_refused(tmp_path: Path) -> None:
    """Defect: two images of one capture time (names that differ only in the pose) packed
    as two frames of one instant."""
    rows = synthetic_rows(6)
    stamp = rows[2][0].split("_x")[0]
    rows.insert(3, (f"{stamp}_x5.0_y5.0_a0.0.jpeg", "CR-A"))
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", rows)
    refused(tmp_path, [seq], 1, "places.lst:4:", "capture time of the frame on line 3")


def test_the_same_sequence_twice_is_refused_as_such(tmp_path: Path) -> None:
    """Defect: a sequence folder given twice was refused as 'sequences that overlap in
    time', and so was a copy of one."""
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(6))
    alias = tmp_path / "alias"
    alias.symlink_to(seq)
    refused(tmp_path, [seq, alias], 2, "the same sequence folder as", "given twice")
    copy = write_sequence(tmp_path / "copy" / "freiburg" / "seq1_cloudy1", synthetic_rows(6))
    refused(tmp_path, [seq, copy], 2, "sequence freiburg/seq1_cloudy1 again", str(seq))


def test_an_empty_places_list_is_said_as_such(tmp_path: Path) -> None:
    """Defect: an empty places.lst said 'no frames to pack in the selected range' with no
    range selected."""
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", [])
    refused(tmp_path, [seq], 1, "localization/places.lst: lists no frames")


def test_crlf_line_ends_pack_as_lf(tmp_path: Path) -> None:
    rows = synthetic_rows(6)
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", rows)
    places = seq / "localization" / "places.lst"
    places.write_bytes(places.read_bytes().replace(b"\n", b"\r\n"))
    frames = list(iter_frames(packs(tmp_path, [seq])))
    assert [(f.image_name, f.label.text if f.label else "") for f in frames] == rows


@pytest.mark.parametrize(
    ("row", "fragment"),
    [
        (
            ("t\u0661\u0661\u0665\u0660.5_x0.0_y0.0_a0.0.jpeg", "CR-A"),
            "is not a COLD image name",
        ),
        (("t1150000200.5_x0.0_y0.0_a0.0.jpeg", "CR\u0661-A"), "is not a COLD room label"),
    ],
)
def test_digits_of_other_scripts_are_not_cold_numbers(
    tmp_path: Path, row: tuple[str, str], fragment: str
) -> None:
    """Defect: Arabic-Indic digits (which int() reads) made a capture time or a room
    instance: t + U+0661 U+0661 U+0665 U+0660 + .5 packed as t1150.5, and CR + U+0661 + -A
    as a room of its own."""
    rows = [*synthetic_rows(4), row]
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", rows, images=False)
    (seq / "std_cam").mkdir()
    refused(tmp_path, [seq], 1, "places.lst:5:", fragment)


@pytest.mark.parametrize("name", ["seq\u0661_cloudy1", "seq1_cloudy1\n"])
def test_a_sequence_folder_name_is_ascii_and_ends_where_it_seems(tmp_path: Path, name: str) -> None:
    """Defect: seq + U+0661 + _cloudy1 was sequence 1, and a folder named "seq1_cloudy1" and
    a newline was a sequence of that name (the newline went into the log)."""
    seq = write_sequence(tmp_path / "freiburg" / name, synthetic_rows(4))
    refused(tmp_path, [seq], 1, "is not a COLD sequence (seq<N>_<cond><K>)")
