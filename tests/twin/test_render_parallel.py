"""``render --jobs N`` and ``render --scheduler ADDRESS`` (streamplace.twin.parallel): the
sequences of one request (every real label file of a lab) rendered in worker processes or
on a Dask cluster's workers (a LocalCluster of two processes on 127.0.0.1) are the serial
render's files, byte for byte; a worker killed mid-sequence leaves nothing taken for done;
the refusals are one line."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from functools import partial
from pathlib import Path
from typing import ClassVar

import pytest
from localcluster import local_cluster
from tqdm import tqdm

import streamplace.twin.parallel as parallel
from streamplace.atomic import remove_stale
from streamplace.cli.twin import render_command, run_render
from streamplace.cold import Pose
from streamplace.errors import StreamplaceWarning
from streamplace.liveness import alive
from streamplace.twin import RenderRequest
from streamplace.twin.job import twin_renderer

pytestmark = pytest.mark.filterwarnings("ignore:Port 8787 is already in use")

#: Four frames of each of Freiburg's three label files: three sequences, twelve frames.
CLIP = {"condition": "cloudy", "every": 50, "max_frames": 4, "progress": False}
SEQUENCES = ("seq1_cloudy1", "seq2_cloudy1", "seq3_cloudy1")


@pytest.fixture(scope="module")
def freiburg(shared_dir: Path) -> Path:
    return shared_dir / "data" / "cold-samples" / "freiburg"


def digests(root: Path) -> dict[str, str]:
    """The SHA-256 of every file under ``root``, by relative path (hidden ones included)."""
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def serial(freiburg: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """The files of the serial render (``--jobs 1``)."""
    out = tmp_path_factory.mktemp("serial")
    assert run_render(RenderRequest(out, places=(freiburg,), **CLIP)) == 0  # type: ignore[arg-type]
    found = digests(out)
    assert {name.split("/")[1] for name in found} == set(SEQUENCES)
    assert len([n for n in found if "/std_cam/" in n]) == 12
    return found


class _Bar(tqdm):
    """The progress bar, saying how far it got when it closed."""

    ended: ClassVar[list[tuple[int, int | None, str]]] = []

    def close(self) -> None:
        if not self.disable:
            _Bar.ended.append((self.n, self.total, str(self.desc)))
        super().close()


def test_two_jobs_write_the_serial_files(freiburg, serial, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setattr(parallel, "tqdm", _Bar)
    _Bar.ended.clear()
    request = RenderRequest(tmp_path, places=(freiburg,), jobs=2, **{**CLIP, "progress": True})  # type: ignore[arg-type]
    assert run_render(request) == 0
    assert digests(tmp_path) == serial
    assert _Bar.ended == [(12, 12, "3 sequences")]  # one bar over every frame
    lines = capsys.readouterr().out.splitlines()
    assert lines == [f"rendered 4 frames into {tmp_path / 'freiburg' / s}" for s in SEQUENCES]


def test_one_sequence_with_jobs_is_rendered_here_with_a_note(tmp_path, capsys) -> None:
    request = RenderRequest(tmp_path, procedural=3, jobs=2, **{**CLIP, "max_frames": 1})  # type: ignore[arg-type]
    assert run_render(request) == 0
    err = capsys.readouterr().err
    assert "one sequence to render: --jobs 2 has nothing to share out" in err
    assert (tmp_path / "twin3" / "seq1_cloudy1" / "twin.json").is_file()


def _dies_once(marker: Path, plan, keep_free, condition: str, run_seed: int):
    """The twin renderer, whose first sequence to take ``marker`` kills its own process
    after its second frame, its temporary folder half written (the pid goes in the marker)."""
    render = twin_renderer(plan, keep_free, condition, run_seed)
    count = [0]

    def dying(pose: Pose, yaw_rate: float) -> bytes:
        jpeg = render(pose, yaw_rate)
        count[0] += 1
        if count[0] == 2:
            taken = marker.with_suffix(".taken")
            try:
                marker.rename(taken)
            except FileNotFoundError:  # another sequence, or the rerun
                return jpeg
            taken.write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
        return jpeg

    return dying


def _hidden(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob(".*"))


def test_a_killed_worker_process_is_one_line_and_nothing_half_done(
    freiburg, tmp_path, capsys
) -> None:
    marker = tmp_path / "kill"
    marker.touch()
    out = tmp_path / "out"
    request = RenderRequest(out, places=(freiburg,), jobs=2, **CLIP)  # type: ignore[arg-type]
    assert run_render(request, renderer=partial(_dies_once, marker)) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "streamplace: a worker process died running the render of freiburg/" in err
    assert "(killed, or out of memory?)" in err
    pid = int(marker.with_suffix(".taken").read_text())
    # what is there: complete sequences, and hidden temporary folders (the dead worker's,
    # and the other's, stopped with the pool), which no render takes for a sequence
    done = [p for p in (out / "freiburg").iterdir() if not p.name.startswith(".")]
    assert all((p / "twin.json").is_file() for p in done)
    assert len(done) < 3
    left = _hidden(out)
    assert all(p.name.endswith(".partial") for p in left)
    killed = [p for p in left if f".{pid}." in p.name]
    assert len(killed) == 1
    # the next write of that sequence removes it once its process is gone (a process
    # killed on a loaded machine may take a moment to be through its exit)
    for _ in range(600):
        if not alive(pid):
            break
        time.sleep(0.1)
    name = killed[0].name.split(".")[1]
    with pytest.warns(StreamplaceWarning, match="removed 1 temporary file"):
        assert remove_stale(killed[0].parent / name) == killed


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """The address of a LocalCluster of two worker processes, one thread each."""
    with local_cluster(2) as local:
        yield local.scheduler_address


@pytest.mark.slow
def test_the_cluster_writes_the_serial_files(freiburg, serial, cluster, tmp_path) -> None:
    request = RenderRequest(tmp_path / "out", places=(freiburg,), scheduler=cluster, **CLIP)  # type: ignore[arg-type]
    assert run_render(request) == 0
    assert digests(tmp_path / "out") == serial


@pytest.mark.slow
def test_a_worker_killed_mid_sequence_is_replaced_and_the_bytes_are_serial(
    freiburg, serial, cluster, tmp_path
) -> None:
    import distributed

    marker = tmp_path / "kill"
    marker.touch()
    out = tmp_path / "out"
    request = RenderRequest(out, places=(freiburg,), scheduler=cluster, **CLIP)  # type: ignore[arg-type]
    assert run_render(request, renderer=partial(_dies_once, marker)) == 0
    assert not marker.exists() and marker.with_suffix(".taken").is_file()  # a worker died
    assert digests(out) == serial  # no partial output: only the serial files
    with distributed.Client(cluster, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=60)  # its nanny started it again


def test_scheduler_with_jobs_is_refused_in_one_line(tmp_path) -> None:
    from click.testing import CliRunner

    from streamplace.cli.twin import render_command

    args = ["--procedural", "3", "--condition", "cloudy", "-o", str(tmp_path)]
    result = CliRunner().invoke(
        render_command, [*args, "--jobs", "2", "--scheduler", "tcp://127.0.0.1:1"]
    )
    assert result.exit_code == 2
    assert result.output == (
        "streamplace: --scheduler runs the work on the cluster's workers: give it "
        "without --jobs 2\n"
    )
    assert list(tmp_path.iterdir()) == []


def test_a_scheduler_nobody_answers_is_one_line(tmp_path, capsys) -> None:
    pytest.importorskip("distributed")
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    out = tmp_path / "out"
    request = RenderRequest(out, procedural=3, scheduler=address, **CLIP)  # type: ignore[arg-type]
    assert run_render(request) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"--scheduler {address}: no Dask scheduler answers there" in err
    assert not out.exists()


def test_without_distributed_the_scheduler_says_what_to_install(
    tmp_path, capsys, monkeypatch
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    request = RenderRequest(tmp_path, procedural=3, scheduler="tcp://127.0.0.1:1", **CLIP)  # type: ignore[arg-type]
    assert run_render(request) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'streamplace[cluster]'" in err


def test_the_command_line_takes_jobs_and_scheduler() -> None:
    ctx = render_command.make_context(
        "render", ["--procedural", "3", "--condition", "night", "-o", "o", "--jobs", "3"]
    )
    assert RenderRequest(**ctx.params).jobs == 3
    code = (
        "import sys, streamplace.cli.twin, streamplace.twin.job, streamplace.twin.parallel; "
        "assert 'distributed' not in sys.modules, 'distributed imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_temporary_of_an_ended_process_not_yet_reaped_is_stale(tmp_path) -> None:
    """A killed worker's pool or nanny may not have waited for it yet: its temporary
    folder is stale all the same."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    os.waitid(os.P_PID, child.pid, os.WEXITED | os.WNOWAIT)  # ended, left unreaped
    try:
        left = tmp_path / f".seq1_cloudy1.{child.pid}.0123abcd.partial"
        left.mkdir()
        assert not alive(child.pid)
        with pytest.warns(StreamplaceWarning, match="removed 1 temporary file"):
            assert remove_stale(tmp_path / "seq1_cloudy1") == [left]
    finally:
        child.wait()
    assert alive(os.getpid())
