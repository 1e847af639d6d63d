"""The Rerun timeline of a replay: what the robot saw, believed and decided.

- :mod:`.paths`: entity paths and timelines (the recording's contract);
- :mod:`.colours`: one colour per room, everywhere;
- :mod:`.events`: the text events (room changes, rejection runs, skipped frames, gaps);
- :mod:`.recording`: :class:`RerunSink` and the default blueprint (the only module that
  imports ``rerun``);
- :mod:`.view`: the same recording from a results log and its input logs.
"""

from __future__ import annotations

from streamplace.viewer.recording import RerunOutputs, RerunSink, blueprint, recording_id
from streamplace.viewer.view import ViewReport, view

__all__ = ["RerunOutputs", "RerunSink", "ViewReport", "blueprint", "recording_id", "view"]
