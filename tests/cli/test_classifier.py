"""The train and filters commands: lab in the room's identity, a log given twice, an output
checked before the long work, an output that is an input, out-of-range numbers as option
errors, warnings that do not leak out of a command.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from builders import (
    small_model,
    synthetic_rows,
    write_sequence,
)
from click.testing import CliRunner

from streamplace.classifier.modelfile import load_model
from streamplace.classifier.trainingset import read_training_set
from streamplace.cli import TrainRequest, main, run_train
from streamplace.cli.classifier import train_command
from streamplace.console import guarded
from streamplace.errors import RecordingError, StreamplaceWarning
from streamplace.logs.pack import pack

TINY = {"layers": (8,), "epochs": (1,), "progress": False}


def log_of(tmp_path: Path, lab: str, labels: tuple[str, ...] = ("CR-A", "PA-A")) -> Path:
    seq = write_sequence(tmp_path / lab / "seq1_cloudy1", synthetic_rows(12, labels=labels))
    out = tmp_path / f"{lab}.mcap"
    pack([seq], out, progress=False)
    return out


def one_line(err: str, *fragments: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("streamplace: ")
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def model_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return small_model(tmp_path_factory.mktemp("model") / "m.safetensors")


def test_rooms_of_different_labs_are_not_merged(tmp_path: Path, capsys) -> None:
    """Defect: train merged twin3's CR and twin5's CR into one class."""
    a = log_of(tmp_path, "twin3")
    b = log_of(tmp_path, "twin5", ("CR-A", "KT-A"))
    with pytest.raises(RecordingError, match="pass merge_labs to"):
        read_training_set([a, b])
    assert run_train(TrainRequest((a, b), tmp_path / "m.safetensors", **TINY)) == 1
    one_line(capsys.readouterr().err, "twin5", "twin3", "--merge-labs")
    assert not (tmp_path / "m.safetensors").exists()
    merged = read_training_set([a, b], merge_labs=True)
    assert sorted(set(merged.rooms)) == ["CR", "KT", "PA"]
    assert {s.split("/")[0] for s in merged.sequences} == {"twin3", "twin5"}


@pytest.mark.slow
def test_merge_labs_flag(tmp_path: Path) -> None:
    a = log_of(tmp_path, "twin3")
    b = log_of(tmp_path, "twin5", ("CR-A", "KT-A"))
    out = tmp_path / "m.safetensors"
    args = ["train", str(a), str(b), "-o", str(out), "--layers", "8", "--epochs", "1", "--quiet"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 1 and "--merge-labs" in result.output
    result = CliRunner().invoke(main, [*args, "--merge-labs"])
    assert result.exit_code == 0, result.output
    assert load_model(out).labels == ("CR", "KT", "PA")


def test_the_same_log_twice_is_read_once_with_a_word(tmp_path: Path) -> None:
    """Defect: the same log given twice was trained on twice, without a word."""
    a = log_of(tmp_path, "twin3")
    alias = tmp_path / "alias.mcap"
    alias.symlink_to(a)
    with pytest.warns(StreamplaceWarning, match="given twice; reading it once"):
        data = read_training_set([a, alias, a])
    assert data.pixels.shape[0] == 12


@pytest.mark.slow
def test_the_same_log_twice_on_the_command_line(tmp_path: Path, capsys) -> None:
    a = log_of(tmp_path, "twin3")
    assert run_train(TrainRequest((a, a), tmp_path / "m.safetensors", **TINY)) == 0
    err = capsys.readouterr().err
    assert "streamplace: note:" in err and "given twice" in err
    assert "read 12 labelled frames" in err


def test_unwritable_output_is_found_before_reading(
    tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Defect: train found out it could not write its output only after training."""
    import streamplace.classifier.training as training

    def must_not_read(*args: object, **kwargs: object) -> None:
        raise AssertionError("read the logs before checking the output")

    monkeypatch.setattr(training, "read_training_set", must_not_read)
    a = tmp_path / "never-read.mcap"
    a.write_bytes(b"")
    assert run_train(TrainRequest((a,), Path("/proc/version"), force=True, **TINY)) == 2
    one_line(capsys.readouterr().err, "/proc/version", "cannot write here")


def test_train_output_that_is_an_input_is_refused(tmp_path: Path, capsys) -> None:
    """Defect: train a.mcap -o a.mcap --force destroyed its input."""
    a = log_of(tmp_path, "twin3")
    before = a.read_bytes()
    assert run_train(TrainRequest((a,), a, force=True, **TINY)) == 2
    one_line(capsys.readouterr().err, "the output is also an input")
    assert a.read_bytes() == before


