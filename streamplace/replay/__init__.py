"""The streaming replay: logs through the classifier, the rejection and the Bayes filter,
into sinks (:mod:`.frames` holds the contract between them).

- :mod:`.source`: the inputs (streamplace logs, and recordings read directly) and their
  frames, lazily, clipped, truncated files included;
- :mod:`.pipeline`: :func:`replay` and its :class:`ReplayConfig`; the loop over one input's
  frames is :mod:`.reader`'s, run here or, in a batch replay in parallel, by the workers of
  :mod:`.parallel` (``--jobs``, ``--scheduler``);
- :mod:`.summary`: the figures (accuracy per stream, acceptance, recall, confusion, changes,
  the delay at true room changes);
- :mod:`.results`: the results MCAP log.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import nullcontext
from pathlib import Path

from streamplace.replay.frames import FrameResult, LaggedResult, ReplayInfo, Sink, SmoothedResult
from streamplace.replay.inputs import check_distinct
from streamplace.replay.parallel import Parallel
from streamplace.replay.pipeline import ReplayConfig, ReplayReport, replay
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
    "ReplayReport",
    "ResultsWriter",
    "Sink",
    "SmoothedResult",
    "Summary",
    "check_distinct",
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
    on_frame: Callable[[FrameResult], None] | None = None,
    on_warning: Callable[[str], None] | None = None,
    parallel: Parallel | None = None,
    images: bool = True,
) -> tuple[ReplayReport, dict[str, object]]:
    """Replay ``logs`` through ``model`` into a :class:`Summary`, the results log ``out``
    (if given) and ``sinks``; return the report and the summary's figures. Every output is
    checked before the first frame is read; ``out`` is never one of the logs or the model.
    ``parallel`` and ``images``: as :func:`~.pipeline.replay` takes them (every output the
    same as a serial replay's)."""
    config = config or ReplayConfig()
    paths = [input_path(x) for x in logs]
    writer = ResultsWriter(out, force=force, inputs=[*paths, model]) if out is not None else None
    with writer if writer is not None else nullcontext():
        report = replay(  # the results log's summary is written before it closes
            logs,
            model,
            [*sinks, *([writer] if writer is not None else [])],
            config,
            clip,
            on_frame=on_frame,
            on_warning=on_warning,
            parallel=parallel,
            images=images,
        )
    return report, report.figures
