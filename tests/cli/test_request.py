"""Errors name fields; the command line names the flags that set them
(:mod:`streamplace.cli.request`, :func:`streamplace.console.flag`)."""

from __future__ import annotations

import pickle
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from streamplace.cli.options import FilePath, output_option
from streamplace.cli.request import Counts, Names, invoke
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
