"""The command line's option spellings and defaults: ``-o/--output`` names every command's
primary output (the old long spellings still parse, unshown), and the defaults shown are
the config dataclasses' own."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from streamplace.cli import main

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
        ctx = command.make_context(name, [*args, spelling, "out.x"])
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
    from streamplace.evaluate import EvaluateConfig

    ctx = main.commands["evaluate"].make_context("evaluate", ["x.mcap", "-o", "r"])
    config = EvaluateConfig()
    for name in ("epochs", "layers", "normalizations", "features", "baselines"):
        assert ctx.params[name] == ",".join(map(str, getattr(config, name))), name
    for name in ("threshold", "lag", "seed", "jobs"):
        assert ctx.params[name] == getattr(config, name), name
    assert ctx.params["fine_tune"] == (config.fine_tune is not None)
