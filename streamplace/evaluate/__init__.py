"""The thesis's experiments as one library call (``streamplace evaluate``).

- :mod:`.runs`: the runs of some logs and the protocol's columns (thesis §5.2.2);
- :mod:`.config`: the shared types: :class:`EvaluateConfig`, events, work counts, the report;
- :mod:`.protocol`: :func:`evaluate`, as its steps in order;
- :mod:`.cells`: the cells (column x block) and their units: shared DBN, model, tests;
- :mod:`.schedule`: the units run in this process or in workers, followed up in order;
- :mod:`.work`, :mod:`.testing`: the units themselves (train a column's model, test it),
  alike in any process;
- :mod:`.cache`: content-hashed intermediate results under ``REPORT_DIR/cache``, and
  their keys;
- :mod:`.tables`, :mod:`.comparisons`: thesis Tables 5.1-5.2 and the thesis's effects
  measured on them;
- :mod:`.report` writes the report files: :mod:`.markdown` (``report.md``),
  :mod:`.figures` (which PNGs) and :mod:`.plots` (how each is drawn);
- :mod:`streamplace.outdir`: the report folder is evaluate's own (a marker listing what it wrote):
  nothing evaluate did not write is replaced or deleted;
- :mod:`.check`: a regression clip's replay against its golden (``streamplace check``).

The demo's call: its model (trained by ``streamplace train`` on the training log, with the
same epochs and seed) is used instead of training it again, and only its condition's
column is evaluated, on the local normalization, without baselines::

    report = evaluate(
        logs,
        workdir / "report",
        EvaluateConfig(normalizations=("local",), baselines=(), conditions=("cloudy",)),
        trained=[TrainedModel(train_log, model_path)],
        progress=True,
        on_event=lambda event: print(event.text),
    )
    report.table.row("train", "local", "smoothed")  # .cells, .mean; report.work says
                                                    # what was trained and what reused
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from streamplace.evaluate.config import (
    EvaluateConfig,
    EvaluateReport,
    Event,
    TrainedModel,
    WorkCounts,
)
from streamplace.evaluate.runs import Column, Run, find_runs, plan_columns
from streamplace.evaluate.tables import Table, TableRow

if TYPE_CHECKING:
    from streamplace.evaluate.protocol import evaluate


def __getattr__(name: str) -> Any:
    """:func:`evaluate` is imported when first asked for, so that the command line's help
    (which reads :class:`EvaluateConfig`'s defaults) does not load torch."""
    if name == "evaluate":
        from streamplace.evaluate.protocol import evaluate

        return evaluate
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Column",
    "EvaluateConfig",
    "EvaluateReport",
    "Event",
    "Run",
    "Table",
    "TableRow",
    "TrainedModel",
    "WorkCounts",
    "evaluate",
    "find_runs",
    "plan_columns",
]
