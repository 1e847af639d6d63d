"""Fine-tuning ends by early stopping even when nothing can be held out, and shows how far
it is.

``train --fine-tune-epochs 100000`` (the largest count allowed) on a 40-frame log trained
for many minutes: a log of fewer than 100 labelled frames holds no frames out, and without
held-out frames fine-tuning ran exactly ``max_epochs`` epochs, patience never consulted.
Now the training frames themselves end it by early stopping (an epoch better only when
their cross-entropy falls by more than ``MIN_IMPROVEMENT``), the report says how many
epochs ran, and the progress bar counts to the epoch by which patience ends the run.

No test here decides by time: the epochs are counted (an optimizer step counter stops a
run that goes on far past what early stopping allows, so the old behaviour fails at once
instead of after minutes)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch
from builders import synthetic_rows, write_sequence
from click.testing import CliRunner

from streamplace.classifier.calibrate import label_indices
from streamplace.classifier.configs import (
    MIN_HELD_FRAMES,
    AugmentConfig,
    DBNConfig,
    FineTuneConfig,
    TrainConfig,
)
from streamplace.classifier.dbn import train_dbn
from streamplace.classifier.finetune import LabelledImages, fine_tune
from streamplace.classifier.model import fit_head
from streamplace.classifier.modelfile import load_model
from streamplace.classifier.training import train_model
from streamplace.classifier.trainingset import read_training_set
from streamplace.cli import main

MOST = 100_000  # the largest --fine-tune-epochs
SMALL = ["--layers", "8", "--epochs", "1"]
#: Far more optimizer steps than early stopping takes here (2 steps an epoch, 40 frames),
#: far fewer than MOST epochs: a run that ignores patience is stopped at this many.
STEP_GUARD = 20_000


class RanOnError(Exception):
    """Fine-tuning went on far past where patience should have ended it."""


@pytest.fixture(autouse=True)
def step_guard(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[int]]:
    steps = [0]
    real = torch.optim.Adam.step

    def counted(self: torch.optim.Adam, *args: object, **kwargs: object) -> object:
        steps[0] += 1
        if steps[0] > STEP_GUARD:
            raise RanOnError(f"more than {STEP_GUARD} fine-tuning steps")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", counted)
    before = torch.get_num_threads()
    yield steps
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def tiny_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from streamplace.logs.pack import pack

    root = tmp_path_factory.mktemp("tiny")
    seq = write_sequence(root / "freiburg" / "seq1_cloudy1", synthetic_rows(40))
    log = root / "run.mcap"
    pack([seq], log, progress=False)
    return log


@pytest.mark.slow
def test_the_most_epochs_on_a_tiny_log_end_by_patience_on_the_training_frames(
    tmp_path: Path, tiny_log: Path, step_guard: list[int]
) -> None:
    tune = FineTuneConfig(max_epochs=MOST)
    config = TrainConfig(dbn=DBNConfig(layers=(8,), epochs=(1,)), fine_tune=tune)
    report = train_model([tiny_log], tmp_path / "m.safetensors", config)
    assert report.frames == 40 < MIN_HELD_FRAMES  # nothing held out
    assert report.calibration is not None and report.calibration.held_out == 0
    (run,) = report.fine_tuning
    assert run.stopped_by == "training"
    assert run.kept >= 1 and run.epochs_run == run.kept + tune.patience  # patience ended it
    assert report.fine_tune_epochs_run == run.epochs_run < MOST // 100
    assert 2 * run.epochs_run == step_guard[0]  # 40 frames: two steps an epoch
    # the model says what it kept
    training = load_model(report.output).training
    assert training is not None and training.fine_tune is not None
    assert training.fine_tune.max_epochs == run.kept


def test_the_command_line_shows_the_fine_tuning_and_says_what_ended_it(
    tmp_path: Path, tiny_log: Path
) -> None:
    out = tmp_path / "m.safetensors"
    args = ["train", str(tiny_log), "-o", str(out), *SMALL, "--fine-tune-epochs", str(MOST)]
    result = CliRunner().invoke(main, [*args, "--progress"])  # stderr is no TTY here
    assert result.exit_code == 0, result.stderr
    line = next(s for s in result.stdout.splitlines() if s.startswith("head: "))
    m = re.search(
        r"fine-tuned (\d+) epochs \(early stopping on the training frames, none held out; "
        r"(\d+) epochs run in all\)",
        line,
    )
    assert m is not None, line
    kept, ran = int(m[1]), int(m[2])
    assert ran == kept + FineTuneConfig().patience < MOST // 100
    # the bar: shown, and counting to the epoch patience would end at, not to 100000
    bars = [s for s in re.split(r"[\r\n]", result.stderr) if s.startswith("fine-tuning:")]
    assert bars, result.stderr
    totals = {int(t) for t in re.findall(r"\| *\d+/(\d+) \[", "\n".join(bars))}
    # (the first render, at 0, is there by construction; later ones as tqdm's clock allows,
    # and their postfix names the maximum: only the counts are compared)
    assert totals and max(totals) <= ran and MOST not in totals


@pytest.mark.parametrize("flags", [["--quiet"], [], ["--progress", "--quiet"]])
def test_control_quiet_shows_no_bar_and_a_small_count_is_the_most_that_runs(
    tmp_path: Path, tiny_log: Path, step_guard: list[int], flags: list[str]
) -> None:
    """No bar with --quiet, nor by default when stderr is not a terminal (a log of it piped
    to a file is not full of bars)."""
    out = tmp_path / "m.safetensors"
    args = ["train", str(tiny_log), "-o", str(out), *SMALL, "--fine-tune-epochs", "3"]
    result = CliRunner().invoke(main, [*args, *flags])
    assert result.exit_code == 0, result.stderr
    assert "fine-tuning:" not in result.stderr and "RBM 768" not in result.stderr
    line = next(s for s in result.stdout.splitlines() if s.startswith("head: "))
    m = re.search(r"fine-tuned (\d+) epochs", line)
    assert m is not None, line
    assert 1 <= int(m[1]) <= 3
    assert step_guard[0] <= 2 * 3


@pytest.fixture(scope="module")
def stack(tiny_log: Path):
    data = read_training_set([tiny_log])
    dbn, _ = train_dbn(data.pixels, DBNConfig(layers=(8,), epochs=(1,)))
    labels = tuple(sorted(set(data.rooms)))
    frozen = fit_head(dbn, data.pixels, list(data.rooms))
    return frozen, LabelledImages(data.pixels, label_indices(data.rooms, labels))


def test_with_nothing_held_out_the_training_frames_decide_and_report_each_epoch(stack) -> None:
    from streamplace.classifier.finetune import MIN_IMPROVEMENT

    frozen, frames = stack
    seen: list[tuple[int, float | None]] = []
    tuned = fine_tune(
        frozen,
        frames,
        FineTuneConfig(max_epochs=MOST, patience=3),
        AugmentConfig(),
        on_epoch=lambda epoch, value: seen.append((epoch, value)),
    )
    run = tuned.run
    assert run.stopped_by == "training" and run.epochs_run == run.kept + 3 < MOST
    assert [e for e, _ in seen] == list(range(run.epochs_run))
    curve = [v for _, v in seen]
    assert all(v is not None for v in curve)
    assert tuple(curve) == tuned.training_loss and tuned.held_out_loss == ()
    # the kept epoch is the last to beat every earlier one by more than MIN_IMPROVEMENT
    best = np.inf
    kept = 0
    for k, v in enumerate(tuned.training_loss):
        if v < best - MIN_IMPROVEMENT:
            best, kept = v, k + 1
    assert kept == run.kept


def test_control_a_refit_runs_exactly_the_epochs_it_is_given(stack, step_guard) -> None:
    frozen, frames = stack
    tuned = fine_tune(
        frozen,
        frames,
        FineTuneConfig(max_epochs=MOST, patience=1),
        AugmentConfig(parts=()),
        epochs=7,
    )
    assert tuned.epochs == 7 and tuned.held_out_loss == ()
    assert step_guard[0] == 2 * 7


def test_the_help_says_how_fine_tuning_ends() -> None:
    result = CliRunner().invoke(main, ["train", "--help"])
    assert result.exit_code == 0
    text = " ".join(result.stdout.split())
    tune = FineTuneConfig()
    assert (
        f"Early stopping ends it sooner: after {tune.patience} epochs without a lower "
        "cross-entropy on the held-out frames (on the training frames themselves when the logs "
        f"are too small to hold any out: fewer than {MIN_HELD_FRAMES} labelled frames)"
    ) in text
    assert f"[default: {tune.max_epochs}]" in text
