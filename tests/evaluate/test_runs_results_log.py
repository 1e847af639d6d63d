"""A replay's results log where evaluate expects recordings: skipped with a note beside
them (the demo's folder after a demo), called a results log when given alone."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from streamplace.atomic import file_sha256
from streamplace.cli import main
from streamplace.replay import ReplayInfo, ResultsWriter


def write_results_log(path: Path, logs: list[Path]) -> Path:
    """A results log as ``replay -o`` writes one, without frames."""
    with ResultsWriter(path) as writer:
        writer.start(
            ReplayInfo(
                logs=tuple(str(p) for p in logs),
                rooms=("CR-A", "1PO1-A", "KT-A"),
                model_sha256=file_sha256(logs[0]),
                settings={"threshold": 0.55},
                frames=0,
            )
        )
        writer.finish({})
    return path


#: The smallest train: one 8-unit layer, one epoch of each kind.
TINY = ["--layers", "8", "--epochs", "1", "--fine-tune-epochs", "1", "--quiet"]
SMALL = ["--epochs", "3,2", "--layers", "32,16", "--normalizations", "local"]
SMALL += ["--baselines", "none", "--no-fine-tune", "--no-progress", "--no-plots"]


@pytest.mark.slow
def test_a_results_log_among_the_recordings_is_skipped_with_a_note(lab_logs, tmp_path) -> None:
    results = write_results_log(tmp_path / "demo.results.mcap", lab_logs)
    logs = [*lab_logs, results]
    args = ["evaluate", *map(str, logs), "-o", str(tmp_path / "report"), *SMALL]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.stderr
    note = f"warning: {results}: skipping a results log (a replay's output), not a recording\n"
    assert note in result.stderr
    assert result.stderr.count("results log") == 1
    assert "trained 2 model(s)" in result.stdout


def test_a_results_log_alone_is_called_a_results_log(lab_logs, tmp_path) -> None:
    results = write_results_log(tmp_path / "demo.results.mcap", lab_logs)
    args = ["evaluate", str(results), "-o", str(tmp_path / "report"), *SMALL]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 1
    assert result.stderr == (
        f"streamplace: {results}: a results log (a replay's output), not a recording; give "
        "the recordings (packed logs) to evaluate\n"
    )
    assert not (tmp_path / "report").exists()


@pytest.mark.parametrize("beside", [True, False])
def test_train_refuses_a_results_log_among_its_logs(lab_logs, tmp_path, beside: bool) -> None:
    """Defect: train trained on the good log and ignored a results log beside it; alone, it
    said "no labelled frames". Either way it is named as a results log, before any output."""
    results = write_results_log(tmp_path / "demo.results.mcap", lab_logs)
    model = tmp_path / "model.safetensors"
    logs = [str(lab_logs[0]), str(results)] if beside else [str(results)]
    result = CliRunner().invoke(main, ["train", *logs, "-o", str(model), *TINY])
    assert result.exit_code == 1
    assert result.stderr == (
        f"streamplace: {results}: a results log (replay -o), not a recording; train reads "
        "the logs that pack writes\n"
    )
    assert not model.exists()


def test_train_on_the_recording_alone_trains(lab_logs, tmp_path) -> None:
    """The control: the same recording without the results log trains."""
    model = tmp_path / "model.safetensors"
    result = CliRunner().invoke(main, ["train", str(lab_logs[0]), "-o", str(model), *TINY])
    assert result.exit_code == 0, result.stderr
    assert model.is_file()
