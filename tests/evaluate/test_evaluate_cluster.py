"""``evaluate --scheduler``: the units on a Dask cluster's workers (a LocalCluster of two
worker processes on 127.0.0.1), the same report and cache as ``--jobs 1``, a worker killed
mid-unit, and the clusters refused before any work."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from functools import partial
from pathlib import Path
from typing import ClassVar

import pytest
from evallab import FAST
from localcluster import local_cluster
from tqdm import tqdm

import streamplace
import streamplace.evaluate.cells as cells
import streamplace.evaluate.protocol as protocol
from streamplace.atomic import file_sha256
from streamplace.cli.evaluate import EvaluateRequest, run_evaluate
from streamplace.errors import ClusterError, StreamplaceError
from streamplace.evaluate import evaluate
from streamplace.evaluate.work import Done, TrainTask, train_column_model

distributed = pytest.importorskip("distributed")

pytestmark = [
    pytest.mark.slow,
    # a second cluster's HTTP server (bound to 127.0.0.1) takes another port than 8787
    pytest.mark.filterwarnings("ignore:Port 8787 is already in use"),
]

#: A ``dask worker`` of one thread, bound to 127.0.0.1, without a nanny.
WORKER_ARGS = ("--host", "127.0.0.1", "--nthreads", "1", "--no-nanny", "--no-dashboard")
#: What differs between two runs of the same evaluation: times.
TIMES = ("seconds", "model_seconds")


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """The address of a cluster of two worker processes, each with one thread."""
    with local_cluster(2) as local:
        yield local.scheduler_address


@pytest.fixture(scope="module")
def one(lab_logs: list[Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The report folder of the same evaluation with ``--jobs 1``."""
    out = tmp_path_factory.mktemp("cluster-one") / "report"
    evaluate(lab_logs, out, FAST)
    return out


def _results(report_dir: Path) -> dict[str, object]:
    """results.json without its times."""
    doc = json.loads((report_dir / "results.json").read_text())
    doc.pop("seconds", None)
    doc["work"] = {k: v for k, v in doc["work"].items() if not k.endswith("_seconds")}
    doc["records"] = [{k: v for k, v in r.items() if k not in TIMES} for r in doc["records"]]
    return doc


def _cache(report_dir: Path) -> dict[str, str]:
    """Every cache entry (models, frozen twins, test records) by name: its SHA-256, times
    left out of the JSON ones; and no temporary file left."""
    cache = report_dir / "cache"
    assert not list(cache.rglob("*.partial"))
    out = {}
    for path in sorted(cache.rglob("*.safetensors")):
        out[path.relative_to(cache).as_posix()] = file_sha256(path)
    for path in sorted((cache / "tests").glob("*.json")):
        doc = {k: v for k, v in json.loads(path.read_text()).items() if k not in TIMES}
        out[path.relative_to(cache).as_posix()] = json.dumps(doc, sort_keys=True)
    return out


class _Bar(tqdm):
    """The progress bar, saying how far it got when it closed."""

    ended: ClassVar[list[tuple[int, int | None]]] = []

    def close(self) -> None:
        if not self.disable:
            _Bar.ended.append((self.n, self.total))
        super().close()


def test_the_cluster_gives_the_report_and_cache_of_one_job(
    lab_logs, cluster, one, tmp_path, monkeypatch
) -> None:
    monkeypatch.setattr(protocol, "tqdm", _Bar)
    out = tmp_path / "report"
    report = evaluate(lab_logs, out, FAST, cluster=cluster, progress=True)
    assert (report.work.models_trained, report.work.tests_run) == (2, 4)
    assert _results(out) == _results(one)
    assert _cache(out) == _cache(one)  # the same keys, model bytes and records
    assert len([n for n in _cache(out) if n.startswith("models/")]) == 4
    # the progress bar went over every unit (2 models, 4 test runs), run on the workers
    assert _Bar.ended == [(6, 6)]
    text = (out / "report.md").read_text()
    assert f"on the 2 worker(s) of the Dask cluster at {cluster}" in text


