"""``streamplace render``'s options and the render request (streamplace.twin.request): one
option per field of RenderRequest, each default taken from the field, so every default has
one home."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import click
import pytest

from streamplace.cli.twin import render_command
from streamplace.twin import RenderRequest

FIELDS = {f.name: f for f in dataclasses.fields(RenderRequest)}


def test_every_option_is_a_field_and_every_field_an_option() -> None:
    options = {p.name for p in render_command.params if isinstance(p, click.Option)}
    options.discard("help")
    assert options == set(FIELDS)


def test_each_default_is_the_fields() -> None:
    """What the command line parses when only the required options are given is the
    request's defaults, field for field."""
    given = ["--condition", "night", "-o", "out", "--procedural", "3"]
    ctx = render_command.make_context("render", given)
    assert RenderRequest(**ctx.params) == RenderRequest(Path("out"), "night", procedural=3)
    required = {p.name for p in render_command.params if getattr(p, "required", False)}
    assert required == {n for n, f in FIELDS.items() if f.default is dataclasses.MISSING}


def test_a_lone_path_is_one_place_and_a_list_a_tuple(tmp_path: Path) -> None:
    one = tmp_path / "places.lst"
    assert RenderRequest(tmp_path, "cloudy", places=one).places == (one,)  # type: ignore[arg-type]
    many = [one, tmp_path / "b.lst"]
    assert RenderRequest(tmp_path, "cloudy", places=many).places == tuple(many)  # type: ignore[arg-type]
    with pytest.raises(dataclasses.FrozenInstanceError):
        RenderRequest(tmp_path, "cloudy", procedural=1).every = 2  # type: ignore[misc]
