"""The streaming replay: logs through the classifier, the rejection and the Bayes filter,
into sinks (:mod:`.frames` holds the contract between them).

- :mod:`.source`: the inputs (streamplace logs, and recordings read directly) and their
  frames, lazily, clipped, truncated files included;
- :mod:`.pipeline`: :func:`replay` and its :class:`ReplayConfig`; the loop over one input's
  frames is :mod:`.reader`'s, run here or, in a batch replay in parallel, by the workers of
  :mod:`.parallel` (``--jobs``, ``--scheduler``);
- :mod:`.summary`: the figures (accuracy per stream, acceptance, recall, confusion, changes,
  the delay at true room changes);
- :mod:`.outputs`: where a replay writes (:class:`ReplayOutputs`), guarded once: the
  results MCAP log (:mod:`.results`), the Rerun recording (:mod:`streamplace.viewer`), the
  drive's rooms (:mod:`.roomsout`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from streamplace.replay.config import ReplayConfig
from streamplace.replay.frames import FrameResult, LaggedResult, ReplayInfo, Sink, SmoothedResult
from streamplace.replay.inputs import check_distinct
from streamplace.replay.outputs import ReplayOutputs
from streamplace.replay.parallel import Parallel
from streamplace.replay.pipeline import ReplayReport, ReplayRun, replay
from streamplace.replay.results import ResultsWriter
from streamplace.replay.source import (
    Clip,
    LogInput,
    RecordingInput,
    ReplayInput,
    input_path,
    open_input,
)
from streamplace.replay.summary import Summary

__all__ = [
    "Clip",
    "FrameResult",
    "LaggedResult",
    "LogInput",
    "Parallel",
    "RecordingInput",
    "ReplayConfig",
    "ReplayInfo",
    "ReplayInput",
    "ReplayOutputs",
    "ReplayReport",
    "ReplayRun",
    "ResultsWriter",
    "Sink",
    "SmoothedResult",
    "Summary",
    "check_distinct",
    "input_path",
    "open_input",
    "replay",
    "run_replay",
]


def run_replay(
    logs: Sequence[Path | ReplayInput],
    model: Path,
    config: ReplayConfig | None = None,
    clip: Clip | None = None,
    *,
    out: Path | None = None,
    force: bool = False,
    sinks: Sequence[Sink] = (),
    run: ReplayRun | None = None,
) -> tuple[ReplayReport, dict[str, object]]:
    """Replay ``logs`` through ``model`` into a :class:`Summary`, the results log ``out``
    (if given) and ``sinks``; return the report and the summary's figures: :func:`replay`
    with :class:`ReplayOutputs` of a results log only. ``out`` is checked before the first
    frame is read, and is never one of the logs or the model."""
    outputs = ReplayOutputs(out=out, force=force)
    report = replay(logs, model, sinks, config, clip, outputs=outputs, run=run)
    return report, report.figures
