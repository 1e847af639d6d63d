"""A full disk, a read-only folder, and names that are not UTF-8: one line each.

The full and read-only disks are small tmpfs mounts; where this process may not mount
(not root, or no CAP_SYS_ADMIN), those tests skip.
"""

from __future__ import annotations

import errno
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from builders import synthetic_rows, write_sequence

from streamplace.atomic import write_error
from streamplace.cli import run_pack, run_render, run_train
from streamplace.console import guarded, printable
from streamplace.logs.pack import pack


def one_line(err: str, *fragments: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("streamplace: ") and "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def mount_tmpfs(where: Path, size: str, *, read_only: bool = False) -> None:
    where.mkdir(parents=True, exist_ok=True)
    options = f"size={size}" + (",ro" if read_only else "")
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)],
        capture_output=True,
        check=False,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")


@pytest.fixture
def disk(tmp_path: Path) -> Iterator[Path]:
    """A 512 KiB file system."""
    where = tmp_path / "disk"
    mount_tmpfs(where, "512k")
    yield where
    subprocess.run(["umount", str(where)], check=False)


@pytest.fixture
def read_only(tmp_path: Path) -> Iterator[Path]:
    where = tmp_path / "ro"
    mount_tmpfs(where, "64k", read_only=True)
    yield where
    subprocess.run(["umount", str(where)], check=False)


def fill(folder: Path) -> None:
    full = False
    with (folder / "filler").open("wb", buffering=0) as f:
        while not full:
            try:
                f.write(b"\0" * 4096)
            except OSError as exc:
                full = exc.errno == errno.ENOSPC
                if not full:
                    raise


@pytest.fixture
def big_sequence(tmp_path: Path) -> Path:
    """20 frames of noise, 240x320 JPEGs: about 1 MB packed."""
    rows = synthetic_rows(20)
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", rows, images=False)
    (seq / "std_cam").mkdir()
    render = noisy_renderer(None, None, "", 0)
    for name, _ in rows:
        (seq / "std_cam" / name).write_bytes(render(None, 0.0))
    return seq


def test_pack_on_a_full_disk(big_sequence: Path, disk: Path, capsys) -> None:
    """Defect: a full disk in pack gave a traceback."""
    out = disk / "log.mcap"
    assert run_pack([big_sequence], out, progress=False) == 1
    one_line(capsys.readouterr().err, str(out), "no space left on the device")
    assert list(disk.iterdir()) == []  # no temporary left, nothing at the target


def test_train_on_a_full_disk_is_refused_before_reading(
    small_sequence: Path, tmp_path: Path, disk: Path, capsys
) -> None:
    """Defect: train found a full disk only after training."""
    log = tmp_path / "a.mcap"
    pack([small_sequence], log, progress=False)
    fill(disk)
    out = disk / "m.safetensors"
    assert run_train([log], out, layers="8", epochs="1", progress=False) == 2
    one_line(capsys.readouterr().err, str(out), "no space left on the device")
    assert sorted(p.name for p in disk.iterdir()) == ["filler"]


def noisy_renderer(plan, keep_free, condition, run_seed):  # about 60 KB a frame
    rng = np.random.default_rng(0)

    def render(pose, yaw_rate):
        ok, buf = cv2.imencode(".jpeg", rng.integers(0, 256, (240, 320, 3), dtype=np.uint8))
        assert ok
        return bytes(buf.tobytes())

    return render


def test_render_on_a_full_disk(tmp_path: Path, disk: Path, capsys) -> None:
    """Defect: a full disk in render gave a traceback."""
    seq = write_sequence(
        tmp_path / "src" / "lab" / "seq1_cloudy1", synthetic_rows(20), images=False
    )
    places = seq / "localization" / "places.lst"
    code = run_render(disk, places=places, condition="cloudy", renderer=noisy_renderer)
    assert code == 1
    one_line(capsys.readouterr().err, "no space left on the device")
    assert [p.name for p in (disk / "lab").iterdir()] == []


