"""Errors name fields; the command line names the flags that set them
(:mod:`streamplace.cli.request`, :func:`streamplace.console.flag`)."""

from __future__ import annotations

import pickle
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from streamplace.cli.options import FilePath, output_option
from streamplace.cli.request import Counts, Names, Parts, invoke
from streamplace.console import guarded
from streamplace.errors import ConfigError, StreamplaceError, UsageError


def test_an_error_names_its_fields_by_name_outside_a_command() -> None:
    error = ConfigError("{rooms_out} takes one log; {as_json} too", "rooms_out", "as_json")
    assert str(error) == "rooms_out takes one log; as_json too"
    assert error.named(str.upper) == "ROOMS_OUT takes one log; AS_JSON too"


def test_an_error_without_fields_is_its_message() -> None:
    assert str(UsageError("x.mcap: not a log {not_a_field}")) == "x.mcap: not a log {not_a_field}"


def test_fields_survive_pickling() -> None:
    """A worker's error reaches the client through pickle (Dask)."""
    error = ConfigError("{threshold} must be in [0, 1], got 2", "threshold")
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is ConfigError
    assert back.fields == ("threshold",)
    assert str(back) == "threshold must be in [0, 1], got 2"


def _command(error: StreamplaceError) -> click.Command:
    @click.command()
    @click.argument("logs", nargs=-1, type=FilePath())
    @output_option("--out", name="out", type=FilePath())
    @click.option("--rooms-out", type=FilePath())
    @click.option("--json", "as_json", is_flag=True)
    @click.option("--fine-tune/--no-fine-tune", default=True)
    def command(**options: object) -> None:
        def body() -> int:
            raise error

        raise SystemExit(guarded(body))

    return command


@pytest.mark.parametrize(
    ("field", "flag"),
    [
        ("out", "--output"),  # the shown long spelling, not the hidden old one
        ("rooms_out", "--rooms-out"),
        ("as_json", "--json"),
        ("fine_tune", "--fine-tune"),
        ("logs", "LOGS"),
        ("no_such_option", "no_such_option"),
    ],
)
def test_the_command_line_names_the_flag(field: str, flag: str) -> None:
    error = ConfigError(f"{{{field}}} is wrong", field)
    result = CliRunner().invoke(_command(error), [])
    assert result.exit_code == 2
    assert result.output.strip() == f"streamplace: {flag} is wrong"


def test_invoke_refuses_a_request_in_one_line(tmp_path: Path) -> None:
    """A rule the request checks is one line naming the flag, before any run."""
    runs: list[object] = []

    class Request:
        def __init__(self, scale: int) -> None:
            if scale > 8:
                raise ConfigError(f"{{scale}} {scale} is more than 8", "scale")
            self.scale = scale

    @click.command()
    @click.option("--scale", type=int)
    def command(**options: object) -> None:
        invoke(lambda request: runs.append(request) or 0, Request, options)

    result = CliRunner().invoke(command, ["--scale", "9"])
    assert (result.exit_code, result.output) == (2, "streamplace: --scale 9 is more than 8\n")
    assert runs == []
    assert CliRunner().invoke(command, ["--scale", "3"]).exit_code == 0
    assert len(runs) == 1


def test_counts_and_names_parse_lists() -> None:
    @click.command()
    @click.option("--epochs", type=Counts(500))
    @click.option("--baselines", type=Names(("svm", "knn"), empty=True))
    def command(epochs: tuple[int, ...], baselines: tuple[str, ...]) -> None:
        click.echo(f"{epochs} {baselines}")

    run = CliRunner().invoke
    assert run(command, ["--epochs", "3,2", "--baselines", "knn"]).output == "(3, 2) ('knn',)\n"
    assert run(command, ["--baselines", "none"]).output == "None ()\n"
    assert "each number must be from 1 to 500" in run(command, ["--epochs", "0"]).output
    assert "svm2: not one of svm, knn" in run(command, ["--baselines", "svm2"]).output
    assert run(command, ["--baselines", ","]).exit_code == 2


def test_a_config_error_is_a_value_error_too() -> None:
    """A caller that caught ValueError around a config keeps doing so."""
    from streamplace.classifier.configs import DBNConfig

    with pytest.raises(ValueError, match="epochs gives 1 count"):
        DBNConfig(layers=(8, 4), epochs=(1,))
    assert issubclass(ConfigError, UsageError) and ConfigError("x").exit_code == 2


