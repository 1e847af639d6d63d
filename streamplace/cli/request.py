"""Each command's options as one typed request.

A command is three layers, each with one job:

1. **click** parses the command line into typed values: paths, numbers, and the types
   below for lists (:class:`Counts` ``"256,128"`` -> ``(256, 128)``, :class:`Names`
   ``"local,zca"`` -> ``("local", "zca")``, :class:`Parts` ``"all"`` -> every variation).
   Its parameter names are the request's field names, so no layer renames a value; a
   default is the request's own (:class:`~streamplace.cli.options.FieldDefault`), which
   takes it from the library config that uses it, so each default has one home.
2. The **request**, a frozen dataclass (``TrainRequest``, ``ReplayRequest``, ...), holds
   those values. Each rule about them is checked once, where it lives: a rule of the library's
   (an epoch count per layer, a threshold in [0, 1]) in the library config the request
   builds, a rule between options (``--augment`` needs fine-tuning) in the request's
   ``__post_init__``. Either raises the package's error naming *fields*
   (:class:`~streamplace.errors.StreamplaceError`), never flags. Process set-up (torch's
   threads) is the callback's, before :func:`invoke`, and is no field.
3. The **run** function (``run_train(request)``) calls the library with it, prints what it
   returns, and maps an error to one line and an exit code
   (``guarded(body, train_command)``: :func:`~streamplace.console.guarded` writes each
   field the error names as the flag of that command that sets it,
   :func:`~streamplace.console.flag`, also when the run function is called directly).

:func:`invoke` joins them in a command's callback; the run functions are the tested
interface (a test builds a request and calls ``run_*``, or runs the command line), and say
what the command line says.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from typing import Any, NoReturn, TypeVar

import click

from streamplace.console import flag, guarded
from streamplace.errors import ConfigError, StreamplaceError

R = TypeVar("R")
E = TypeVar("E", bound=StreamplaceError)


def invoke(
    run: Callable[[R], int], request: Callable[..., R], options: Mapping[str, Any]
) -> NoReturn:
    """A command's callback: ``run(request(**options))``, exiting with its code. A request
    the options make refused (a rule between options) is one line naming the flags, as an
    error of the run is."""
    sys.exit(guarded(lambda: run(request(**options))))


def renamed(error: E, names: Mapping[str, str]) -> E:
    """``error`` (a library config's) as the request that built the config names its
    fields: each field ``names`` maps (a config's ``max_epochs``) becomes the request's
    (``fine_tune_epochs``), in the message and in the fields it lists, so that the command
    line writes the flag that set it. The same type and message otherwise; raise it
    ``from`` the original."""
    message = error.message
    for old, new in names.items():
        if old in error.fields:
            message = message.replace("{" + old + "}", "{" + new + "}")
    return type(error)(message, *(names.get(f, f) for f in error.fields))


class Counts(click.ParamType):  # type: ignore[type-arg]  # generic only from click 8.2
    """Comma-separated whole numbers, each from 1 to ``most`` (e.g. ``256,128``)."""

    name = "N[,N...]"

    def __init__(self, most: int) -> None:
        self.most = most

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> tuple[int, ...]:
        if isinstance(value, tuple):
            return value
        text = str(value)
        parts = text.split(",")
        if not all(p.strip().isascii() and p.strip().isdigit() for p in parts):
            self.fail(f"{text!r} is not comma-separated whole numbers", param, ctx)
        numbers = tuple(int(p) for p in parts)
        if any(not 1 <= n <= self.most for n in numbers):
            self.fail(f"{text!r}: each number must be from 1 to {self.most}", param, ctx)
        return numbers


class Names(click.ParamType):  # type: ignore[type-arg]  # generic only from click 8.2
    """Comma-separated names (``local,zca``), at least one; each from ``choices`` when
    given. ``none`` is the empty tuple when ``empty`` allows it (``--baselines none``)."""

    name = "NAME[,NAME...]"

    def __init__(self, choices: tuple[str, ...] = (), *, empty: bool = False) -> None:
        self.choices = choices
        self.empty = empty

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> tuple[str, ...]:
        if isinstance(value, tuple):
            return value
        text = str(value).strip()
        if self.empty and text in ("", "none"):
            return ()
        names = tuple(part.strip() for part in text.split(",") if part.strip())
        if not names:
            more = " (or none)" if self.empty else ""
            self.fail(f"{text!r}: give at least one, comma-separated{more}", param, ctx)
        unknown = [n for n in names if self.choices and n not in self.choices]
        if unknown:
            self.fail(f"{', '.join(unknown)}: not one of {', '.join(self.choices)}", param, ctx)
        return names


class Parts(click.ParamType):  # type: ignore[type-arg]  # generic only from click 8.2
    """The variations of training frames (:data:`~streamplace.classifier.configs.PARTS`):
    ``none``, ``all``, or some, comma-separated, in any order
    (:func:`~streamplace.classifier.augment.parse_parts`, their one parser)."""

    name = "PARTS"

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> tuple[str, ...]:
        if isinstance(value, tuple):
            return value
        from streamplace.classifier.augment import parse_parts

        try:
            return parse_parts(str(value))
        except ConfigError as exc:
            self.fail(exc.named(flag), param, ctx)
