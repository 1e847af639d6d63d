"""The exception family of streamplace.

Every error a user can cause (bad input, an existing output, a model file from elsewhere)
is a :class:`StreamplaceError`. The CLI prints ``str(error)`` as one line and exits non-zero;
the message is a sentence that names the file and what is wrong with it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path


class _NamesFields(Exception):  # noqa: N818 (the base of warnings too, not an error)
    """A message that names settings by their fields (``{field}``, listed after it)."""

    def __init__(self, message: str = "", *fields: str) -> None:
        super().__init__(message, *fields)
        self.message = message
        self.fields = fields

    def __str__(self) -> str:
        return self.named(str)

    def named(self, name: Callable[[str], str]) -> str:
        """The message, each ``{field}`` it names written as ``name(field)``."""
        text = self.message
        for field in self.fields:
            text = text.replace("{" + field + "}", name(field))
        return text


class StreamplaceError(_NamesFields):
    """Root of all errors streamplace raises on purpose.

    A message names the settings it is about by their field names, written ``{field}`` in
    the message and listed after it::

        ConfigError("{threshold} must be in [0, 1], got 2", "threshold")

    ``str()`` shows the field's name (``threshold must be in [0, 1], got 2``), as a caller of
    the library wrote it; the command line shows the option that sets the field instead
    (``--threshold must be ...``: :func:`streamplace.console.guarded` is the one place that
    maps fields to flags). The fields travel in ``args``, so an error pickled between
    processes (a Dask worker's) keeps them."""

    exit_code: int = 1


class UsageError(StreamplaceError):
    """The command line asks for something that cannot be done (e.g. an output that exists)."""

    exit_code = 2


class ConfigError(UsageError, ValueError):
    """A setting is out of range or inconsistent (an RBM's size, a ZCA epsilon, a filter's
    stay probability): what a config dataclass's ``__post_init__`` raises, naming the field
    (``{epochs}``). It is a ValueError too, as a bad argument value is in Python, so a caller
    that catches ValueError around a config keeps doing so. A model file holding such a
    setting is a :class:`ModelError` instead."""


class DatasetError(StreamplaceError):
    """A COLD sequence folder, label file, image or odometry file is missing or malformed."""


class RecordingError(StreamplaceError):
    """An MCAP log is missing, truncated, corrupt or lacks what streamplace needs."""


class ModelError(StreamplaceError):
    """A model file is missing, from elsewhere, of a newer format, or does not fit the data."""


def where(path: Path | str, line: int | None = None) -> str:
    """Format a location for an error message: ``path`` or ``path:line``."""
    return f"{path}:{line}" if line is not None else f"{path}"


class StreamplaceWarning(_NamesFields, UserWarning):
    """Something a user should hear about that does not stop the command (a damaged index
    read around, stale temporary files removed, a log given twice). Library code warns; the
    CLI (:func:`streamplace.console.guarded`) prints each as one ``streamplace:`` line.

    A warning names settings as an error does (``{field}`` in the message, the fields
    after it; :meth:`StreamplaceError.named`): ``str()`` shows the field's name, the
    command line the option that sets it."""


class OutputError(StreamplaceError):
    """An output could not be written (a full disk, a read-only file system, no permission);
    the target was left as it was."""


class TruncatedLogError(RecordingError):
    """An MCAP log that ends before its footer (a write that was cut short): what it holds
    up to the cut can still be read (``streamplace info --recover``, and a replay reads
    every complete frame)."""


class ForeignLogError(RecordingError):
    """A recording of another tool (a ROS bag, a rosbag2 folder, another tool's MCAP) given
    where a streamplace log is read: ``streamplace pack`` imports it (:mod:`streamplace.bags`)."""


class ClusterError(StreamplaceError):
    """What runs the units of work cannot be used (``evaluate``, ``replay`` or ``render``
    with ``--scheduler``, or ``--jobs``): no scheduler answers at its address, it has no
    workers, a worker lacks streamplace or runs another version of it, runs more than one
    thread or does not see the output folder, a unit killed its workers too often, a local
    worker process died, or ``distributed`` (the ``streamplace[cluster]`` extra) is not
    installed here."""
