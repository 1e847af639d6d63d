"""``pack`` on files that are not what their names say: an image, ``places.lst`` or
``odom.tdf`` that is a device, a pipe or a folder (reading one would hang or never end), an
image far larger than any camera frame. Through the command line: exit code, one
``streamplace:`` line naming the file, an existing output left byte for byte, and no hang
(each run has a time limit)."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest
from builders import synthetic_rows, write_sequence
from click.testing import CliRunner
from processes import HANG

from streamplace.cli import main
from streamplace.cold import MAX_IMAGE_BYTES

KEEP = b"an earlier log, to be kept\n"
ROOT = Path(__file__).resolve().parents[2]
CLI = "import sys; from streamplace.cli import main; sys.argv[0] = 'streamplace'; main()"
#: The address space a pack run may take: far above what it needs, far below the machine's
#: (a pack that reads /dev/zero stops at a MemoryError instead of taking the machine's).
MEMORY = 3 * 2**30


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def refused(tmp_path: Path, seq: Path, *fragments: str, isolated: bool = False) -> str:
    """Pack ``seq`` with --force over an existing output: exit 1, one line holding every
    fragment, the output as it was. ``isolated`` runs pack in a process of its own, with a
    time and a memory limit (on main, a pipe hangs it and /dev/zero fills memory)."""
    out = tmp_path / "out.mcap"
    out.write_bytes(KEEP)
    args = ["pack", str(seq), "-o", str(out), "--force"]
    if isolated:
        done = subprocess.run(
            [sys.executable, "-c", CLI, *args],
            capture_output=True,
            text=True,
            timeout=HANG,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            check=False,
            preexec_fn=_limited,
        )
        code, stderr = done.returncode, done.stderr
    else:
        result = CliRunner().invoke(main, args)
        code, stderr = result.exit_code, result.stderr
    assert code == 1, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("streamplace: ") and "Traceback" not in stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    assert out.read_bytes() == KEEP
    return lines[0]


def sequence(tmp_path: Path) -> tuple[Path, list[tuple[str, str]]]:
    rows = synthetic_rows(6)
    return write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", rows), rows


def replace_with(path: Path, kind: str) -> None:
    path.unlink()
    if kind == "pipe":
        os.mkfifo(path)
    elif kind == "device":
        path.symlink_to("/dev/zero")
    else:
        path.mkdir()


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "said"), [("pipe", "a pipe"), ("device", "a device")])
def test_an_image_that_is_a_pipe_or_a_device_is_refused(
    tmp_path: Path, kind: str, said: str
) -> None:
    """Defect: an image that was a pipe hung pack; one linked to /dev/zero read without
    end until the system killed pack."""
    seq, rows = sequence(tmp_path)
    replace_with(seq / "std_cam" / rows[2][0], kind)
    refused(tmp_path, seq, f"std_cam/{rows[2][0]}: {said}, not an image file", isolated=True)


def test_an_image_that_is_a_folder_is_said_as_such(tmp_path: Path) -> None:
    seq, rows = sequence(tmp_path)
    replace_with(seq / "std_cam" / rows[2][0], "folder")
    refused(tmp_path, seq, f"std_cam/{rows[2][0]}: a folder, not an image file")


def test_an_image_larger_than_any_frame_is_refused(tmp_path: Path) -> None:
    """Defect: any file was read whole into memory, however large."""
    seq, rows = sequence(tmp_path)
    image = seq / "std_cam" / rows[2][0]
    with image.open("r+b") as handle:
        handle.truncate(MAX_IMAGE_BYTES + 1)  # sparse: no disk used
    refused(tmp_path, seq, f"std_cam/{rows[2][0]}: larger than 64 MiB, not a camera frame")


@pytest.mark.parametrize(("kind", "said"), [("pipe", "a pipe"), ("device", "a device")])
def test_a_places_list_that_is_a_pipe_or_a_device_is_refused(
    tmp_path: Path, kind: str, said: str
) -> None:
    """Defect: a places.lst that was a pipe or a device was called missing."""
    seq, _ = sequence(tmp_path)
    replace_with(seq / "localization" / "places.lst", kind)
    refused(tmp_path, seq, f"localization/places.lst: {said}, not a label file")


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["pipe", "device"])
def test_an_odometry_file_that_is_a_pipe_or_a_device_is_refused(tmp_path: Path, kind: str) -> None:
    """Defect: an odom.tdf that was a pipe hung pack, one linked to /dev/zero read without
    end."""
    seq, _ = sequence(tmp_path)
    (seq / "odom_scans").mkdir()
    tdf = seq / "odom_scans" / "odom.tdf"
    tdf.write_text("")
    replace_with(tdf, kind)
    refused(
        tmp_path, seq, "odom_scans/odom.tdf: not a regular file (a device or a pipe)", isolated=True
    )


def test_a_places_line_longer_than_any_line_of_cold_is_refused(tmp_path: Path) -> None:
    """Defect: a places.lst of one 1 MB line was read whole and quoted whole, a 1 MB
    message."""
    seq, _ = sequence(tmp_path)
    (seq / "localization" / "places.lst").write_bytes(b"x" * 2**20 + b" CR-A\n")
    line = refused(tmp_path, seq, "places.lst:1: line longer than 4096 bytes")
    assert len(line) < 400


def test_an_odometry_line_longer_than_any_record_is_refused(tmp_path: Path) -> None:
    seq, _ = sequence(tmp_path)
    (seq / "odom_scans").mkdir()
    (seq / "odom_scans" / "odom.tdf").write_bytes(b"# CURE\n" + b"1 " * 2**19 + b"\n")
    line = refused(tmp_path, seq, "odom.tdf:2: line longer than 4096 bytes")
    assert len(line) < 400


def test_lines_up_to_the_limit_are_read(tmp_path: Path) -> None:
    """A comment of 4096 bytes in odom.tdf (and its newline) is a line like any other."""
    seq, _ = sequence(tmp_path)
    (seq / "odom_scans").mkdir()
    reading = "ODOMETRY 0 0 1150000123 456789 3 0 0 0.0 0.0 0 0.0\n"
    (seq / "odom_scans" / "odom.tdf").write_text("#" * 4096 + "\n" + reading)
    out = tmp_path / "ok.mcap"
    result = CliRunner().invoke(main, ["pack", str(seq), "-o", str(out)])
    assert result.exit_code == 0, result.output
