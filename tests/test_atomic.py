"""Outputs that appear only when complete (streamplace.atomic): a signal, a full disk or a
read-only folder leaves the target as it was and no temporary; two runs to one output, one
wins and the other says why; stale temporaries are removed with a word; a device is never
replaced; each write error is one line.

The commands run in child processes that stop at a gate where a test must catch them mid-way
(:class:`processes.Gate`): the signal arrives, or the other run finishes, while the child
waits there, so the outcome does not depend on the machine's speed or load. The full and
read-only disks are small tmpfs mounts; where this process may not mount (not root, or no
CAP_SYS_ADMIN), those tests skip.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest
from builders import (
    fake_renderer,
    noisy_renderer,
    synthetic_rows,
    write_sequence,
)
from processes import Gate

from streamplace.atomic import write_error
from streamplace.cli import (
    InfoRequest,
    PackRequest,
    TrainRequest,
    run_info,
    run_pack,
    run_render,
    run_train,
)
from streamplace.logs.pack import pack
from streamplace.twin import RenderRequest

#: A child that runs ``streamplace ARGS...`` (argv[2:]) and stops at the gate after its
#: STOP-th (argv[1]) frame has been checked: inside the output's temporary (:class:`Gate`).
GATED_CLI = textwrap.dedent(
    """
    import sys
    import streamplace.logs.pack as pack
    real, stop, seen = pack.check_jpeg, int(sys.argv[1]), [0]
    def gated(data, source):
        real(data, source)
        seen[0] += 1
        if seen[0] == stop:
            gate()
    pack.check_jpeg = gated
    from streamplace.cli import main
    main(sys.argv[2:])
    """
)

#: A child that renders PLACES (argv[2]) into OUT (argv[3]) with a fake renderer, stopping
#: at the gate when it renders its STOP-th (argv[1]) frame (0: no stop).
GATED_RENDER = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    import cv2, numpy as np
    from streamplace.cli import run_render
    from streamplace.twin import RenderRequest
    stop, seen = int(sys.argv[1]), [0]
    def renderer(plan, keep_free, condition, run_seed):
        def render(pose, yaw_rate):
            seen[0] += 1
            if seen[0] == stop:
                gate()
            ok, buf = cv2.imencode(".jpeg", np.full((8, 8, 3), 128, np.uint8))
            return bytes(buf.tobytes())
        return render
    request = RenderRequest(Path(sys.argv[3]), "cloudy", places=(Path(sys.argv[2]),),
                            force="--force" in sys.argv, progress=False)
    sys.exit(run_render(request, renderer=renderer))
    """
)


def temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.iterdir() if p.name.endswith(".partial")]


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


@pytest.mark.parametrize(
    ("signum", "code", "word"),
    [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGHUP, 129, "SIGHUP"), (signal.SIGINT, 130, "")],
)
@pytest.mark.slow
def test_signal_mid_pack_leaves_target_and_no_temporary(
    small_sequence: Path, tmp_path: Path, signum: int, code: int, word: str
) -> None:
    """Defect: SIGTERM and SIGHUP left hidden .partial files behind (SIGINT did not)."""
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    target = out_dir / "log.mcap"
    target.write_bytes(b"precious")
    run = Gate(GATED_CLI, 3, "pack", small_sequence, "-o", target, "--force")
    run.reached()  # three frames into the temporary, and waiting there
    assert temporaries(out_dir) != []
    run.send_signal(signum)
    _, err = run.communicate()
    assert run.returncode == code, err
    assert target.read_bytes() == b"precious"
    assert temporaries(out_dir) == []
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("streamplace: ") and word in lines[0], err


@pytest.mark.slow
def test_sigterm_mid_render_leaves_target_and_no_temporary(tmp_path: Path) -> None:
    """Defect: SIGTERM left render's partial folders behind."""
    seq = write_sequence(
        tmp_path / "src" / "lab" / "seq1_cloudy1", synthetic_rows(30), images=False
    )
    places = seq / "localization" / "places.lst"
    out = tmp_path / "out"
    first = Gate(GATED_RENDER, 0, places, out)
    _, err = first.communicate()
    assert first.returncode == 0, err
    target = out / "lab" / "seq1_cloudy1"
    before = sorted(p.relative_to(target) for p in target.rglob("*"))
    run = Gate(GATED_RENDER, 3, places, out, "--force")
    run.reached()  # rendering the third frame into the temporary folder
    assert temporaries(target.parent) != []
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate()
    assert run.returncode == 143, err
    assert sorted(p.relative_to(target) for p in target.rglob("*")) == before
    assert temporaries(target.parent) == []
    assert "SIGTERM" in err and "Traceback" not in err


