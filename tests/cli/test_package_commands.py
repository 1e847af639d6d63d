"""The command line's package (streamplace.cli): its docstring and ``__all__`` name every
command the ``streamplace`` group has."""

from __future__ import annotations

import streamplace.cli as cli


def test_every_command_is_in_the_docstring_and_in_all() -> None:
    doc = cli.__doc__ or ""
    for name in cli.main.commands:
        assert f"``{name}``" in doc, name
        assert f"{name}_command" in cli.__all__, name


def test_all_names_only_what_the_package_holds() -> None:
    assert [name for name in cli.__all__ if not hasattr(cli, name)] == []
    assert sorted(cli.__all__) == cli.__all__
