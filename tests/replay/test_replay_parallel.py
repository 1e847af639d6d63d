"""``replay --jobs N`` and ``--scheduler``: a batch replay in parallel gives the serial
replay's ``--json``, summary table, results-log bytes, warnings and ``.rrd`` rows, in the
order the logs are given; the frame budget over all logs as serial; refusals in one line.

Worker processes start slowly (each imports torch), so each ``--jobs 2`` replay here does
as much as it can at once; the cluster's workers stay up between its replays."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from collections.abc import Iterator
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any

import pytest
from localcluster import local_cluster
from processes import HANG
from replaylab import ROUTE, T0, as_command, drive, odometry, write_log
from rrdread import read

from streamplace.cli.process import setup_torch
from streamplace.cli.replay import ReplayRequest
from streamplace.errors import RecordingError
from streamplace.logs import SequenceMeta, create_log
from streamplace.replay import LogInput, Parallel, ReplayConfig, ReplayRun, run_replay

CORRUPT_JPEG = b"\xff\xd8\xff\xe0garbage\xff\xd9"
#: Each log's frames: the lab's two drives, one, two.
FRAMES = (2 * len(ROUTE), len(ROUTE), 2 * len(ROUTE))

pytestmark = [
    pytest.mark.slow,
    pytest.mark.filterwarnings("ignore:Port 8787 is already in use"),
]


@pytest.fixture(scope="module")
def logs(lab: tuple[Path, Path], tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Three logs: the lab's two drives; one drive with two corrupt frames (warnings); two
    short drives."""
    test, _ = lab
    root = tmp_path_factory.mktemp("parallel")
    frames = list(drive(7, T0))
    for k in (5, 40):
        frames[k] = frames[k]._replace(jpeg=CORRUPT_JPEG)
    damaged = root / "damaged.mcap"
    with create_log(damaged) as writer:
        meta = SequenceMeta("COLD twin", "saarbruecken", "seq2_cloudy1", "cloudy", "A", "test")
        writer.add_sequence(meta, frames, odometry(T0, len(frames)))
    drives = [("seq3_night1", 8, T0), ("seq3_night2", 9, T0 + 10**12)]
    short = write_log(root / "short.mcap", drives)
    return [test, damaged, short]


def replayed(logs: list[Path], model: Path, **kw: Any) -> tuple[int, str, list[str]]:
    """Exit code, stdout and the ``streamplace:`` lines of one replay (the CLI's function)."""
    setup_torch()  # as the command runs: subnormals flushed, here as on the workers
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        request = ReplayRequest(tuple(logs), model, progress=False, smooth=True, **kw)
        code = as_command(request)
    lines = [x for x in err.getvalue().splitlines() if x.startswith("streamplace:")]
    return code, out.getvalue(), lines


def skipped(lines: list[str]) -> list[str]:
    return [x for x in lines if ": skipped: " in x]


def test_jobs_2_gives_the_serial_json_results_log_and_rrd(lab, logs, tmp_path) -> None:
    _, model = lab
    got = {}
    for jobs in (1, 2):
        out, rrd = tmp_path / f"{jobs}.mcap", tmp_path / f"{jobs}.rrd"
        code, text, lines = replayed(logs, model, as_json=True, out=out, rrd=rrd, jobs=jobs)
        got[jobs] = (code, text, lines, out.read_bytes(), read(rrd))
    code, text, lines, results, serial = got[1]
    assert code == 0 and len(results) > 10_000
    assert got[2][:4] == got[1][:4]  # exit, --json, warning lines, results-log bytes
    figures = json.loads(text)
    assert figures["frames"] == sum(FRAMES) and figures["skipped"] == 2
    assert [x.split(": skipped: ")[0] for x in skipped(lines)] == [
        f"streamplace: warning: {logs[1]}: frame {k}" for k in (5, 40)
    ]
    jobs = got[2][4]  # the Rerun rows: every entity, frame by frame, images included
    assert serial.rows and set(jobs.rows) == set(serial.rows)
    for entity, rows in serial.rows.items():
        assert jobs.rows[entity] == rows, entity
    assert (jobs.static, jobs.recording_ids) == (serial.static, serial.recording_ids)
    images = [e for e in serial.rows if "image" in e]
    assert images and serial.frames(images[0]) == list(range(sum(FRAMES)))


