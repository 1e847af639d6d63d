"""``streamplace evaluate``: the protocol, the report files, the cache, jobs and bad input."""

from __future__ import annotations

import contextlib
import csv
import json
import re
import signal
import textwrap
from dataclasses import replace
from pathlib import Path

import pytest
from evallab import FAST, RUNS, write_lab, write_log
from processes import Gate

from streamplace.atomic import file_sha256
from streamplace.classifier.modelfile import model_bytes
from streamplace.classifier.training import train_model
from streamplace.cli.evaluate import EvaluateRequest, run_evaluate
from streamplace.errors import ConfigError, StreamplaceWarning, UsageError
from streamplace.evaluate import (
    EvaluateConfig,
    Event,
    TrainedModel,
    evaluate,
    find_runs,
    plan_columns,
)
from streamplace.evaluate.work import fit_run_model, read_run
from streamplace.replay import run_replay


def _pct(value: float | None) -> str:
    return f"{100 * value:.1f}%" if value is not None else "-"


def _markdown_rows(text: str, heading: str) -> dict[str, list[str]]:
    """The rows of the Markdown table under ``heading``: label -> cells."""
    block = text.split(heading, 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in block.splitlines():
        if line.startswith("| ") and not line.startswith("| |"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[cells[0].strip("*")] = cells[1:]
    return rows


def test_protocol_trains_on_each_conditions_first_run(lab_logs) -> None:
    runs, warnings = find_runs(lab_logs)
    assert not warnings
    columns = plan_columns(runs)
    assert [(c.condition, c.train.key) for c in columns] == [
        ("cloudy", "evallab/seq1_cloudy1"),
        ("night", "evallab/seq1_night1"),
    ]
    for column in columns:
        assert {t.key for t in column.tests} == {r.key for r in runs} - {column.train.key}


@pytest.mark.slow
def test_report_files_exist_and_agree(lab_logs, tmp_path) -> None:
    out = tmp_path / "report"
    report = evaluate(lab_logs, out, replace(FAST, plots=True))
    for name in ("report.md", "results.csv", "results.json"):
        assert (out / name).is_file()
    pngs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert pngs == [
        "accuracy-vs-acceptance.png",
        "confusion-train-local-evallab-A-cloudy.png",
        "confusion-train-local-evallab-A-night.png",
        "timeline.png",
    ]
    text = (out / "report.md").read_text()
    for png in pngs:
        assert f"](figures/{png})" in text
    # the logs are twins of a lab with a COLD name: the report says what is rendered
    assert "The images of evallab-A are rendered by the COLD twin" in text
    doc = json.loads((out / "results.json").read_text())
    assert doc["table"]["columns"] == ["evallab-A cloudy", "evallab-A night"]
    # the Markdown table is the JSON's, cell by cell
    md = _markdown_rows(text, "## Local normalization")
    rows = [r for r in doc["table"]["rows"] if r["normalization"] == "local"]
    # softmax x3, filter x3, the thesis's frozen codes x3, kNN x3, 1-NN on pixels x3
    assert len(rows) == 15
    for row in rows:
        assert md[row["label"]] == [_pct(c) for c in row["cells"]] + [_pct(row["mean"])]
    # the CSV too, in long form
    with (out / "results.csv").open() as f:
        lines = list(csv.DictReader(f))
    got = {(r["row"], r["column"]): r["value"] for r in lines}
    for row in rows:
        columns = [*doc["table"]["columns"], "mean"]
        for column, cell in zip(columns, [*row["cells"], row["mean"]], strict=True):
            assert got[(row["key"], column)] == ("" if cell is None else f"{cell:.6f}")
    # a cell is the mean of its test runs, whose figures are the replay's own
    assert len(doc["records"]) == 4
    record = doc["records"][0]
    model = next(
        p
        for p in (out / "cache" / "models").glob("*.safetensors")
        if file_sha256(p) == record["model_sha256"]
    )
    _, figures = run_replay([Path(record["test_log"])], model, FAST.replay_config())
    assert record["streams"] == figures["accuracy"]
    assert record["acceptance"] == figures["acceptance"]
    # the lab's poses are its odometry (no map poses): no map, no localization, and no map
    # ceiling, which the report says
    for r in doc["records"]:
        assert r["localized"] is False and r["map_ceiling"] is None
    block = text.split("### How far the filter is from its best", 1)[1].split("\n\n*")[0]
    best = [line.strip("|").split("|") for line in block.splitlines() if line.startswith("| train")]
    assert len(best) == len(doc["records"])
    assert all(c[6].strip() == "rooms" and c[-1].strip() == "—" for c in best)
    assert report.table.rows[0].cells[0] == pytest.approx(
        sum(
            r["classifiers"]["softmax"]["accuracy"]
            for r in doc["records"]
            if r["column"] == "evallab-A cloudy"
        )
        / 2
    )


@pytest.mark.slow
def test_a_lab_with_map_poses_is_localized_and_reports_its_map_ceiling(tmp_path) -> None:
    logs = write_lab(tmp_path / "mapped", mapped=True)
    out = tmp_path / "report"
    report = evaluate(logs, out, FAST)
    # every run drives the same route: the training map has every test frame's place
    assert report.records
    for r in report.records:
        assert r["localized"] is True
        assert r["map_ceiling"] == {"accuracy": 1.0, "frames": r["labelled"], "maps": ["evallab"]}
    text = (out / "report.md").read_text()
    block = text.split("### How far the filter is from its best", 1)[1].split("\n\n*")[0]
    best = [line.strip("|").split("|") for line in block.splitlines() if line.startswith("| train")]
    assert len(best) == len(report.records)
    assert all(c[6].strip() == "localized" and c[-1].strip() == "100.0%" for c in best)


@pytest.mark.slow
def test_interrupted_evaluate_resumes_without_retraining(lab_logs, tmp_path) -> None:
    out = tmp_path / "report"
    trained: list[str] = []

    def crash_after_first_training(event: Event) -> None:
        if event.kind == "model" and event.source == "trained":
            trained.append(event.text)
            raise KeyboardInterrupt  # as Ctrl-C would, between two units

    with pytest.raises(KeyboardInterrupt):
        evaluate(lab_logs, out, FAST, on_event=crash_after_first_training)
    assert len(trained) == 1
    assert not (out / "report.md").exists()
    events: list[Event] = []
    resumed = evaluate(lab_logs, out, FAST, on_event=events.append)
    assert (resumed.work.models_reused, resumed.work.models_trained) == (1, 1)
    assert resumed.work.tests_run == 4
    assert any(e.source == "cache" and e.kind == "model" for e in events)
    again = evaluate(lab_logs, out, FAST)
    assert (again.work.models_trained, again.work.tests_run) == (0, 0)
    assert (again.work.models_reused, again.work.tests_reused) == (2, 4)
    assert again.table == resumed.table


@pytest.mark.slow
def test_a_changed_setting_is_not_served_from_the_cache(lab_logs, tmp_path) -> None:
    out = tmp_path / "report"
    evaluate(lab_logs, out, FAST)
    other = evaluate(lab_logs, out, replace(FAST, seed=1))
    assert (other.work.models_trained, other.work.models_reused) == (2, 0)
    tests_only = evaluate(lab_logs, out, replace(FAST, threshold=0.6))
    assert (tests_only.work.models_reused, tests_only.work.tests_run) == (2, 4)


def _figures(report) -> tuple[object, list[dict]]:
    drop = ("seconds", "model_seconds", "test_log", "train_log")
    return report.table, [{k: v for k, v in r.items() if k not in drop} for r in report.records]


@pytest.mark.slow
def test_two_jobs_give_the_same_results_as_one(lab_logs, tmp_path) -> None:
    one = evaluate(lab_logs, tmp_path / "one", FAST)
    two = evaluate(lab_logs, tmp_path / "two", replace(FAST, jobs=2))
    assert two.work.models_trained == 2
    assert _figures(one) == _figures(two)


@pytest.mark.slow
def test_a_given_model_is_used_not_trained_again(lab_logs, tmp_path) -> None:
    model = tmp_path / "model.safetensors"
    train_model([lab_logs[0]], model, FAST.train_config("local"))
    report = evaluate(
        lab_logs, tmp_path / "report", FAST, trained=[TrainedModel(lab_logs[0], model)]
    )
    assert (report.work.models_given, report.work.models_trained) == (1, 1)
    mine = [r for r in report.records if r["train_run"] == "evallab/seq1_cloudy1"]
    assert {r["model_sha256"] for r in mine} == {file_sha256(model)}
    assert {r["model_source"] for r in mine} == {"given"}
    other = tmp_path / "other.safetensors"
    slower = FAST.train_config("local")
    train_model([lab_logs[0]], other, replace(slower, dbn=replace(slower.dbn, epochs=(4, 2))))
    with pytest.raises(ConfigError, match="epochs"):
        evaluate(lab_logs, tmp_path / "r2", FAST, trained=[TrainedModel(lab_logs[0], other)])
    with pytest.raises(UsageError, match="no column trains on it"):
        evaluate(lab_logs, tmp_path / "r3", FAST, trained=[TrainedModel(lab_logs[1], model)])


@pytest.mark.slow
def test_a_run_inside_a_shared_log_trains_as_train_does(lab_logs, tmp_path) -> None:
    """A run that shares its log with others is trained by the protocol's own path; on a
    run alone in its log, that path gives the bytes `streamplace train` gives."""
    config = FAST.train_config("local")
    runs, _ = find_runs([lab_logs[0]])
    mine = fit_run_model(read_run(runs[0]), config)
    theirs = tmp_path / "m.safetensors"
    frozen = tmp_path / "m.frozen.safetensors"
    train_model([lab_logs[0]], theirs, config, frozen_output=frozen)
    assert model_bytes(mine.model) == theirs.read_bytes()
    assert model_bytes(mine.frozen) == frozen.read_bytes()
    both = write_log(tmp_path / "both.mcap", [RUNS[0], RUNS[1]])
    night = write_log(tmp_path / "night.mcap", [RUNS[2]])
    split = evaluate([both, night], tmp_path / "r", FAST)
    whole = evaluate(lab_logs, tmp_path / "w", FAST)
    assert split.table == whole.table


@pytest.mark.slow
def test_transductive_features_are_labelled_and_compared(lab_logs, tmp_path) -> None:
    out = tmp_path / "report"
    report = evaluate(lab_logs, out, replace(FAST, features=("train", "all")))
    assert (report.work.dbn_trained, report.work.models_trained) == (1, 4)
    text = (out / "report.md").read_text()
    assert "transductive features" in text.lower()
    assert re.search(r"Transductive features \(local\) change the means by", text)
    delta = report.comparisons["transductive_minus_inductive"]["local"]
    assert set(delta["mean_delta"]) >= {"softmax", "filtered", "smoothed"}


@pytest.mark.slow
def test_command_prints_the_table_and_what_it_reused(lab_logs, tmp_path, capsys) -> None:
    args = dict(epochs=(3, 2), layers=(32, 16), normalizations=("local",), baselines=())
    assert (
        run_evaluate(
            EvaluateRequest(tuple(lab_logs), tmp_path / "r", plots=False, progress=False, **args)
        )
        == 0
    )
    out = capsys.readouterr()
    assert "| softmax, no thr. |" in out.out
    assert "trained 2 model(s)" in out.out
    assert (
        run_evaluate(
            EvaluateRequest(tuple(lab_logs), tmp_path / "r", plots=False, progress=False, **args)
        )
        == 0
    )
    assert "trained 0 model(s); reused 2 from the cache" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("no logs", "give at least one log"),
        ("one run", "has one run only"),
        ("missing log", "no such log"),
        ("unwritable", "cannot write the report here"),
        ("bad normalization", "normalizations must be some of"),
    ],
)
def test_bad_input_is_one_line_and_a_non_zero_exit(
    case, message, lab_logs, tmp_path, capsys
) -> None:
    logs: list[Path] = list(lab_logs)
    report = tmp_path / "report"
    options: dict[str, object] = {"epochs": (3, 2), "layers": (32, 16), "baselines": ()}
    if case == "no logs":
        logs = []
    elif case == "one run":
        logs = [lab_logs[0]]
    elif case == "missing log":
        logs = [*lab_logs, tmp_path / "nope.mcap"]
    elif case == "unwritable":
        (tmp_path / "file").write_text("")
        report = tmp_path / "file" / "report"
    else:
        options["normalizations"] = ("local", "whitened")
    code = run_evaluate(EvaluateRequest(tuple(logs), report, progress=False, **options))
    err = capsys.readouterr().err
    assert code != 0
    assert message in err
    assert err.count("\n") == 1 and err.startswith("streamplace: ")