def _dies_once(marker: Path, task: TrainTask) -> Done:
    """The training unit, whose first attempt (the one that takes ``marker``) kills its
    own worker process once it has trained, its results in hand."""
    done = train_column_model(task)
    try:
        marker.rename(marker.with_suffix(".taken"))
    except FileNotFoundError:  # the rerun
        return done
    os.kill(os.getpid(), signal.SIGKILL)
    raise AssertionError("not reached")


def test_a_worker_killed_mid_unit_is_replaced_and_the_unit_rerun(
    lab_logs, cluster, one, tmp_path, monkeypatch
) -> None:
    marker = tmp_path / "kill-first-training"
    marker.touch()
    monkeypatch.setattr(cells, "train_column_model", partial(_dies_once, marker))
    out = tmp_path / "report"
    report = evaluate(lab_logs, out, FAST, cluster=cluster)
    assert marker.with_suffix(".taken").exists() and not marker.exists()  # one worker died
    assert report.work.models_trained == 2
    assert _results(out) == _results(one)
    assert _cache(out) == _cache(one)
    with distributed.Client(cluster, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=60)  # its nanny started the worker again


def _always_dies(task: TrainTask) -> Done:
    """A training unit that takes its worker down every time it runs (as the kernel's
    out-of-memory killer would)."""
    os.kill(os.getpid(), signal.SIGKILL)
    raise AssertionError("not reached")


def test_a_unit_that_kills_every_worker_is_refused_in_one_line_naming_it(
    lab_logs, tmp_path, monkeypatch
) -> None:
    import dask

    monkeypatch.setattr(cells, "train_column_model", _always_dies)
    out = tmp_path / "report"
    # the scheduler (in this process) gives up on a unit after its second dead worker
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 1}),
        local_cluster(2) as local,
        pytest.raises(ClusterError) as caught,
    ):
        evaluate(lab_logs, out, FAST, cluster=local.scheduler_address)
    message = str(caught.value)
    assert message.startswith("the training of ")
    assert f"killed the workers of {local.scheduler_address}" in message
    assert "\n" not in message
    assert not list((out / "cache").rglob("*.safetensors"))  # nothing of it was stored


def test_a_log_a_worker_cannot_read_is_one_line_naming_the_log_and_the_worker(
    lab_logs, cluster, tmp_path, monkeypatch
) -> None:
    logs = []
    for log in lab_logs:  # copies: one is removed once this process has read it
        logs.append(tmp_path / log.name)
        logs[-1].write_bytes(log.read_bytes())
    out = tmp_path / "report"
    gone = logs[1]
    digest = cells.CellWork._digest

    def read_here_then_gone(self: cells.CellWork, path: Path) -> str:
        got = digest(self, path)
        if path == gone and gone.exists():
            gone.unlink()  # read here; a worker will not find it
        return got

    monkeypatch.setattr(cells.CellWork, "_digest", read_here_then_gone)
    with pytest.raises(StreamplaceError) as caught:
        evaluate(logs, out, FAST, cluster=cluster)
    message = str(caught.value)
    assert str(gone) in message and "(on worker tcp://127.0.0.1:" in message
    assert "\n" not in message


def test_ctrl_c_leaves_the_cluster_running_and_the_finished_units_cached(
    lab_logs, cluster, one, tmp_path
) -> None:
    out = tmp_path / "report"

    def interrupt_after_first_model(event) -> None:
        if event.kind == "model" and event.source == "trained":
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        evaluate(lab_logs, out, FAST, cluster=cluster, on_event=interrupt_after_first_model)
    with distributed.Client(cluster, set_as_default=False) as client:
        # the second training, queued or running when Ctrl-C came, was cancelled
        assert client.run_on_scheduler(_tasks) == 0
        assert len(client.scheduler_info()["workers"]) == 2
    resumed = evaluate(lab_logs, out, FAST, cluster=cluster)  # the same cluster, still up
    assert (resumed.work.models_reused, resumed.work.models_trained) == (1, 1)
    assert _results(out)["table"] == _results(one)["table"]
    models = {k: v for k, v in _cache(out).items() if k.endswith(".safetensors")}
    assert models == {k: v for k, v in _cache(one).items() if k.endswith(".safetensors")}