def one_then_the_other(first: Gate, second: Gate, target: Path) -> str:
    """Two runs to the output ``target``, both stopped at their gates inside their
    temporaries beside it: the first finishes (exit 0), then the second, which must exit 2;
    its stderr."""
    first.reached()
    second.reached()
    assert len(temporaries(target.parent)) == 2  # both are writing
    assert not target.exists()  # and neither output is there yet
    first.release()
    _, err = first.communicate()
    assert first.returncode == 0, err
    second.release()
    _, loser = second.communicate()
    assert second.returncode == 2, loser
    return loser


@pytest.mark.slow
def test_two_packs_to_one_output(small_sequence: Path, tmp_path: Path) -> None:
    """Defect: two pack runs to the same output both exited 0, the later replacing the
    other. Now exactly one succeeds and the other says why."""
    target = tmp_path / "same.mcap"
    runs = (Gate(GATED_CLI, 3, "pack", small_sequence, "-o", target) for _ in range(2))
    loser = one_then_the_other(*runs, target)
    assert "appeared while this command ran" in loser and "--force" in loser
    assert run_info(InfoRequest(target)) == 0  # the winner's log is whole
    assert temporaries(tmp_path) == []


def test_output_appearing_during_pack_is_not_replaced(
    small_sequence: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    """The same race, made certain: another run's file appears while pack works."""
    import streamplace.logs.pack as pack_module

    target = tmp_path / "out.mcap"
    real = pack_module.check_jpeg
    seen = {"n": 0}

    def meanwhile(data: bytes, source: Path) -> None:
        seen["n"] += 1
        if seen["n"] == 5:
            target.write_bytes(b"the other run's log")
        real(data, source)

    monkeypatch.setattr(pack_module, "check_jpeg", meanwhile)
    assert run_pack(PackRequest((small_sequence,), target, progress=False)) == 2
    err = capsys.readouterr().err
    assert "appeared while this command ran" in err and "--force" in err
    assert target.read_bytes() == b"the other run's log"
    assert temporaries(tmp_path) == []


@pytest.mark.slow
def test_two_renders_to_one_output(tmp_path: Path) -> None:
    """Defect: two render runs to one output both succeeded, one replacing the other."""
    seq = write_sequence(
        tmp_path / "src" / "lab" / "seq1_cloudy1", synthetic_rows(20), images=False
    )
    places = seq / "localization" / "places.lst"
    out = tmp_path / "out"
    runs = (Gate(GATED_RENDER, 3, places, out) for _ in range(2))
    loser = one_then_the_other(*runs, out / "lab" / "seq1_cloudy1")
    assert "appeared while this command ran" in loser
    assert temporaries(out / "lab") == []


def dead_pid() -> int:
    proc = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    return int(proc.stdout)


def test_stale_temporaries_are_removed_with_a_word(
    small_sequence: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Defect: nothing ever cleaned up the .partial files of a killed run."""
    target = tmp_path / "out.mcap"
    stale = tmp_path / f".out.mcap.{dead_pid()}.0badc0de.partial"
    stale.write_bytes(b"\0" * 4096)
    running = tmp_path / ".out.mcap.1.00000001.partial"  # pid 1 is alive: not ours to remove
    running.write_bytes(b"\0")
    other = tmp_path / f".other.mcap.{dead_pid()}.00000002.partial"  # another target's
    other.write_bytes(b"\0")
    assert run_pack(PackRequest((small_sequence,), target, progress=False)) == 0
    err = capsys.readouterr().err
    assert "note:" in err and "removed 1 temporary file(s)" in err and stale.name in err
    assert not stale.exists() and running.exists() and other.exists()


def test_stale_render_folder_is_removed(tmp_path: Path, capsys) -> None:
    seq = write_sequence(tmp_path / "src" / "lab" / "seq1_cloudy1", synthetic_rows(5), images=False)
    out = tmp_path / "out"
    stale = out / "lab" / f".seq1_cloudy1.{dead_pid()}.0badc0de.partial"
    (stale / "std_cam").mkdir(parents=True)
    places = seq / "localization" / "places.lst"
    assert (
        run_render(RenderRequest(out, places=places, condition="cloudy"), renderer=fake_renderer)
        == 0
    )
    assert "removed 1 temporary file(s)" in capsys.readouterr().err
    assert not stale.exists()


def test_render_folders_have_the_usual_permissions(tmp_path: Path) -> None:
    """Defect: render made sequence folders mode 0700."""
    seq = write_sequence(tmp_path / "src" / "lab" / "seq1_cloudy1", synthetic_rows(5), images=False)
    places = seq / "localization" / "places.lst"
    assert (
        run_render(
            RenderRequest(tmp_path / "out", places=places, condition="cloudy"),
            renderer=fake_renderer,
        )
        == 0
    )
    mask = os.umask(0)
    os.umask(mask)
    folder = tmp_path / "out" / "lab" / "seq1_cloudy1"
    assert folder.stat().st_mode & 0o777 == 0o777 & ~mask


def test_pack_on_a_full_disk(big_sequence: Path, disk: Path, capsys) -> None:
    """Defect: a full disk in pack gave a traceback."""
    out = disk / "log.mcap"
    assert run_pack(PackRequest((big_sequence,), out, progress=False)) == 1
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
    assert run_train(TrainRequest((log,), out, layers=(8,), epochs=(1,), progress=False)) == 2
    one_line(capsys.readouterr().err, str(out), "no space left on the device")
    assert sorted(p.name for p in disk.iterdir()) == ["filler"]


def test_render_on_a_full_disk(tmp_path: Path, disk: Path, capsys) -> None:
    """Defect: a full disk in render gave a traceback."""
    seq = write_sequence(
        tmp_path / "src" / "lab" / "seq1_cloudy1", synthetic_rows(20), images=False
    )
    places = seq / "localization" / "places.lst"
    code = run_render(
        RenderRequest(disk, places=places, condition="cloudy"), renderer=noisy_renderer
    )
    assert code == 1
    one_line(capsys.readouterr().err, "no space left on the device")
    assert [p.name for p in (disk / "lab").iterdir()] == []


def test_render_into_a_read_only_folder(tmp_path: Path, read_only: Path, capsys) -> None:
    """Defect: render into a read-only folder gave a traceback."""
    seq = write_sequence(tmp_path / "src" / "lab" / "seq1_cloudy1", synthetic_rows(5), images=False)
    places = seq / "localization" / "places.lst"
    assert (
        run_render(
            RenderRequest(read_only, places=places, condition="cloudy"), renderer=noisy_renderer
        )
        == 2
    )
    one_line(capsys.readouterr().err, str(read_only), "Read-only file system")


def test_pack_into_a_read_only_folder(small_sequence: Path, read_only: Path, capsys) -> None:
    out = read_only / "log.mcap"
    assert run_pack(PackRequest((small_sequence,), out, progress=False)) == 2
    one_line(capsys.readouterr().err, str(out), "the file system is read-only")


def test_train_into_a_read_only_folder_is_refused_before_reading(
    small_sequence: Path, tmp_path: Path, read_only: Path, capsys
) -> None:
    """Defect: train found a read-only folder only after training."""
    log = tmp_path / "a.mcap"
    pack([small_sequence], log, progress=False)
    out = read_only / "m.safetensors"
    assert run_train(TrainRequest((log,), out, layers=(8,), epochs=(1,), progress=False)) == 2
    one_line(capsys.readouterr().err, str(out), "read-only")  # and no "read N frames" line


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


def test_a_device_is_never_replaced(small_sequence: Path, capsys) -> None:
    """-o /dev/null --force would have replaced the device node with a log (as root)."""
    assert (
        run_pack(PackRequest((small_sequence,), Path("/dev/null"), force=True, progress=False)) == 2
    )
    one_line(capsys.readouterr().err, "/dev/null", "not a regular file")
    assert Path("/dev/null").is_char_device()