def test_config_refuses_nonsense() -> None:
    with pytest.raises(ConfigError):
        EvaluateConfig(jobs=0)
    with pytest.raises(ConfigError):
        EvaluateConfig(baselines=("svm",))
    with pytest.raises(ConfigError):
        EvaluateConfig(epochs=(3,))


@pytest.mark.slow
def test_the_demos_call_trains_nothing(lab_logs, tmp_path) -> None:
    """The demo trains its model first, then evaluates its condition with it."""
    model = tmp_path / "model.safetensors"
    train_model([lab_logs[0]], model, FAST.train_config("local"))
    config = replace(FAST, conditions=("cloudy",))
    report = evaluate(lab_logs, tmp_path / "r", config, trained=[TrainedModel(lab_logs[0], model)])
    assert (report.work.models_given, report.work.models_trained) == (1, 0)
    assert report.table.columns == ("evallab-A cloudy",)
    row = report.table.row("train", "local", "smoothed")
    assert row is not None and row.mean is not None
    with pytest.raises(UsageError, match="no training run under sunny"):
        evaluate(lab_logs, tmp_path / "r", replace(FAST, conditions=("sunny",)))


#: ``streamplace evaluate ARGS...`` in a child that stops at the gate once it has cached a
#: trained model (its sidecar written), before it trains the next.
GATED_EVALUATE = textwrap.dedent(
    """
    import sys
    import streamplace.evaluate.cells as cells
    real = cells.write_json
    def gated(path, doc):
        real(path, doc)
        gate()
    cells.write_json = gated
    from streamplace.cli import main
    main(sys.argv[1:])
    """
)


