"""The command line's option spellings and defaults: ``-o/--output`` names every command's
primary output (the old long spellings still parse, unshown), and the defaults shown are
the config dataclasses' own."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from click.testing import CliRunner

from streamplace.classifier.configs import DBNConfig, TrainConfig
from streamplace.cli import (
    CheckRequest,
    DemoRequest,
    EvaluateRequest,
    ExportRequest,
    FiltersRequest,
    InfoRequest,
    PackRequest,
    RenderRequest,
    TrainRequest,
    ViewRequest,
    main,
)

#: command -> (its primary output's parameter, the old spelling kept as an alias)
OUTPUTS = {
    "pack": ("output", None),
    "train": ("output", None),
    "filters": ("output", None),
    "evaluate": ("report_dir", None),
    "render": ("out", "--out"),
    "replay": ("out", "--out"),
    "view": ("rrd", "--rrd"),
}


@pytest.mark.parametrize("name", sorted(OUTPUTS))
def test_every_primary_output_is_dash_o_output(name: str) -> None:
    command = main.commands[name]
    param, alias = OUTPUTS[name]
    (option,) = [p for p in command.params if p.name == param]
    assert option.opts[:2] == ["-o", "--output"]
    shown = CliRunner().invoke(main, [name, "--help"], terminal_width=200).output
    assert "-o, --output" in shown
    if alias is not None:
        assert alias not in shown.split("-o, --output")[1].splitlines()[0]


@pytest.mark.parametrize(
    ("name", "args"),
    [
        ("render", ["--condition", "cloudy"]),
        ("replay", ["x.mcap", "--model", "m.safetensors"]),
        ("view", ["x.mcap"]),
    ],
)
def test_old_spelling_still_parses(name: str, args: list[str]) -> None:
    param, alias = OUTPUTS[name]
    assert alias is not None
    command = main.commands[name]
    for spelling in ("-o", "--output", alias):
        ctx = command.make_context(name, [*args, spelling, "out.x"])  # (the alias warns)
        assert ctx.params[param] == Path("out.x")


def test_a_missing_output_names_the_one_spelling() -> None:
    result = CliRunner().invoke(main, ["render", "--condition", "cloudy"])
    assert result.exit_code == 2
    assert "Missing option '-o' / '--output'." in result.output


def test_replay_defaults_are_replay_configs() -> None:
    from streamplace.replay import ReplayConfig

    ctx = main.commands["replay"].make_context("replay", ["x.mcap", "--model", "m"])
    config = ReplayConfig()
    for name in ("threshold", "transitions", "stay", "lag", "batch", "odometry"):
        assert ctx.params[name] == getattr(config, name), name
    # no --image-topic: a log's camera topic (the config's), or a recording's only one
    assert ctx.params["image_topic"] is None


def test_evaluate_defaults_are_evaluate_configs() -> None:
    """The defaults reach the request typed, as the config holds them (no text between)."""
    from streamplace.evaluate import EvaluateConfig

    ctx = main.commands["evaluate"].make_context("evaluate", ["x.mcap", "-o", "r"])
    config = EvaluateConfig()
    for name in ("epochs", "layers", "normalizations", "features", "baselines"):
        assert ctx.params[name] == getattr(config, name), name
    for name in ("threshold", "lag", "seed", "jobs", "plots"):
        assert ctx.params[name] == getattr(config, name), name
    assert ctx.params["fine_tune"] == (config.fine_tune is not None)
    assert EvaluateRequest(**ctx.params).config() == config


def test_train_defaults_are_the_library_configs() -> None:
    ctx = main.commands["train"].make_context("train", ["x.mcap", "-o", "m"])
    ctx.params.pop("threads")  # process set-up, made by the callback
    request = TrainRequest(**ctx.params)
    assert request == TrainRequest((Path("x.mcap"),), Path("m"))
    assert request.config() == TrainConfig()


def test_the_shared_defaults_have_one_home() -> None:
    """The thesis's epochs and stack, and the smoother's lag, are DBNConfig's and
    ReplayConfig's; evaluate, the demo and train take them from there."""
    from streamplace.demo import DemoConfig
    from streamplace.evaluate import EvaluateConfig
    from streamplace.replay import ReplayConfig

    assert EvaluateConfig().epochs == DemoConfig().epochs == DBNConfig().epochs == (300, 100)
    assert EvaluateConfig().layers == DBNConfig().layers
    assert EvaluateConfig().lag == DemoConfig().lag == ReplayConfig().lag


@pytest.mark.parametrize(
    ("name", "request_type", "set_up"),
    [
        ("train", TrainRequest, {"threads"}),
        ("evaluate", EvaluateRequest, set()),
        ("pack", PackRequest, set()),
        ("info", InfoRequest, set()),
        ("export", ExportRequest, set()),
        ("check", CheckRequest, set()),
        ("view", ViewRequest, set()),
        ("filters", FiltersRequest, set()),
        ("demo", DemoRequest, set()),
        ("render", RenderRequest, set()),
    ],
)
def test_a_request_has_a_field_per_option(name: str, request_type: type, set_up: set[str]) -> None:
    """Each option is the request's field of its name, but process set-up (torch's
    threads); a request may have more fields, with defaults (pack's progress)."""
    options = {p.name for p in main.commands[name].params} - {"help"}
    names = {f.name for f in dataclasses.fields(request_type)}
    assert options - set_up <= names
    assert not set_up & names


@pytest.mark.parametrize(
    ("name", "args"),
    [("render", ["--procedural", "3", "--condition", "cloudy"]), ("view", ["x.mcap"])],
)
def test_an_old_spelling_warns_once_naming_the_new(
    name: str, args: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    """As rerun-sdk warns of a renamed argument: the old spelling works, with one line."""
    param, alias = OUTPUTS[name]
    command = main.commands[name]
    ctx = command.make_context(name, [*args, alias, "out.x"])
    assert ctx.params[param] == Path("out.x")
    assert capsys.readouterr().err == (
        f"streamplace: warning: {alias} is deprecated; use -o/--output\n"
    )
    command.make_context(name, [*args, "-o", "out.x"])
    assert capsys.readouterr().err == ""


def test_an_old_spelling_beside_the_new_is_refused() -> None:
    result = CliRunner().invoke(main, ["view", "x.mcap", "-o", "a.rrd", "--rrd", "b.rrd"])
    assert result.exit_code == 2
    assert "--rrd is the old spelling of -o/--output: give the output once" in result.output


def test_evaluate_flags_default_to_the_requests_defaults() -> None:
    ctx = main.commands["evaluate"].make_context("evaluate", ["x.mcap", "-o", "r"])
    request = EvaluateRequest((Path("x.mcap"),), Path("r"))
    assert ctx.params["fine_tune"] is request.fine_tune
    assert ctx.params["plots"] is request.plots


@pytest.mark.parametrize("name", ["pack", "train", "replay"])
def test_recording_options_show_the_import_configs_defaults(name: str) -> None:
    """--time and --sequence are None unless given (the config decides), and their help
    shows ImportConfig's defaults, read from there."""
    from streamplace.bags.importer import ImportConfig

    result = CliRunner().invoke(main, [name, "--help"], terminal_width=200)
    assert result.exit_code == 0, result.output
    lines = {line.split()[0]: line for line in result.output.splitlines() if line.strip()}
    assert lines["--time"].endswith(f"[default: {ImportConfig().time}]")
    assert lines["--sequence"].endswith(f"[default: {ImportConfig().sequence}]")
    ctx = main.commands[name].make_context(name, ["--help"], resilient_parsing=True)
    assert ctx.params["time"] is None and ctx.params["sequence"] is None
