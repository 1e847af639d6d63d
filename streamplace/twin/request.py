"""What ``streamplace render`` is asked to render: :class:`RenderRequest`.

One frozen dataclass, passed from the command line (:mod:`streamplace.cli.twin`, whose
options take their defaults from its fields) through :func:`streamplace.cli.twin.run_render`
to :func:`streamplace.twin.job.render_sequences`. The rules between its options (one
source, ``places`` or ``procedural``; ``sequence`` only with ``procedural``; a known
``condition``; ``jobs`` and ``scheduler``, :func:`streamplace.cluster.check_parallel`) are
checked when it is made, each a :class:`~streamplace.errors.UsageError` naming its fields
(one line on the command line, which makes the request inside its error handling); what
needs the files (a label file that is missing, a sequence folder that exists, a frame
range past a drive's end) is the job's, when it reads them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from streamplace.cluster import check_parallel
from streamplace.cold import CONDITIONS
from streamplace.errors import UsageError


@dataclass(frozen=True)
class RenderRequest:
    """One render: the source (label files or a procedural seed), the drive, the clip of
    frames and how the output is written."""

    #: the root folder; a sequence goes to ``<out>/<lab>/seq<N>_<condition><K>``
    out: Path
    #: the illumination, one of :data:`streamplace.cold.CONDITIONS`
    condition: str
    #: real label files ``places.lst`` or lab folders holding them (empty: ``procedural``);
    #: a lone path is taken as one
    places: tuple[Path, ...] = ()
    #: the seed of procedural lab ``twin<SEED>`` (None: render ``places``)
    procedural: int | None = None
    #: the procedural sequence number N, odd a standard path, even an extended one (None: 1)
    sequence: int | None = None
    #: run K, COLD's ``<cond>K``: another drive (None: 1; for ``places``, the source's K)
    run: int | None = None
    #: the seed of the run-to-run changes (None: derived from lab, N and K)
    run_seed: int | None = None
    #: one building even from label files whose poses of one room disagree by > 0.5 m
    force_merge: bool = False
    #: the index of the first frame rendered (0: from the drive's start)
    start: int = 0
    #: stop before this frame index (None: at the drive's end)
    end: int | None = None
    #: keep every K-th frame (1: every frame)
    every: int = 1
    #: at most this many frames (None: no limit)
    max_frames: int | None = None
    #: replace an existing sequence folder (False: refuse it)
    force: bool = False
    #: a progress bar on stderr (None: only when stderr is a terminal)
    progress: bool | None = None
    #: render the sequences in this many processes of this machine (1: one after another,
    #: in this process)
    jobs: int = 1
    #: render them on the workers of the Dask scheduler at this address instead (None: none);
    #: the output folder must then be shared storage, at the same path on every node
    scheduler: str | None = None

    def __post_init__(self) -> None:
        given: object = self.places
        if isinstance(given, (str, os.PathLike)):
            object.__setattr__(self, "places", (Path(given),))
        else:
            object.__setattr__(self, "places", tuple(self.places))
        check_parallel(self.jobs, self.scheduler)
        if bool(self.places) == (self.procedural is not None):
            raise UsageError(
                "give exactly one of {places} PLACES.lst and {procedural} SEED",
                "places",
                "procedural",
            )
        if self.condition not in CONDITIONS:
            raise UsageError(
                f"{{condition}} must be one of {', '.join(CONDITIONS)}, got {self.condition!r}",
                "condition",
            )
        if self.places and self.sequence is not None:
            raise UsageError(
                "{sequence} is for {procedural}; {places} takes N from the path",
                "sequence",
                "procedural",
                "places",
            )
