"""Fixtures of the viewer tests: the lab (a log and a model) and its replay to .rrd."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from builders import small_config
from viewerlab import T0, write_log

from streamplace.classifier.configs import DBNConfig
from streamplace.classifier.training import train_model


@pytest.fixture(scope="session")
def vlab(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(a test log of two drives with a skipped frame and a gap, a model)."""
    root = tmp_path_factory.mktemp("viewer-lab")
    train = write_log(root / "train.mcap", [("seq1_cloudy1", 1, T0, None, None)])
    test = write_log(
        root / "test.mcap",
        [
            ("seq1_cloudy2", 2, T0 + 3_600 * 10**9, 40, None),
            ("seq1_cloudy3", 3, T0 + 7_200 * 10**9, None, 60),
        ],
    )
    model = root / "model.safetensors"
    train_model([train], model, small_config(DBNConfig(layers=(32, 16), epochs=(5, 5), seed=0)))
    return test, model


@pytest.fixture(scope="session")
def replayed(
    vlab: tuple[Path, Path], tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, Path, dict[str, object]]:
    """The lab replayed with --smooth into (an .rrd, a results log, the --json figures)."""
    from streamplace.cli.replay import ReplayRequest, run_replay_command

    log, model = vlab
    root = tmp_path_factory.mktemp("viewer-replay")
    rrd, out, figures = root / "run.rrd", root / "results.mcap", root / "figures.json"
    import contextlib
    import io

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = run_replay_command(
            ReplayRequest(
                (log,), model, out=out, rrd=rrd, as_json=True, progress=False, smooth=True
            )
        )
    assert code == 0
    figures.write_text(buffer.getvalue())
    return rrd, out, json.loads(buffer.getvalue())
