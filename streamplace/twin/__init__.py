"""The COLD twin: labs in the COLD layout, driven and photographed like COLD's robots.

The flow, one subpackage a stage:

- :mod:`.plans`: floor plans, grown around real ``places.lst`` trajectories (one building
  per lab part) or procedural from a seed;
- :mod:`.routes`: tours through a plan (PRM and RRT*), their timing, other runs along a
  real path, drifting odometry;
- :mod:`.scene`: per-room looks, furniture and the run-to-run changes;
- :mod:`.render`: the camera's geometry per pixel, then light and sensor;

and on top of them :mod:`.request` (what ``streamplace render`` is asked for:
:class:`RenderRequest`), :mod:`.job` (how it renders it, from label files or a seed: the
entry points :func:`render_sequence` and :func:`render_sequences`), :mod:`.parallel` (its
sequences in several processes or on a Dask cluster), :mod:`.sequence` (the COLD folder it
writes) and :mod:`.probe` (how learnable a twin is).
"""

from __future__ import annotations

from streamplace.twin.job import RenderJob, render_sequence, render_sequences
from streamplace.twin.request import RenderRequest

__all__ = ["RenderJob", "RenderRequest", "render_sequence", "render_sequences"]
