"""Where a replay writes (:class:`ReplayOutputs`): its results log (:mod:`.results`), its
Rerun recording (:mod:`streamplace.viewer`, which sits above the replay in the flow: the
caller hands its opener in, :func:`streamplace.viewer.open_rerun`) and its drive's rooms
(:mod:`.roomsout`).

Contract:

- **The guard, once.** Before any output is opened and any input read,
  :meth:`ReplayOutputs.check` refuses, ``force`` or not, an output that is one of the
  replay's inputs (a log, the model, a recording's ROOMS.csv: by path, through a link, or
  a hard link), two outputs on one path, and an output that is a link or a device
  (:func:`streamplace.atomic.guard_outputs`); and ``rooms_out`` but for one log replayed
  with ``smooth`` (the Viterbi rooms of one drive, thesis eq. 2.7 smoothed offline). Each
  error names the outputs' fields (``out``, ``rrd``, ``rooms_out``): the command line
  shows their flags.
- **Then each output, as a file to write** (:func:`streamplace.atomic.check_output`: an
  existing file only with ``force``, a folder that exists and takes files), in the order
  ``rrd`` (and a viewer to spawn or reach), ``rooms_out``, ``out``: :meth:`open` makes
  them sinks inside the replay's exit stack, so that a file appears only when the replay
  finished, and none when it did not.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from streamplace.atomic import guard_outputs
from streamplace.errors import ConfigError
from streamplace.replay.frames import Sink
from streamplace.replay.results import ResultsWriter
from streamplace.replay.roomsout import RoomsOut


class RerunOpener(Protocol):
    """Opens a replay's Rerun recording as a sink (:func:`streamplace.viewer.open_rerun`),
    hearing what it draws incomplete through ``on_warning``."""

    def __call__(
        self, outputs: ReplayOutputs, on_warning: Callable[[str], None] | None
    ) -> AbstractContextManager[Sink]: ...


@dataclass(frozen=True)
class ReplayOutputs:
    """The outputs of a replay besides its caller's sinks (none: only the summary)."""

    out: Path | None = None  #: the results MCAP log
    rrd: Path | None = None  #: the Rerun recording as a file
    spawn: bool = False  #: the Rerun recording streamed to a viewer started here
    connect: str | None = None  #: the Rerun recording streamed to a running viewer's URL
    rooms_out: Path | None = None  #: the drive's Viterbi rooms as ROOMS.csv intervals
    force: bool = False  #: replace existing files (never an input, a link or a device)
    #: what opens the Rerun recording (needed with ``rrd``, ``spawn`` or ``connect``)
    open_rerun: RerunOpener | None = None

    @property
    def rerun(self) -> bool:
        """Whether the replay goes to Rerun (the one output that shows the images)."""
        return self.rrd is not None or self.spawn or self.connect is not None

    def check(self, logs: int, inputs: Sequence[Path], smooth: bool) -> None:
        """The guard (the module's contract): ``logs`` inputs are replayed, ``inputs`` are
        the paths the replay reads, ``smooth``: the drives are smoothed offline."""
        guard_outputs({"out": self.out, "rrd": self.rrd, "rooms_out": self.rooms_out}, inputs)
        if self.rerun and self.open_rerun is None:
            raise ConfigError(
                "a Rerun output ({rrd}, {spawn} or {connect}) needs its opener "
                "(open_rerun: streamplace.viewer.open_rerun)",
                "rrd",
                "spawn",
                "connect",
            )
        if self.rooms_out is None:
            return
        if logs != 1:
            raise ConfigError(
                f"{{rooms_out}} {self.rooms_out}: takes one log (one drive), not {logs}",
                "rooms_out",
            )
        if not smooth:
            raise ConfigError(
                f"{{rooms_out}} {self.rooms_out}: writes the Viterbi rooms: give {{smooth}} too",
                "rooms_out",
                "smooth",
            )

    def open(self, stack: ExitStack, on_warning: Callable[[str], None] | None) -> list[Sink]:
        """Each output checked and opened as a sink, closed by ``stack`` (``on_warning``
        hears what the Rerun recording draws incomplete: a damaged floor plan)."""
        sinks: list[Sink] = []
        if self.rerun and self.open_rerun is not None:
            sinks.append(stack.enter_context(self.open_rerun(self, on_warning)))
        if self.rooms_out is not None:
            sinks.append(RoomsOut(self.rooms_out, force=self.force))
        if self.out is not None:
            sinks.append(stack.enter_context(ResultsWriter(self.out, force=self.force)))
        return sinks
