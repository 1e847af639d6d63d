"""``pack -o`` onto a hard link of one of the sequence's frame JPEGs: the output is an input.

``places.lst`` and ``odom.tdf`` were refused as outputs by any name (their path, a symbolic
link, a hard link); a frame's JPEG only by its own path (the output among the input
images). A hard link of a JPEG elsewhere was taken: the log replaced the link, and the
name given as ``-o`` no longer held the frame. Every frame places.lst lists is an input now,
compared by file identity, in the clip or not. Through the command line: exit 2, one
``streamplace:`` line naming the output and the JPEG, the link as it was."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from builders import synthetic_rows, write_sequence
from click.testing import CliRunner

from streamplace.cli import main
from streamplace.logs.info import summarize


@pytest.fixture
def sequence(tmp_path: Path) -> Path:
    return write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(12))


def frame(sequence: Path, k: int) -> Path:
    return sorted((sequence / "std_cam").iterdir())[k]


def pack(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, ["pack", *args])
    return result.exit_code, result.stdout, result.stderr


@pytest.mark.parametrize(
    "extra",
    [
        ["--force"],
        [],  # refused as an input before "output exists"
        ["--force", "--start", "3"],  # the linked frame (at 1.0 s) is outside the clip
    ],
    ids=["force", "no-force", "outside-the-clip"],
)
def test_a_hard_link_of_a_frame_jpeg_is_refused_as_the_output(
    tmp_path: Path, sequence: Path, extra: list[str]
) -> None:
    jpeg = frame(sequence, 5)
    before = jpeg.read_bytes()
    alias = tmp_path / "alias.mcap"
    os.link(jpeg, alias)
    code, out, err = pack(str(sequence), "-o", str(alias), *extra)
    assert code == 2
    assert out == ""
    assert err.splitlines() == [
        f"streamplace: {alias}: the output is also an input ({jpeg}); choose another"
    ]
    assert alias.read_bytes() == before  # the link still holds the frame
    assert jpeg.read_bytes() == before
    assert alias.stat().st_ino == jpeg.stat().st_ino and jpeg.stat().st_nlink == 2


def test_a_symbolic_link_to_a_folder_holding_a_frame_link_is_refused(
    tmp_path: Path, sequence: Path
) -> None:
    """The output reaches a frame's hard link through a linked folder: the same file."""
    jpeg = frame(sequence, 0)
    (tmp_path / "real").mkdir()
    os.link(jpeg, tmp_path / "real" / "log.mcap")
    (tmp_path / "via").symlink_to("real")
    alias = tmp_path / "via" / "log.mcap"
    code, _, err = pack(str(sequence), "-o", str(alias), "--force")
    assert code == 2
    assert err.splitlines() == [
        f"streamplace: {alias}: the output is also an input ({jpeg}); choose another"
    ]
    assert (tmp_path / "real" / "log.mcap").read_bytes() == jpeg.read_bytes()


def test_control_a_new_output_and_a_copy_of_a_frame_are_packed(
    tmp_path: Path, sequence: Path
) -> None:
    fresh = tmp_path / "fresh.mcap"
    code, out, err = pack(str(sequence), "-o", str(fresh))
    assert (code, err) == (0, "")
    assert out.startswith(f"packed 12 frames of 1 sequence(s) into {fresh}")
    assert summarize(fresh).frames == 12
    # a copy of a frame (another file with the same bytes) is not an input: --force replaces it
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(frame(sequence, 5).read_bytes())
    code, out, err = pack(str(sequence), "-o", str(copy), "--force")
    assert (code, err) == (0, "")
    assert summarize(copy).frames == 12
    assert frame(sequence, 5).stat().st_nlink == 1