def test_a_run_function_names_its_commands_flags_when_called_directly(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``run_*`` is the tested interface: outside click it says what its command line
    says (``guarded(body, command)``), not the field names."""
    command = _command(ConfigError("x"))

    def body() -> int:
        raise ConfigError("{rooms_out} and {as_json} and {logs}", "rooms_out", "as_json", "logs")

    assert guarded(body, command) == 2
    assert capsys.readouterr().err == "streamplace: --rooms-out and --json and LOGS\n"
    assert guarded(body) == 2  # no command: the fields' own names
    assert capsys.readouterr().err == "streamplace: rooms_out and as_json and logs\n"


def test_parts_parse_as_train_takes_them() -> None:
    @click.command()
    @click.option("--augment", type=Parts())
    def command(augment: tuple[str, ...] | None) -> None:
        click.echo(f"{augment}")

    run = CliRunner().invoke
    assert run(command, ["--augment", "noise,shift"]).output == "('shift', 'noise')\n"
    assert run(command, ["--augment", "none"]).output == "()\n"
    assert run(command, []).output == "None\n"
    refused = run(command, ["--augment", "blur"])
    assert refused.exit_code == 2
    assert "Invalid value for '--augment': --augment takes none, all or parts" in refused.output


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (
            ["--epochs", "1", "--layers", "8,4"],
            "streamplace: --epochs gives 1 count(s) for 2 layer(s); give one epoch count per layer",
        ),
        (["--normalizations", "pca"], "streamplace: --normalizations must be some of local, "),
        (["--baselines", "svm9"], "streamplace: unknown --baselines svm9; choose from "),
        (["--features", "some"], "streamplace: --features must be train, all or both, got some"),
        (["--jobs", "0"], "streamplace: --jobs must be at least 1, got 0"),
        (["--no-fine-tune", "--augment", "all"], "streamplace: --augment needs fine-tuning"),
    ],
)
def test_evaluate_refuses_a_setting_in_one_line_naming_its_flag(
    tmp_path: Path, args: list[str], line: str
) -> None:
    """The rules are the configs' (DBNConfig's for the stack, as train's), checked before
    any log is read: the log given does not exist."""
    from streamplace.cli import main

    out = tmp_path / "r"
    result = CliRunner().invoke(
        main, ["evaluate", str(tmp_path / "none.mcap"), "-o", str(out), *args]
    )
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(line) and result.stderr.count("\n") == 1, result.stderr
    assert not out.exists()


def test_renamed_writes_the_requests_field_names() -> None:
    from streamplace.cli.request import renamed

    error = ConfigError("epochs ({max_epochs}) and {patience} bad", "max_epochs", "patience")
    out = renamed(error, {"max_epochs": "fine_tune_epochs", "parts": "augment"})
    assert type(out) is ConfigError
    assert out.fields == ("fine_tune_epochs", "patience")
    assert str(out) == "epochs (fine_tune_epochs) and patience bad"
    assert str(renamed(UsageError("plain"), {"parts": "augment"})) == "plain"


@pytest.mark.parametrize(
    ("change", "line"),
    [
        ({"augment": ("bogus",)}, "streamplace: unknown augmentation --augment ['bogus']"),
        (
            {"fine_tune": False, "augment": ("all",)},
            "streamplace: --augment needs fine-tuning (--fine-tune)",
        ),
    ],
)
def test_run_evaluate_names_evaluates_flags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], change: dict[str, object], line: str
) -> None:
    """AugmentConfig's parts are the request's augment: a refusal says --augment; the log
    given does not exist (refused before any is read)."""
    from streamplace.cli.evaluate import EvaluateRequest, evaluate_command, run_evaluate

    def run() -> int:  # a rule between options refuses the request itself, as invoke says
        logs = (tmp_path / "none.mcap",)
        return run_evaluate(EvaluateRequest(logs, tmp_path / "r", **change))  # type: ignore[arg-type]

    assert guarded(run, evaluate_command) == 2
    err = capsys.readouterr().err
    assert err.startswith(line) and err.count("\n") == 1, err
