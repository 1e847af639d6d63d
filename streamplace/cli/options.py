"""The kinds of click option and argument shared by the commands.

- :class:`OutputOption`: ``-o/--output``, every command's primary output, with the older
  long spellings still accepted, left out of the help, and warned about when used (as
  rerun-sdk warns of a renamed argument);
- :class:`FieldDefault`: an option's default read from a config or request dataclass's
  field, so the default has one home. The dataclass's module is imported only when the
  default is needed (parsing the command, or its ``--help``), never when the command line is
  imported; the config modules keep torch out of their imports
  (:mod:`streamplace.classifier.configs`), so that ``--help`` does not pay for it;
- :class:`RecordingFields`: the fields of a request that reads a robot's own recordings,
  one per option of :func:`recording_options`;
- :class:`FilePath`: a path argument or option that refuses the empty string (which
  :class:`pathlib.Path` would read as ``.``, the current folder).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from streamplace.bags.messages import TIMES
from streamplace.classifier import MAX_SEED
from streamplace.console import say


class OutputOption(click.Option):
    """An option whose ``hidden_aliases`` (old spellings) parse but are not shown. An old
    spelling given is one ``streamplace: warning: --out is deprecated; use -o/--output`` line
    on stderr, once, and works as the new one; both spellings given at once are refused."""

    def __init__(
        self, param_decls: Sequence[str], *, hidden_aliases: Sequence[str] = (), **attrs: Any
    ) -> None:
        super().__init__(param_decls, **attrs)
        self.hidden_aliases = tuple(hidden_aliases)
        if self.hidden_aliases and (self.is_flag or self.multiple):
            raise TypeError("an option with hidden aliases takes one value")

    def _shown(self) -> list[str]:
        return [opt for opt in self.opts if opt not in self.hidden_aliases]

    def _alias_slot(self, alias: str) -> str:
        """Where the parser puts an old spelling's value: apart from the new spelling's, so
        that the option knows which was given."""
        return f"{self.name} {alias}"

    def add_to_parser(self, parser: Any, ctx: click.Context) -> None:
        opts = self.opts
        self.opts = self._shown()
        try:
            super().add_to_parser(parser, ctx)
        finally:
            self.opts = opts
        for alias in self.hidden_aliases:
            parser.add_option(
                obj=self, opts=[alias], dest=self._alias_slot(alias), nargs=self.nargs
            )

    def handle_parse_result(
        self, ctx: click.Context, opts: Mapping[str, Any], args: list[str]
    ) -> tuple[Any, list[str]]:
        given = [a for a in self.hidden_aliases if self._alias_slot(a) in opts]
        if given:
            alias, new = given[0], "/".join(self._shown())
            if len(given) > 1 or self.name in opts:
                raise click.BadOptionUsage(
                    alias, f"{alias} is the old spelling of {new}: give the output once", ctx
                )
            say(f"warning: {alias} is deprecated; use {new}")
            opts = {**opts, str(self.name): opts[self._alias_slot(alias)]}
        return super().handle_parse_result(ctx, opts, args)

    def get_help_record(self, ctx: click.Context) -> tuple[str, str] | None:
        opts = self.opts
        self.opts = self._shown()
        try:
            return super().get_help_record(ctx)
        finally:
            self.opts = opts

    def get_error_hint(self, ctx: click.Context | None) -> str:
        return " / ".join(f"'{opt}'" for opt in self._shown())


def output_option(*aliases: str, **attrs: Any) -> Callable[[Any], Any]:
    """``-o/--output`` for a command's primary output; ``aliases`` are its old long
    spellings (still accepted, not shown); ``attrs`` go to :func:`click.option` (give the
    parameter's name as ``name=``)."""
    name = attrs.pop("name", "output")
    return click.option(
        "-o",
        "--output",
        *aliases,
        name,
        cls=OutputOption,
        hidden_aliases=aliases,
        **attrs,
    )


class FieldDefault:
    """The default of field ``field`` of dataclass ``module.cls``, read when first needed.

    Click calls it for the value, which its option's type takes as it is (a tuple through
    :class:`~streamplace.cli.request.Counts` or :class:`~streamplace.cli.request.Names`:
    no round trip through text), and prints ``str()`` of it in the help, a tuple as the
    command line writes it (``(3, 2)`` -> ``3,2``). Give the option an explicit
    ``type`` (click would otherwise guess one from this object)."""

    def __init__(self, module: str, cls: str, field: str) -> None:
        self.module = module
        self.cls = cls
        self.field = field

    @classmethod
    def of(cls, config: type, field: str) -> FieldDefault:
        """The default of ``field`` of ``config``, a dataclass already imported."""
        return cls(config.__module__, config.__qualname__, field)

    def __call__(self) -> Any:
        config = getattr(importlib.import_module(self.module), self.cls)
        for f in dataclasses.fields(config):
            if f.name == self.field:
                if f.default is not dataclasses.MISSING:
                    return f.default
                if f.default_factory is not dataclasses.MISSING:
                    return f.default_factory()
                raise TypeError(f"{self.cls}.{self.field} has no default")
        raise AttributeError(f"{self.cls} has no field {self.field}")

    def __str__(self) -> str:
        value = self()
        return ",".join(map(str, value)) if isinstance(value, tuple) else str(value)


def seed_option(default: FieldDefault) -> Callable[[Any], Any]:
    """``--seed``, the seed of all training (0..MAX_SEED), defaulting to ``default``: the
    field of the config whose seed it is."""
    return click.option(
        "--seed",
        type=click.IntRange(0, MAX_SEED),
        default=default,
        show_default=True,
        help="Seed of all training.",
    )


class FilePath(click.Path):
    """``click.Path(path_type=Path)`` that refuses ``""``: ``Path("")`` is ``.``, so an
    empty argument (an unset shell variable, ``"$LOG"``) would silently mean the current
    folder: ``train ""`` trained on every log in it, ``pack ""`` named the folder ``.``."""

    def __init__(self) -> None:
        super().__init__(path_type=Path)

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        if isinstance(value, str) and value == "":
            self.fail("an empty path ('') names no file or folder", param, ctx)
        return super().convert(value, param, ctx)


#: The options of a robot's own recording (:class:`~streamplace.bags.importer.ImportConfig`)
#: besides its camera topic, as ``pack``, ``replay`` and ``train`` take them.
RECORDING_OPTIONS = ("labels", "pose_topic", "odom_topic", "label_topic", "time", "lab", "sequence")


@dataclass(frozen=True, kw_only=True)
class RecordingFields:
    """How a command reads a robot's own recording, one field per recording option (None:
    not given, the :class:`~streamplace.bags.importer.ImportConfig` default)."""

    image_topic: str | None = None  #: the camera topic
    labels: Path | None = None  #: a ROOMS.csv of the drive
    pose_topic: str | None = None  #: the map-pose topic
    odom_topic: str | None = None  #: the odometry topic
    label_topic: str | None = None  #: a std_msgs/String topic of room labels
    time: str | None = None  #: the frame time: ``log`` or ``header``
    lab: str | None = None  #: the lab name of the frames
    sequence: str | None = None  #: the sequence name of the frames, ``seq<N>_<cond><K>``

    def recording(self) -> dict[str, Any]:
        """The recording options given (those not None), by field name."""
        names = ("image_topic", *RECORDING_OPTIONS)
        return {k: v for k in names if (v := getattr(self, k)) is not None}


class ShownDefault(click.Option):
    """An option whose default is None (not given: the library config decides) that shows
    that config's default, ``shown``, in its help (``[default: log]``), read when the help
    is written."""

    def __init__(self, param_decls: Sequence[str], *, shown: FieldDefault, **attrs: Any) -> None:
        super().__init__(param_decls, **attrs)
        self.shown = shown

    def get_help_record(self, ctx: click.Context) -> tuple[str, str] | None:
        record = super().get_help_record(ctx)
        if record is None:
            return None
        name, text = record
        return name, f"{text}  [default: {self.shown}]"


def _import_default(field: str) -> FieldDefault:
    """:class:`~streamplace.bags.importer.ImportConfig`'s default of ``field``."""
    return FieldDefault("streamplace.bags.importer", "ImportConfig", field)


def recording_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """The :data:`RECORDING_OPTIONS` of a command that reads recordings."""
    options = [
        click.option(
            "--labels", type=FilePath(), help="A recording's ROOMS.csv (start_s,end_s,room)."
        ),
        click.option(
            "--pose-topic", help="A recording's map-pose topic (default: its only one, if any)."
        ),
        click.option(
            "--odom-topic", help="A recording's odometry topic (default: its only one, if any)."
        ),
        click.option("--label-topic", help="A recording's std_msgs/String topic of room labels."),
        click.option(
            "--time",
            # ImportConfig's rule (bags.importer has no constant of its times to read)
            type=click.Choice(TIMES),
            cls=ShownDefault,
            shown=_import_default("time"),
            help="A recording's frame time: the log time, or header.stamp",
        ),
        click.option(
            "--lab", help="The lab name of a recording's frames  [default: its file name]"
        ),
        click.option(
            "--sequence",
            cls=ShownDefault,
            shown=_import_default("sequence"),
            help="The sequence name of a recording's frames, seq<N>_<cond><K>",
        ),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def recording_config(logs: Sequence[Path], given: dict[str, Any], verb: str) -> Any:
    """How the robot's own recordings among ``logs`` are read: an
    :class:`~streamplace.bags.importer.ImportConfig` of the recording options ``given``
    (those not None). Refused in one line: options given when no input is a recording, and
    ``--labels`` (one drive's rooms) with more than one recording (``verb``: what the
    command does to them, for the message)."""
    from streamplace.bags.importer import ImportConfig
    from streamplace.bags.kinds import is_recording
    from streamplace.errors import UsageError

    recordings = [p for p in logs if Path(p).exists() and is_recording(Path(p))]
    if given and not recordings:
        raise UsageError(
            f"{logs[0]}: a streamplace log; {fields(given)} apply to a robot's own recording "
            "only (a ROS bag, or an MCAP of another tool)",
            *sorted(given),
        )
    if "labels" in given and len(recordings) > 1:
        raise UsageError(
            f"{{labels}} {given['labels']}: one drive's rooms, but {len(recordings)} "
            f"recordings are given; {verb} them one at a time, or pack each with its labels",
            "labels",
        )
    return ImportConfig(**given)


def fields(names: Mapping[str, object] | Sequence[str]) -> str:
    """``{a}, {b}``: the fields ``names`` (sorted) as a message names them (the command line
    shows each as its flag, :func:`streamplace.console.flag`)."""
    return ", ".join("{" + name + "}" for name in sorted(names))