def test_another_order_gives_the_serial_table_of_that_order(lab, logs, tmp_path) -> None:
    _, model = lab
    got = {}
    for order in ([0, 1, 2], [2, 0, 1]):
        for jobs in (1, 2) if order[0] == 2 else (1,):
            out = tmp_path / f"{order[0]}-{jobs}.mcap"
            ran = replayed([logs[k] for k in order], model, out=out, jobs=jobs)
            got[order[0], jobs] = (*ran, out.read_bytes())
    assert got[2, 2] == got[2, 1]
    code, table, lines, results = got[2, 1]
    assert code == 0 and table.startswith(f"{sum(FRAMES)} frames, 2 skipped")
    assert len(skipped(lines)) == 2
    assert results != got[0, 1][3]  # the order is the replay's: the frames numbered anew


def test_a_rate_with_jobs_is_refused_in_one_line(lab, logs) -> None:
    _, model = lab
    for kw in ({"jobs": 2, "rate": 1.0}, {"scheduler": "tcp://127.0.0.1:9", "rate": 1.0}):
        code, text, lines = replayed(logs, model, **kw)
        assert code == 2 and not text
        assert len(lines) == 1 and "--rate" in lines[0], lines
    code, _, lines = replayed(logs, model, jobs=0)
    assert code == 2 and lines == ["streamplace: --jobs must be at least 1, got 0"]
    code, _, lines = replayed(logs, model, jobs=2, scheduler="tcp://127.0.0.1:9")
    assert code == 2 and len(lines) == 1 and "without --jobs 2" in lines[0]


def test_the_default_install_imports_no_distributed() -> None:
    code = (
        "import sys, streamplace.replay, streamplace.cli, streamplace.cli.replay, "
        "streamplace.demo; assert 'distributed' not in sys.modules, 'imported'"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=HANG, check=False
    )
    assert done.returncode == 0, done.stderr


# ---------------------------------------------------------------------- on a Dask cluster


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """The address of a local cluster of two worker processes, each with one thread."""
    with local_cluster(2) as local:
        yield local.scheduler_address


def both(
    logs: list[Path], model: Path, tmp_path: Path, address: str, **kw: Any
) -> tuple[int, str, list[str], bytes | None]:
    """The same replay serial and on the cluster: the same exit, output, lines and bytes
    (an error's line says the worker it was met on)."""
    got = {}
    for name, where in (("serial", None), ("cluster", address)):
        out = tmp_path / f"{name}.mcap"
        out.unlink(missing_ok=True)
        code, text, lines = replayed(logs, model, as_json=True, out=out, scheduler=where, **kw)
        got[name] = (code, text, lines, out.read_bytes() if out.exists() else None)
    code, text, lines, results = got["cluster"]
    if code != 0:
        assert lines[-1].startswith(got["serial"][2][-1] + " (on worker tcp://127.0.0.1:")
        lines = [*lines[:-1], got["serial"][2][-1]]
    assert (code, text, lines, results) == got["serial"]
    return got["serial"]


def test_the_cluster_gives_the_serial_outputs(lab, logs, cluster, tmp_path) -> None:
    """Every log, a frame budget ending inside the second log (read again with it), at its
    last frame and one frame into the third; a log refused in the middle."""
    _, model = lab
    code, text, lines, results = both(logs, model, tmp_path, cluster)
    assert code == 0 and json.loads(text)["frames"] == sum(FRAMES) and results
    assert len(skipped(lines)) == 2
    for budget in (FRAMES[0] + 50, FRAMES[0] + FRAMES[1], FRAMES[0] + FRAMES[1] + 1):
        code, text, _, _ = both(logs, model, tmp_path, cluster, max_frames=budget)
        assert code == 0 and json.loads(text)["frames"] == budget
    bad = write_log_of(tmp_path / "undecodable.mcap")
    code, text, lines, results = both([logs[0], bad, logs[2]], model, tmp_path, cluster)
    assert code == 1 and not text and results is None
    assert lines[-1].startswith(f"streamplace: {bad}: none of the ")
    # the cluster still runs: a log a worker cannot read names the log and the worker
    path = write_log(tmp_path / "gone.mcap", [("seq1_cloudy2", 2, T0)])
    opened = LogInput(path)  # read here; then gone before any worker reads it
    path.unlink()
    with pytest.raises(RecordingError) as caught:
        run_replay([opened], model, ReplayConfig(), run=ReplayRun(Parallel(scheduler=cluster)))
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ") and "on worker tcp://127.0.0.1:" in message


def write_log_of(path: Path) -> Path:
    """A log of which no frame decodes."""
    frames = [f._replace(jpeg=CORRUPT_JPEG) for f in list(drive(3, T0))[:20]]
    with create_log(path) as writer:
        meta = SequenceMeta("COLD twin", "saarbruecken", "seq4_cloudy1", "cloudy", "A", "test")
        writer.add_sequence(meta, frames, odometry(T0, len(frames)))
    return path