def test_render_into_a_read_only_folder(tmp_path: Path, read_only: Path, capsys) -> None:
    """Defect: render into a read-only folder gave a traceback."""
    seq = write_sequence(tmp_path / "src" / "lab" / "seq1_cloudy1", synthetic_rows(5), images=False)
    places = seq / "localization" / "places.lst"
    assert run_render(read_only, places=places, condition="cloudy", renderer=noisy_renderer) == 2
    one_line(capsys.readouterr().err, str(read_only), "Read-only file system")


def test_pack_into_a_read_only_folder(small_sequence: Path, read_only: Path, capsys) -> None:
    out = read_only / "log.mcap"
    assert run_pack([small_sequence], out, progress=False) == 2
    one_line(capsys.readouterr().err, str(out), "the file system is read-only")


def test_each_write_error_has_its_line() -> None:
    """ENOSPC, EACCES and EROFS get one line each, saying which it is."""
    lines = {
        code: str(write_error(Path("out.mcap"), OSError(code, os.strerror(code))))
        for code in (errno.ENOSPC, errno.EACCES, errno.EROFS)
    }
    assert "no space left" in lines[errno.ENOSPC]
    assert "permission denied" in lines[errno.EACCES]
    assert "read-only" in lines[errno.EROFS]
    assert all("\n" not in line and line.startswith("out.mcap: ") for line in lines.values())


def test_an_os_error_that_escapes_is_one_line(capsys) -> None:
    def body() -> int:
        raise PermissionError(errno.EACCES, "Permission denied", "/some/where")

    assert guarded(body) == 1
    one_line(capsys.readouterr().err, "/some/where", "Permission denied")


# --------------------------------------------------------------- names not UTF-8


def test_pack_with_a_lab_name_that_is_not_utf8(tmp_path: Path, capsys) -> None:
    """Defect: a lab folder name that is not valid UTF-8 gave a traceback in pack."""
    lab = os.fsdecode(b"lab\xe9")
    seq = write_sequence(tmp_path / lab / "seq1_cloudy1", synthetic_rows(4))
    assert run_pack([seq], tmp_path / "o.mcap", progress=False) == 1
    line = one_line(capsys.readouterr().err, "not valid UTF-8", "lab\\xe9")
    assert "\udce9" not in line


def test_render_with_a_lab_name_that_is_not_utf8(tmp_path: Path, capsys) -> None:
    """Defect: the same in render."""
    lab = os.fsdecode(b"lab\xe9")
    seq = write_sequence(tmp_path / lab / "seq1_cloudy1", synthetic_rows(4), images=False)
    places = seq / "localization" / "places.lst"
    code = run_render(tmp_path / "out", places=places, condition="cloudy", renderer=noisy_renderer)
    assert code == 1
    one_line(capsys.readouterr().err, "not valid UTF-8", "lab\\xe9")


def test_paths_not_utf8_are_shown_with_escapes(tmp_path: Path, capsys) -> None:
    missing = Path(os.fsdecode(bytes(tmp_path) + b"/caf\xe9/seq1_cloudy1"))
    assert run_pack([missing], tmp_path / "o.mcap", progress=False) == 1
    one_line(capsys.readouterr().err, "caf\\xe9", "no such sequence folder")
    assert printable("a\udcffb\nc") == "a\\xffb c"


def test_a_device_is_never_replaced(small_sequence: Path, capsys) -> None:
    """-o /dev/null --force would have replaced the device node with a log (as root)."""
    assert run_pack([small_sequence], Path("/dev/null"), force=True, progress=False) == 2
    one_line(capsys.readouterr().err, "/dev/null", "not a regular file")
    assert Path("/dev/null").is_char_device()


def test_train_into_a_read_only_folder_is_refused_before_reading(
    small_sequence: Path, tmp_path: Path, read_only: Path, capsys
) -> None:
    """Defect: train found a read-only folder only after training."""
    log = tmp_path / "a.mcap"
    pack([small_sequence], log, progress=False)
    out = read_only / "m.safetensors"
    assert run_train([log], out, layers="8", epochs="1", progress=False) == 2
    one_line(capsys.readouterr().err, str(out), "read-only")  # and no "read N frames" line
