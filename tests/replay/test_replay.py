"""``streamplace replay``: streaming, rejection, filtering, outputs and bad input."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from processes import HANG
from replaylab import ROOMS, ROUTE, T0, drive, odometry

from streamplace.classifier.modelfile import (
    load_model,
    model_metadata,
    model_tensors,
    save_model,
    serialize,
)
from streamplace.classifier.scoring import UNKNOWN
from streamplace.cli.replay import ReplayRequest, run_replay_command
from streamplace.logs import SequenceMeta, create_log
from streamplace.replay import Clip, ReplayConfig, ReplayRun, Summary, replay, run_replay
from streamplace.replay.config import transitions_for
from streamplace.temporal import (
    REJECTED_TEMPERATURE_FACTOR,
    forward_backward,
    forward_filter,
    frame_likelihoods,
    likelihood,
    predict,
    update,
)
from streamplace.temporal.observation import HMM


def figures_of(capsys: pytest.CaptureFixture[str], *args: object, **kw: object) -> dict:
    request = ReplayRequest(tuple(args[0]), args[1], as_json=True, progress=False, **kw)  # type: ignore[arg-type]
    code = run_replay_command(request)
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


@pytest.mark.slow
def test_every_frame_is_answered_and_scored(lab, capsys) -> None:
    log, model = lab
    figures = figures_of(capsys, [log], model, smooth=True)
    assert figures["frames"] == 2 * len(ROUTE)
    assert figures["labelled"] == 2 * len(ROUTE)
    acc = figures["accuracy"]
    assert set(acc) == {"per_frame", "accepted", "filtered", "lagged", "smoothed", "viterbi"}
    assert 0.0 < figures["acceptance"] <= 1.0
    assert all(0.0 <= v <= 1.0 for v in acc.values())
    # the rooms are learnable: far above the 3-room chance level
    assert acc["per_frame"] > 0.6
    changes = figures["room_changes_per_100_frames"]
    assert changes["truth"] == pytest.approx(100 * 2 * 4 / (2 * len(ROUTE)))
    confusion = np.array(figures["confusion"]["per_frame"])
    assert confusion.sum() == 2 * len(ROUTE)
    assert confusion.shape == (len(ROOMS) + 1, len(ROOMS) + 1)


@pytest.mark.slow
def test_batched_and_frame_by_frame_replays_are_identical(lab, tmp_path, capsys) -> None:
    log, model = lab
    a = figures_of(capsys, [log], model, smooth=True, batch=1, out=tmp_path / "a.mcap")
    b = figures_of(capsys, [log], model, smooth=True, batch=32, out=tmp_path / "b.mcap")
    c = figures_of(capsys, [log], model, smooth=True, batch=7, out=tmp_path / "c.mcap")
    assert a == b == c
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "c.mcap").read_bytes()


def test_two_replays_give_identical_json_and_bytes(lab, tmp_path, capsys) -> None:
    log, model = lab
    a = figures_of(capsys, [log], model, smooth=True, out=tmp_path / "a.mcap")
    b = figures_of(capsys, [log], model, smooth=True, out=tmp_path / "b.mcap")
    assert a == b
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


def test_results_log_aligns_with_the_input_and_names_model_and_settings(lab, tmp_path) -> None:
    log, model = lab
    out = tmp_path / "results.mcap"
    _, figures = run_replay([log], model, ReplayConfig(smooth=True), out=out)
    with out.open("rb") as f:
        reader = make_reader(f)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        f.seek(0)
        messages = list(make_reader(f).iter_messages(log_time_order=False))
    results = meta["streamplace.results"]
    assert json.loads(results["rooms"]) == list(load_model(model).labels)
    assert len(results["model_sha256"]) == 64
    settings = json.loads(results["settings"])
    assert settings["threshold"] == 0.55
    cal = load_model(model).calibration
    assert cal is not None
    fit = cal.observation  # the observation model train fitted, with its own T and b
    used = (fit.temperature, fit.prior_exponent) if fit else (cal.temperature, cal.prior_exponent)
    assert (settings["temperature_used"], settings["prior_exponent_used"]) == used
    by_topic: dict[str, list] = {}
    for _, channel, message in messages:
        by_topic.setdefault(channel.topic, []).append(message)
    n = 2 * len(ROUTE)
    for topic in ("/place/posterior", "/place/decision", "/place/belief", "/place/lagged"):
        assert len(by_topic[topic]) == n, topic
    assert len(by_topic["/place/smoothed"]) == n
    times = sorted(m.log_time for m in by_topic["/place/belief"])
    from streamplace.logs import iter_frames

    assert times == sorted(f.log_time_ns for f in iter_frames(log))
    decisions = [json.loads(m.data) for m in by_topic["/place/decision"]]
    accuracy = np.mean([d["decision"] == d["truth"] for d in decisions])
    assert accuracy == pytest.approx(figures["accuracy"]["per_frame"])


def test_results_log_passes_rerun_mcap_check(lab, tmp_path) -> None:
    log, model = lab
    out = tmp_path / "results.mcap"
    run_replay([log], model, ReplayConfig(smooth=True), out=out)
    exe = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
    check = subprocess.run(
        [exe, "mcap", "check", str(out)],
        capture_output=True,
        text=True,
        env={**os.environ, "RERUN_ANALYTICS": "0"},
        timeout=HANG,
        check=False,
    )
    assert check.returncode == 0, check.stderr
    assert "/place/belief" in check.stdout


def test_belief_resets_at_each_drive(lab) -> None:
    log, model = lab
    seen: list = []

    class Keep(Summary):
        def frame(self, result) -> None:  # type: ignore[no-untyped-def]
            super().frame(result)
            seen.append(result)

    replay([log], model, [Keep()])
    starts = [r.frame for r in seen if r.new_drive]
    assert starts == [0, len(ROUTE)]
    assert seen[len(ROUTE)].gap_s == 0.0
    assert all(r.gap_s == pytest.approx(0.204) for r in seen[1 : len(ROUTE)])


def test_clip_in_seconds_and_max_frames(lab, capsys) -> None:
    log, model = lab
    # 2 s to 4 s of the log: frames 10..19 of the first drive (0.204 s apart)
    figures = figures_of(capsys, [log], model, start=2.0, end=4.0)
    assert figures["frames"] == 10
    assert figures_of(capsys, [log], model, max_frames=7)["frames"] == 7


def test_rate_paces_by_message_time_without_changing_results(lab) -> None:
    log, model = lab
    now = [100.0]
    waits: list[float] = []

    def sleep(seconds: float) -> None:
        waits.append(seconds)
        now[0] += seconds

    summary = Summary()
    config = ReplayConfig(rate=4.0)
    paced = ReplayRun(sleep=sleep, clock=lambda: now[0])
    replay([log], model, [summary], config, Clip(max_frames=12), run=paced)
    # 11 intervals of 0.204 s at 4x: each frame waits 0.051 s of a clock that nothing else moves
    assert waits == pytest.approx([0.204 / 4] * 11)
    fast = Summary()
    replay([log], model, [fast], ReplayConfig(), Clip(max_frames=12))
    assert summary.figures() == fast.figures()


def test_rejected_frames_are_weak_evidence(lab) -> None:
    log, model = lab
    results: list = []

    class Keep(Summary):
        def frame(self, result) -> None:  # type: ignore[no-untyped-def]
            results.append(result)

    # a threshold of 1.0 rejects every frame: each is still evidence, tempered
    # REJECTED_TEMPERATURE_FACTOR times more than an accepted one (the plain HMM here, whose
    # belief is the room state itself)
    config = ReplayConfig(threshold=1.0, observation=HMM())
    replay([log], model, [Keep()], config, Clip(max_frames=20))
    assert not any(r.accepted for r in results)
    assert all(r.accepted_decision == UNKNOWN for r in results)
    beliefs = np.array([r.belief for r in results])
    assert np.allclose(beliefs.sum(axis=1), 1.0)
    trans, lik = transitions_for(load_model(model), config)
    assert lik.rejected_factor == REJECTED_TEMPERATURE_FACTOR  # as train calibrated it
    hot = lik.temperature * REJECTED_TEMPERATURE_FACTOR

    def evidence(r):  # type: ignore[no-untyped-def]
        return likelihood(r.posterior, trans.prior, hot, lik.prior_exponent)

    assert np.allclose(beliefs[0], update(trans.prior, evidence(results[0])))
    moved = 0
    for before, after, r in zip(beliefs, beliefs[1:], results[1:], strict=False):
        predicted = predict(before, trans.at(r.gap_s, r.moved_m))
        assert np.allclose(after, update(predicted, evidence(r)))
        moved += not np.allclose(after, predicted, atol=1e-6)
    assert moved > 0  # the evidence moved the belief: not a prediction only


def test_log_without_labels_replays_without_scores(tmp_path, lab, capsys) -> None:
    _, model = lab
    log = tmp_path / "bare.mcap"
    with create_log(log) as writer:
        for k, start in enumerate((T0, T0 + 10**12)):
            name = f"seq2_cloudy{k + 1}"
            meta = SequenceMeta("COLD twin", "saarbruecken", name, "cloudy", "A", "t")
            frames = [f._replace(label=None) for f in drive(5 + k, start)]
            writer.add_sequence(meta, frames, odometry(start, len(frames)))
    figures = figures_of(capsys, [log], model)
    assert figures["frames"] == 2 * len(ROUTE)
    assert figures["labelled"] == 0
    assert "accuracy" not in figures
    # the drives are told apart by the log's sequence metadata: the belief resets between
    starts: list[int] = []

    class Keep(Summary):
        def frame(self, result) -> None:  # type: ignore[no-untyped-def]
            if result.new_drive:
                starts.append(result.frame)

    replay([log], model, [Keep()])
    assert starts == [0, len(ROUTE)]


# ---------------------------------------------------------------------- bad input


def run_bad(args: list, capsys, **kw) -> tuple[int, str]:
    code = run_replay_command(ReplayRequest(tuple(args[0]), args[1], progress=False, **kw))
    return code, capsys.readouterr().err


def test_truncated_log_replays_complete_frames_then_says_so(lab, tmp_path, capsys) -> None:
    log, model = lab
    cut = tmp_path / "cut.mcap"
    data = log.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    code = run_replay_command(ReplayRequest((cut,), model, as_json=True, progress=False))
    out = capsys.readouterr()
    assert code == 0
    figures = json.loads(out.out)
    assert 0 < figures["frames"] < 2 * len(ROUTE)
    assert figures["truncated"] == [str(cut)]
    assert f"{cut}: truncated log" in out.err
    assert f"replayed its {figures['frames']} complete frames" in out.err


def test_corrupt_jpeg_is_skipped_counted_and_predicted(lab, tmp_path, capsys) -> None:
    _, model = lab
    log = tmp_path / "corrupt.mcap"
    frames = list(drive(6, T0))
    frames[10] = frames[10]._replace(jpeg=b"\xff\xd8\xff\xe0garbage\xff\xd9")
    with create_log(log) as writer:
        meta = SequenceMeta("COLD twin", "saarbruecken", "seq2_cloudy1", "cloudy", "A", "t")
        writer.add_sequence(meta, frames, odometry(T0, len(frames)))
    code = run_replay_command(ReplayRequest((log,), model, as_json=True, progress=False))
    out = capsys.readouterr()
    assert code == 0
    assert json.loads(out.out)["skipped"] == 1
    assert json.loads(out.out)["frames"] == len(frames)
    warnings = [line for line in out.err.splitlines() if "skipped" in line]
    assert len(warnings) == 1 and f"{log}: frame 10: skipped" in warnings[0]


def test_log_with_no_frames(lab, tmp_path, capsys) -> None:
    _, model = lab
    log = tmp_path / "empty.mcap"
    with create_log(log):
        pass
    code, err = run_bad([[log], model], capsys)
    assert code == 1
    assert err.strip() == f"streamplace: {log}: no frames to replay"


def test_model_of_other_rooms(lab, tmp_path, capsys) -> None:
    log, model = lab
    other = load_model(model)
    from dataclasses import replace

    renamed = replace(other, labels=("LAB", "RL", "TR"), calibration=None)
    path = tmp_path / "other.safetensors"
    save_model(renamed, path)
    code, err = run_bad([[log], path], capsys, transitions="stay")
    assert code == 2
    assert err.count("\n") == 1 and "none of the model's rooms" in err and str(log) in err


def test_version_one_model_needs_stay_transitions(lab, tmp_path, capsys) -> None:
    log, model = lab
    from dataclasses import replace

    old = replace(load_model(model), calibration=None)
    path = tmp_path / "old.safetensors"
    v1 = {k: model_metadata(old)[k] for k in ("format", "config", "labels")}
    path.write_bytes(serialize(model_tensors(old), {**v1, "format_version": "1"}))
    assert load_model(path).calibration is None
    code, err = run_bad([[log], path], capsys)
    assert code == 2 and "pass --transitions stay" in err
    code, err = run_bad([[log], path], capsys, transitions="stay", max_frames=5)
    assert code == 0, err


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"threshold": 1.5}, "{threshold} must be in [0, 1]"),
        ({"transitions": "stay", "stay": 0.0}, "{stay} must be in (0, 1]"),
        ({"lag": -1.0}, "{lag} must be"),
        ({"rate": 0.0}, "{rate} must be positive"),
        ({"temperature": float("nan")}, "{temperature} must be positive"),
        ({"prior_exponent": 1.5}, "{prior_exponent} must be in [0, 1]"),
        ({"prior_exponent": float("nan")}, "{prior_exponent} must be in [0, 1]"),
        ({"start": float("nan")}, "{start} must be a finite number"),
        ({"start": 5.0, "end": 2.0}, "{end} (2.0) must be after {start} (5.0)"),
        ({"max_frames": 0}, "{max_frames} must be at least 1"),
        ({"batch": 0}, "{batch} must be at least 1"),
    ],
)
def test_bad_option_values(lab, capsys, settings, message) -> None:
    """The message names the setting's option, from the run function as from the command
    line (the library itself names the field)."""
    from click.testing import CliRunner

    from streamplace.cli.replay import replay_command

    log, model = lab
    code, err = run_bad([[log], model], capsys, **settings)
    named = message.replace("{", "--").replace("}", "").replace("_", "-")
    assert code == 2
    assert err.count("\n") == 1 and named in err
    flags = [f"--{k.replace('_', '-')}" for k in settings]
    args = [str(x) for k, v in zip(flags, settings.values(), strict=True) for x in (k, v)]
    result = CliRunner().invoke(replay_command, [str(log), "--model", str(model), *args])
    shown = message.replace("{", "--").replace("}", "").replace("_", "-")
    assert result.exit_code == 2
    assert result.output.startswith(f"streamplace: {shown}"), result.output


def test_missing_log_and_model(lab, tmp_path, capsys) -> None:
    log, model = lab
    code, err = run_bad([[tmp_path / "nope.mcap"], model], capsys)
    assert code == 1 and f"{tmp_path / 'nope.mcap'}: no such log file" in err
    code, err = run_bad([[log], tmp_path / "nope.safetensors"], capsys)
    assert code == 1 and "no such model file" in err


def test_existing_output_is_refused_before_any_frame(lab, tmp_path, capsys) -> None:
    log, model = lab
    out = tmp_path / "r.mcap"
    out.write_bytes(b"keep me")
    code, err = run_bad([[log], model], capsys, out=out)
    assert code == 2 and "output exists" in err
    assert out.read_bytes() == b"keep me"


def test_filtered_lagged_and_smoothed_answers_follow_the_equations(lab) -> None:
    """Rebuilt from the per-frame posteriors with the temporal package's batch functions:
    the filter is eq. 2.7, the smoother forward-backward, the lag its windowed version."""
    log, model = lab
    frames: list = []
    lagged: dict[int, np.ndarray] = {}
    smoothed: dict[int, np.ndarray] = {}

    class Keep(Summary):
        def frame(self, result) -> None:  # type: ignore[no-untyped-def]
            frames.append(result)

        def lagged(self, result) -> None:  # type: ignore[no-untyped-def]
            lagged[result.frame] = result.belief

        def smoothed(self, result) -> None:  # type: ignore[no-untyped-def]
            for i, b in zip(result.indices, result.beliefs, strict=True):
                smoothed[int(i)] = b

    config = ReplayConfig(smooth=True, lag=0.0, observation=HMM())  # eq. 2.7 as it is
    replay([log], model, [Keep()], config)
    trans, settings = transitions_for(load_model(model), config)
    t, b = settings.temperature, settings.prior_exponent
    for start in (0, len(ROUTE)):
        drive_frames = frames[start : start + len(ROUTE)]
        # every frame is evidence, a rejected one tempered more
        post = np.array([r.posterior for r in drive_frames])
        lik, seen = frame_likelihoods(
            post, trans.prior, t, b, config.threshold, settings.rejected_factor
        )
        mats = np.array([trans.at(r.gap_s, r.moved_m) for r in drive_frames[1:]])
        filtered = forward_filter(lik, mats, trans.prior, seen)
        marginals = forward_backward(lik, mats, trans.prior, seen)
        for k, r in enumerate(drive_frames):
            assert np.allclose(r.belief, filtered[k], atol=1e-9)
            assert np.allclose(lagged[r.frame], filtered[k], atol=1e-9)  # lag 0: the filter
            assert np.allclose(smoothed[r.frame], marginals[k], atol=1e-9)


def test_explicit_temperature_and_prior_exponent_override_the_models(lab) -> None:
    _, model = lab
    loaded = load_model(model)
    assert loaded.calibration is not None
    _, stored = transitions_for(loaded, ReplayConfig(observation=HMM()))
    assert stored[:2] == (loaded.calibration.temperature, loaded.calibration.prior_exponent)
    fit = loaded.calibration.observation
    assert fit is not None  # the default: the fitted observation model, its own T and b
    _, default = transitions_for(loaded, ReplayConfig())
    assert default[:3] == (fit.temperature, fit.prior_exponent, fit.model())
    assert default.rejected_factor == loaded.calibration.rejected_temperature_factor
    _, given = transitions_for(loaded, ReplayConfig(temperature=3.0, prior_exponent=0.0))
    assert given[:2] == (3.0, 0.0)
    # the override changes the filter's answers, not the classifier's
    _, a = run_replay([lab[0]], model, ReplayConfig(prior_exponent=0.0, temperature=16.0))
    _, b = run_replay([lab[0]], model, ReplayConfig(prior_exponent=1.0, temperature=16.0))
    assert a["accuracy"]["per_frame"] == b["accuracy"]["per_frame"]
    assert a["accuracy"]["filtered"] != b["accuracy"]["filtered"]


def test_progress_bar_has_the_position_the_total_and_the_rate(lab, capsys) -> None:
    log, model = lab
    assert run_replay_command(ReplayRequest((log,), model, progress=True)) == 0
    err = capsys.readouterr().err
    n = 2 * len(ROUTE)
    assert f"{n}/{n}" in err
    assert "frame/s" in err
    # --max-frames caps the total
    assert run_replay_command(ReplayRequest((log,), model, progress=True, max_frames=7)) == 0
    assert "7/7" in capsys.readouterr().err


def test_repeated_message_times_replay(lab, tmp_path) -> None:
    # COLD does not promise unique capture times: two frames at one time, and two 100 ns
    # apart (closer than a float of seconds since 1970 can tell), replay frame by frame
    from replaylab import T0, drive, odometry

    from streamplace.logs import SequenceMeta, create_log

    _, model = lab
    frames = list(drive(2, T0))
    frames[5] = frames[5]._replace(stamp_ns=frames[4].stamp_ns)
    frames[9] = frames[9]._replace(stamp_ns=frames[8].stamp_ns + 100)
    log = tmp_path / "repeated.mcap"
    with create_log(log) as writer:
        meta = SequenceMeta("COLD twin", "saarbruecken", "seq1_cloudy2", "cloudy", "A", "test")
        writer.add_sequence(meta, frames, odometry(T0, len(frames)))
    _, figures = run_replay([log], model, ReplayConfig(smooth=True))
    assert figures["frames"] == len(frames)


def test_stay_without_stay_transitions_is_refused(lab, tmp_path) -> None:
    from click.testing import CliRunner

    from streamplace.cli.replay import replay_command

    log, model = lab
    out = tmp_path / "r.mcap"
    args = [str(log), "--model", str(model), "-o", str(out), "--no-progress"]
    result = CliRunner().invoke(replay_command, [*args, "--stay", "0.5"])
    assert result.exit_code == 2
    assert "--stay has no effect without --transitions stay" in result.output
    assert "Traceback" not in result.output
    assert not out.exists()
    result = CliRunner().invoke(replay_command, [*args, "--stay", "0.5", "--transitions", "stay"])
    assert result.exit_code == 0, result.output
    assert out.is_file()


def test_the_transition_kinds_and_the_option_defaults_have_one_home() -> None:
    """--transitions (replay's and check's) offers replay.config.TRANSITIONS; --jobs,
    --odometry and --observation default to their homes' values (Parallel's,
    ReplayConfig's, ReplayRequest's)."""
    from typing import get_args

    import click

    from streamplace.cli.check import check_command
    from streamplace.cli.replay import replay_command
    from streamplace.replay import Parallel
    from streamplace.replay.config import TRANSITIONS, TransitionKind

    assert TRANSITIONS == get_args(TransitionKind) == ("learned", "stay")
    for command in (replay_command, check_command):
        option = next(p for p in command.params if p.name == "transitions")
        assert tuple(option.type.choices) == TRANSITIONS  # type: ignore[attr-defined]
    ctx = click.Context(replay_command)
    defaults = {p.name: p.get_default(ctx) for p in replay_command.params}
    assert defaults["jobs"] == Parallel().jobs
    assert defaults["odometry"] == ReplayConfig().odometry
    assert defaults["observation"] == ReplayRequest.__dataclass_fields__["observation"].default
