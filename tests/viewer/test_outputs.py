"""The Rerun outputs of ``replay`` and ``view``: each bad one is refused with one clear line
and a non-zero exit before any frame is replayed; a failed replay leaves no file."""

from __future__ import annotations

import os
import shutil
import socket
import time
from pathlib import Path

import psutil
import pytest
from processes import HANG, alive, rerun_binary, started, wait_for_port
from rrdread import read, rerun_cli

from streamplace.cli.replay import ReplayRequest, run_replay_command
from streamplace.cli.view import ViewRequest, run_view
from streamplace.replay import FrameResult, ReplayConfig, pipeline, run_replay
from streamplace.viewer import RerunOutputs, RerunSink


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def no_replay(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if the replay starts: bad outputs are refused before the first frame."""

    def refuse(*args: object, **kw: object) -> None:
        raise AssertionError("the replay started despite a bad output")

    monkeypatch.setattr(pipeline._Replay, "prepare", refuse)  # the model loaded, the inputs


def one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def replay_with(vlab: tuple[Path, Path], tmp_path: Path, **kw: object) -> int:
    log, model = vlab
    return run_replay_command(
        ReplayRequest(
            (log,),
            model,
            out=tmp_path / "results.mcap",
            progress=False,
            **kw,  # type: ignore[arg-type]
        )
    )


@pytest.mark.parametrize(
    ("target", "message"),
    [
        ("missing/run.rrd", "output folder"),
        ("afile/run.rrd", "output folder"),
        ("adir", "is a folder"),
        ("exists.rrd", "output exists; pass --force"),
    ],
)
@pytest.mark.slow
def test_an_unwritable_rrd_is_refused_before_the_first_frame(
    vlab, tmp_path: Path, capsys, no_replay, target: str, message: str
) -> None:
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    (tmp_path / "exists.rrd").write_bytes(b"old")
    code = replay_with(vlab, tmp_path, rrd=tmp_path / target)
    line = one_line(capsys)
    assert code == 2
    assert line.startswith("streamplace: ") and message in line, line
    assert str(tmp_path / target) in line
    assert not (tmp_path / "results.mcap").exists()
    assert (tmp_path / "exists.rrd").read_bytes() == b"old"


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_a_read_only_folder_is_refused(vlab, tmp_path: Path, capsys, no_replay) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        code = replay_with(vlab, tmp_path, rrd=locked / "run.rrd")
    finally:
        locked.chmod(0o700)
    assert code == 2
    assert "cannot write here" in one_line(capsys)


@pytest.mark.slow
def test_spawn_without_a_display_is_refused(
    vlab, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch, no_replay
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code = replay_with(vlab, tmp_path, spawn=True)
    line = one_line(capsys)
    assert code == 2
    assert "--spawn needs a display" in line and "--rrd" in line


@pytest.mark.slow
def test_an_unreachable_viewer_is_refused(vlab, tmp_path: Path, capsys, no_replay) -> None:
    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"
    started = time.monotonic()
    code = replay_with(vlab, tmp_path, connect=url)
    line = one_line(capsys)
    assert code == 2
    assert f"--connect {url}: no Rerun viewer at 127.0.0.1:" in line
    assert time.monotonic() - started < 10


def test_a_url_that_is_not_rerun_is_refused(vlab, tmp_path: Path, capsys, no_replay) -> None:
    code = replay_with(vlab, tmp_path, connect="http://localhost:9876")
    assert code == 2
    assert "not a Rerun address" in one_line(capsys)


@pytest.mark.slow
def test_view_refuses_bad_outputs_and_inputs(
    replayed, vlab, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    _, results, _ = replayed
    assert run_view(ViewRequest((results,), rrd=tmp_path / "no" / "x.rrd")) == 2
    assert "output folder" in one_line(capsys)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert run_view(ViewRequest((results,), spawn=True)) == 2
    assert "--spawn needs a display" in one_line(capsys)
    assert run_view(ViewRequest((results,))) == 2
    assert "give a Rerun output" in one_line(capsys)
    assert run_view(ViewRequest((vlab[0],), rrd=tmp_path / "x.rrd")) == 2  # a log, not results
    assert "give one results log" in one_line(capsys)
    moved = tmp_path / "results.mcap"
    shutil.copy(results, moved)  # the results without their log beside them
    os.rename(vlab[0], vlab[0].with_suffix(".moved"))
    try:
        assert run_view(ViewRequest((moved,), rrd=tmp_path / "x.rrd")) == 2
        line = one_line(capsys)
        assert "its input log" in line and "is not found" in line
        # given explicitly, the log is found wherever it is
        assert (
            run_view(ViewRequest((vlab[0].with_suffix(".moved"), moved), rrd=tmp_path / "x.rrd"))
            == 0
        )
    finally:
        os.rename(vlab[0].with_suffix(".moved"), vlab[0])
    assert not list(tmp_path.glob(".*partial"))


def test_a_failed_replay_leaves_no_file(vlab, tmp_path: Path) -> None:
    log, model = vlab
    out = tmp_path / "run.rrd"

    class Boom:
        def start(self, info: object) -> None: ...

        def frame(self, result: FrameResult) -> None:
            if result.frame == 50:
                raise KeyboardInterrupt

        def lagged(self, result: object) -> None: ...

        def smoothed(self, result: object) -> None: ...

        def finish(self, summary: object) -> None: ...

    with pytest.raises(KeyboardInterrupt), RerunSink(RerunOutputs(rrd=out)) as sink:
        run_replay([log], model, ReplayConfig(), sinks=[sink, Boom()])
    assert not out.exists()
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
@pytest.mark.parametrize("server", ["binary", "launcher"])
def test_connect_streams_to_a_running_viewer(vlab, tmp_path: Path, capsys, server: str) -> None:
    """A headless Rerun proxy (``rerun --serve-grpc``) takes the stream; --rrd at the same
    time still writes the whole file. The server, started as the viewer binary itself or
    through the ``rerun`` launcher (which starts the binary as its child), ends with the
    test: no process it started is left, and its port is free again."""
    exe = rerun_binary() if server == "binary" else (shutil.which("rerun") or "rerun")
    port = free_port()
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    command = [exe, "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)]
    with started(command, env=env) as run:
        wait_for_port(port)
        tree = run.watch()  # the launcher and the binary it started, or the binary
        assert rerun_binary() in [p.exe() for p in tree], [p.cmdline() for p in tree]
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        rrd = tmp_path / "both.rrd"
        code = replay_with(vlab, tmp_path, connect=url, rrd=rrd, max_frames=30)
        assert code == 0, capsys.readouterr().err
        assert run.popen.poll() is None
        assert rerun_cli("rrd", "verify", str(rrd), cwd=tmp_path).returncode == 0
        assert len(read(rrd).rows["/camera/image"]) == 30
    assert alive(run.watch()) == []
    # no process listens on the port any more (binding it would test more than that: the
    # kernel keeps the dead server's side of the replay's connection for a while)
    assert no_process_listens(port)


def no_process_listens(port: int) -> bool:
    """True once nothing listens on ``port``; False at once if a process holds it there. A
    listening socket that no process holds is the kernel closing an ended server's (its
    files are released before its socket is): it goes without anyone's help, so wait."""
    deadline = time.monotonic() + HANG  # a hang guard, not what decides
    while time.monotonic() < deadline:
        listening = [
            c
            for c in psutil.net_connections("tcp")
            if c.laddr and c.laddr.port == port and c.status == psutil.CONN_LISTEN
        ]
        if any(c.pid is not None for c in listening):
            return False
        if not listening:
            return True
        time.sleep(0.05)
    return False
