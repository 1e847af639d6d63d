"""The kinds of click option and argument shared by the commands.

- :class:`OutputOption`: ``-o/--output``, every command's primary output, with the older
  long spellings still accepted but left out of the help;
- :class:`FieldDefault`: an option's default read from a config dataclass's field, so the
  default has one home. The dataclass's module is imported only when the default is needed
  (parsing the command, or its ``--help``), never when the command line is imported; the
  config modules keep torch out of their imports (:mod:`streamplace.classifier.configs`),
  so that ``--help`` does not pay for it;
- :class:`FilePath`: a path argument or option that refuses the empty string (which
  :class:`pathlib.Path` would read as ``.``, the current folder).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import click


class OutputOption(click.Option):
    """An option whose ``hidden_aliases`` (old spellings) parse but are not shown."""

    def __init__(
        self, param_decls: Sequence[str], *, hidden_aliases: Sequence[str] = (), **attrs: Any
    ) -> None:
        super().__init__(param_decls, **attrs)
        self.hidden_aliases = tuple(hidden_aliases)

    def _shown(self) -> list[str]:
        return [opt for opt in self.opts if opt not in self.hidden_aliases]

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
    """The default of field ``field`` of dataclass ``module.cls``, read when first needed,
    as ``shown`` makes it a command-line value (e.g. ``(300, 100)`` -> ``"300,100"``).

    Click calls it for the value and prints ``str()`` of it in the help, so give the option
    an explicit ``type`` (click would otherwise guess one from this object)."""

    def __init__(
        self, module: str, cls: str, field: str, shown: Callable[[Any], Any] | None = None
    ) -> None:
        self.module = module
        self.cls = cls
        self.field = field
        self.shown = shown

    def __call__(self) -> Any:
        config = getattr(importlib.import_module(self.module), self.cls)
        for f in dataclasses.fields(config):
            if f.name == self.field:
                if f.default is not dataclasses.MISSING:
                    value = f.default
                elif f.default_factory is not dataclasses.MISSING:
                    value = f.default_factory()
                else:
                    raise TypeError(f"{self.cls}.{self.field} has no default")
                return value if self.shown is None else self.shown(value)
        raise AttributeError(f"{self.cls} has no field {self.field}")

    def __str__(self) -> str:
        return str(self())


def joined(values: Sequence[object]) -> str:
    """A tuple default as the command line writes it: ``(300, 100)`` -> ``"300,100"``."""
    return ",".join(str(v) for v in values)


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
            type=click.Choice(["log", "header"]),
            help="A recording's frame time: the log time, or header.stamp  [default: log]",
        ),
        click.option(
            "--lab", help="The lab name of a recording's frames  [default: its file name]"
        ),
        click.option(
            "--sequence",
            help="The sequence name of a recording's frames, seq<N>_<cond><K>  "
            "[default: seq1_cloudy1]",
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
    from streamplace.bags.source import is_recording
    from streamplace.errors import UsageError

    recordings = [p for p in logs if Path(p).exists() and is_recording(Path(p))]
    if given and not recordings:
        flags = ", ".join("--" + k.replace("_", "-") for k in sorted(given))
        raise UsageError(
            f"{logs[0]}: a streamplace log; {flags} apply to a robot's own recording only "
            "(a ROS bag, or an MCAP of another tool)"
        )
    if "labels" in given and len(recordings) > 1:
        raise UsageError(
            f"--labels {given['labels']}: one drive's rooms, but {len(recordings)} recordings "
            f"are given; {verb} them one at a time, or pack each with its labels"
        )
    return ImportConfig(**given)