@pytest.mark.slow
def test_ctrl_c_in_the_command_keeps_finished_trainings(lab_logs, tmp_path) -> None:
    out = tmp_path / "report"
    args = ["--epochs", "3,2", "--layers", "32,16", "--normalizations", "local"]
    args += ["--no-fine-tune", "--baselines", "none", "--no-plots", "--no-progress"]
    run = Gate(GATED_EVALUATE, "evaluate", *lab_logs, "-o", out, *args)
    run.reached()  # the first of the two trainings is in the cache; the second not begun
    assert len(list((out / "cache" / "models").glob("*.json"))) == 1
    run.send_signal(signal.SIGINT)
    _, err = run.communicate()
    assert run.returncode == 130, err
    assert "run the same command again to resume" in err
    assert not list(out.rglob("*.partial"))
    resumed = evaluate(lab_logs, out, replace(FAST, baselines=(), fine_tune=None))
    assert (resumed.work.models_reused, resumed.work.models_trained) == (1, 1)


def test_seed_outside_the_range_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="seed must be an integer in"):
        EvaluateConfig(seed=2**40)


def test_epochs_beyond_trains_limit_are_refused_before_any_work(lab_logs, tmp_path) -> None:
    out = tmp_path / "report"
    code = run_evaluate(
        EvaluateRequest(tuple(lab_logs), out, epochs=(99999999999, 1), progress=False)
    )
    assert code == 2
    assert not out.exists()
    with pytest.raises(ConfigError, match="epochs: each count must be from 1 to 100000"):
        EvaluateConfig(epochs=(100_001, 1))


