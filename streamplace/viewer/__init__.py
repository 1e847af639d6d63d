"""The Rerun timeline of a replay: what the robot saw, believed and decided.

- :mod:`.paths`: entity paths and timelines (the recording's contract);
- :mod:`.colours`: one colour per room, everywhere;
- :mod:`.events`: the text events (room changes, rejection runs, skipped frames, gaps);
- :mod:`.outputs`: where a recording goes (:class:`RerunOutputs`), checked before any frame;
- :mod:`.recording`: :class:`RerunSink`, the replay sink that logs to Rerun: where the
  recording goes (:mod:`.stream`), its static layout, logged once (:mod:`.scene`, with
  :mod:`.floorplan`: the twin's floor plans from the logs' metadata, checked), and its
  per-frame logger, with :mod:`.columns` (per-frame values in Arrow columns),
  :mod:`.trajectory` (the path on the map), :mod:`.blueprint` (the default layout) and
  :mod:`.summary` (the summary document);
- :mod:`.view`: the same recording from a results log and its input logs, with
  :mod:`.reading` (what a results log says, checked before and while it is drawn).
"""

from __future__ import annotations

from streamplace.viewer.blueprint import blueprint
from streamplace.viewer.outputs import RerunOutputs
from streamplace.viewer.recording import RerunSink, open_rerun, recording_id
from streamplace.viewer.view import ViewReport, view

__all__ = [
    "RerunOutputs",
    "RerunSink",
    "ViewReport",
    "blueprint",
    "open_rerun",
    "recording_id",
    "view",
]