def _tasks(dask_scheduler: distributed.Scheduler) -> int:
    """How many tasks the scheduler holds (run there)."""
    return len(dask_scheduler.tasks)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_an_address_nobody_answers_is_one_line(lab_logs, tmp_path, capsys) -> None:
    out = tmp_path / "report"
    address = f"tcp://127.0.0.1:{_closed_port()}"
    code = run_evaluate(EvaluateRequest(tuple(lab_logs), out, scheduler=address, progress=False))
    err = capsys.readouterr().err
    assert code == 1
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"--scheduler {address}: no Dask scheduler answers there" in err
    assert not out.exists()  # refused before the report folder was made


def test_scheduler_and_jobs_together_are_refused(lab_logs, tmp_path, capsys) -> None:
    code = run_evaluate(
        EvaluateRequest(tuple(lab_logs), tmp_path / "r", scheduler="tcp://127.0.0.1:1", jobs=2)
    )
    err = capsys.readouterr().err
    assert code == 2
    assert err == "streamplace: --scheduler runs the work on the cluster's workers: " + (
        "give it without --jobs 2\n"
    )


def test_a_worker_of_another_version_is_refused(lab_logs, cluster, tmp_path, monkeypatch) -> None:
    # the workers are other processes: they report the installed version, not this one
    installed = streamplace.__version__
    monkeypatch.setattr(streamplace, "__version__", "0.0.0+elsewhere")
    out = tmp_path / "report"
    with pytest.raises(ClusterError) as caught:
        evaluate(lab_logs, out, FAST, cluster=cluster)
    message = str(caught.value)
    assert f"runs streamplace {installed}, this is 0.0.0+elsewhere" in message
    assert message.startswith("worker tcp://127.0.0.1:")
    assert not out.exists()


def test_no_workers_and_a_worker_without_streamplace_are_refused(lab_logs, tmp_path) -> None:
    with local_cluster(0) as local:
        address = local.scheduler_address
        with pytest.raises(ClusterError, match="the scheduler has no workers"):
            evaluate(lab_logs, tmp_path / "r", FAST, cluster=address)
        fake = tmp_path / "elsewhere" / "streamplace"
        fake.mkdir(parents=True)
        (fake / "__init__.py").write_text("raise ImportError('not installed here')\n")
        worker = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, *WORKER_ARGS],
            env={**os.environ, "PYTHONPATH": str(fake.parent)},
            cwd=tmp_path,  # not the checkout: `python -m` puts its folder on the path
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            with distributed.Client(address, set_as_default=False) as client:
                client.wait_for_workers(1, timeout=60)
            with pytest.raises(ClusterError, match="cannot run streamplace") as caught:
                evaluate(lab_logs, tmp_path / "r", FAST, cluster=address)
            assert "not installed here" in str(caught.value)
        finally:
            worker.terminate()
            worker.wait(timeout=60)
    assert not (tmp_path / "r").exists()


def test_a_worker_of_two_threads_is_refused(lab_logs, tmp_path) -> None:
    cluster = local_cluster(1, threads=2)
    with cluster, pytest.raises(ClusterError, match="runs 2 threads") as caught:
        evaluate(lab_logs, tmp_path / "r", FAST, cluster=cluster.scheduler_address)
    assert "--nthreads 1" in str(caught.value)
    assert not (tmp_path / "r").exists()


def test_without_distributed_the_scheduler_says_what_to_install(
    lab_logs, tmp_path, monkeypatch
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    with pytest.raises(ClusterError, match=r"pip install 'streamplace\[cluster\]'"):
        evaluate(lab_logs, tmp_path / "r", FAST, cluster="tcp://127.0.0.1:1")
    assert not (tmp_path / "r").exists()


def test_the_demo_and_evaluate_do_not_import_distributed() -> None:
    code = (
        "import sys, streamplace.demo, streamplace.evaluate, streamplace.cli.evaluate; "
        "assert 'distributed' not in sys.modules, 'distributed imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