def rare_room_route(frames: int) -> list[int]:
    """The lab's route with its third room (KT) passed in ``frames`` frames."""
    return [0] * 25 + [1] * 20 + [0] * 15 + [2] * frames + [0] * 15


@pytest.mark.slow
@pytest.mark.parametrize("frames", [1, 2, 3, 4, 5])
def test_a_rare_room_in_the_training_run_names_the_baselines_not_fitted(
    lab_logs, tmp_path, frames: int
) -> None:
    """A room of 1 to 5 training frames: the evaluation completes; a baseline that cannot
    be fitted on so few (the SVM's Platt scaling takes 5 folds of every room) is named, with
    its reason, in the records and the report's warnings, and its cells are empty."""
    train = write_log(tmp_path / "rare.mcap", [RUNS[0]], route=rare_room_route(frames))
    config = replace(FAST, conditions=("cloudy",), baselines=("svm-poly2", "knn-l1"))
    said = (
        pytest.warns(StreamplaceWarning, match="KT has a single labelled frame")
        if frames == 1
        else contextlib.nullcontext()
    )
    with said:
        report = evaluate([train, lab_logs[1]], tmp_path / "r", config)
    not_fitted = {r["test_run"]: r["baselines_not_fitted"] for r in report.records}
    reason = f"Platt scaling on 5 folds needs 5 training frames of each room; KT has {frames}"
    if frames < 5:
        assert not_fitted == {"evallab/seq1_cloudy2": {"svm-poly2": reason}}
        svm = report.table.row("train", "local", "svm-poly2")
        assert svm is not None and svm.mean is None
        warning = f"svm-poly2 not fitted on evallab/seq1_cloudy1: {reason}"
        assert warning in report.warnings
        assert warning in (tmp_path / "r" / "report.md").read_text()
    else:  # the control: five frames are enough
        assert not_fitted == {"evallab/seq1_cloudy2": {}}
        svm = report.table.row("train", "local", "svm-poly2")
        assert svm is not None and svm.mean is not None
    knn = report.table.row("train", "local", "knn-l1")
    assert knn is not None and knn.mean is not None