@pytest.mark.parametrize(
    "option",
    [
        ["--seed", str(10**30)],
        ["--seed", "-1"],
        ["--epochs", "9" * 30],
        ["--epochs", "0"],
        ["--layers", "9" * 30],
        ["--threads", str(10**20)],
    ],
)
def test_train_numbers_out_of_range_are_option_errors(tmp_path: Path, option: list[str]) -> None:
    """Defect: huge integers for --seed or --epochs gave a traceback."""
    a = tmp_path / "a.mcap"  # never read: the options are refused first
    out = tmp_path / "m.safetensors"
    result = CliRunner().invoke(main, ["train", str(a), "-o", str(out), "--quiet", *option])
    assert result.exit_code == 2, result.output
    assert "Invalid value" in result.output and result.exception is not None
    assert isinstance(result.exception, SystemExit)


def test_filters_huge_scale_is_an_option_error(model_file: Path, tmp_path: Path) -> None:
    """Defect: filters --scale 100000 failed inside OpenCV (2 PB)."""
    out = tmp_path / "f.png"
    result = CliRunner().invoke(
        main, ["filters", str(model_file), "-o", str(out), "--scale", "100000"]
    )
    assert result.exit_code == 2 and "Invalid value" in result.output
    assert not out.exists()


@pytest.mark.slow
def test_warnings_do_not_leak_out_of_a_command(tmp_path: Path) -> None:
    a = log_of(tmp_path, "twin3")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert run_train(TrainRequest((a, a), tmp_path / "m.safetensors", **TINY)) == 0
    assert not [w for w in caught if issubclass(w.category, StreamplaceWarning)]


def test_train_help_lists_every_augmentation_part_and_the_default() -> None:
    """The --augment help is made from the parts the fine-tuning knows, so none is left out
    (occlude was) and the default shown is the config's."""
    from streamplace.classifier.configs import PARTS, AugmentConfig

    result = CliRunner().invoke(main, ["train", "--help"])
    assert result.exit_code == 0
    text = " ".join(result.output.split())
    assert f"none, all, or some of these, comma-separated: {', '.join(PARTS)}" in text
    assert "occlude" in PARTS
    assert f"[default: {','.join(AugmentConfig().parts)}]" in text


@pytest.mark.parametrize(
    ("change", "fragments"),
    [
        (
            {"fine_tune_epochs": 0},
            ("fine-tuning epochs (--fine-tune-epochs) must be 1..100000, got 0",),
        ),
        ({"augment": ("bogus",)}, ("unknown augmentation --augment ['bogus']",)),
        ({"augment": ("shift", "shift")}, ("augmentation --augment repeat",)),
        ({"observation": "bogus"}, ("unknown --observation model 'bogus'; choose from ",)),
        (
            {"fine_tune": False, "augment": ("shift",)},
            ("--augment needs fine-tuning (--fine-tune)",),
        ),
        (
            {"fine_tune": False, "fine_tune_epochs": 5},
            ("streamplace: --fine-tune-epochs needs fine-tuning (--fine-tune)",),
        ),
        (
            {"fine_tune": False, "augment": ("shift",), "fine_tune_epochs": 5},
            ("--augment and --fine-tune-epochs need fine-tuning (--fine-tune)",),
        ),
    ],
)
def test_train_refusals_name_the_flags_of_train(
    tmp_path: Path, capsys, change: dict[str, object], fragments: tuple[str, ...]
) -> None:
    """A config's rule (FineTuneConfig's max_epochs, AugmentConfig's parts, TrainConfig's
    observation) is said with the flag of train that set it, and a rule between options
    names the options given; nothing is trained."""
    a = log_of(tmp_path, "twin3")
    out = tmp_path / "m.safetensors"

    def run() -> int:  # a rule between options refuses the request itself, as invoke says
        return run_train(TrainRequest((a,), out, **TINY, **change))  # type: ignore[arg-type]

    assert guarded(run, train_command) == 2
    line = one_line(capsys.readouterr().err, *fragments)
    assert "max_epochs" not in line and "parts" not in line and "not --no" not in line
    assert not out.exists()


def test_train_config_refuses_an_unknown_observation_model() -> None:
    """Checked when the config is made, not after the training."""
    from streamplace.classifier.configs import TrainConfig
    from streamplace.errors import ConfigError
    from streamplace.temporal.observation import MODELS

    with pytest.raises(ConfigError, match="unknown observation model 'bogus'") as caught:
        TrainConfig(observation="bogus")
    assert caught.value.fields == ("observation",)
    assert all(TrainConfig(observation=name).observation == name for name in MODELS)