@pytest.mark.parametrize(
    ("conditions", "missing"), [("cloudy,foggy", "foggy"), ("foggy", "foggy"), ("sunny", "sunny")]
)
def test_every_condition_asked_for_has_a_training_run(
    lab_logs, tmp_path, capsys, conditions: str, missing: str
) -> None:
    """A condition with no training run is refused, also beside one that has (it was dropped
    without a word), before any work."""
    out = tmp_path / "r"
    code = run_evaluate(
        EvaluateRequest(
            tuple(lab_logs), out, conditions=tuple(conditions.split(",")), progress=False
        )
    )
    err = capsys.readouterr().err
    assert code == 2
    assert err == (
        f"streamplace: no training run under {missing} among the logs "
        "(their training conditions: cloudy, night)\n"
    )
    assert not out.exists()


def test_a_log_gone_once_the_plan_read_it_is_one_line(lab_logs, tmp_path, monkeypatch):
    import streamplace.evaluate.cells as cells
    from streamplace.errors import RecordingError

    logs = []
    for log in lab_logs:
        logs.append(tmp_path / log.name)
        logs[-1].write_bytes(log.read_bytes())
    gone = logs[1]
    plan = cells.CellWork.run

    def remove_then_run(self: cells.CellWork) -> None:
        gone.unlink()  # the plan has read it; its digest is taken when its tests are due
        plan(self)

    monkeypatch.setattr(cells.CellWork, "run", remove_then_run)
    with pytest.raises(RecordingError) as caught:
        evaluate(logs, tmp_path / "r", FAST)
    assert str(caught.value) == f"{gone}: cannot be read: No such file or directory"
