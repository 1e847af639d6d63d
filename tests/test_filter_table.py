"""The summary rows of tools/filter_table.py (docs/measurements.md's filter tables)."""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tools"))

from filter_table import Row, summary  # noqa: E402


def test_a_summary_row_counts_each_stream_against_per_frame_and_the_ceiling() -> None:
    rows: list[Row] = [
        # name, per frame, filtered, 2 s lag, smoothed, delay, hindsight ceiling
        ("a", 0.80, 0.90, 0.92, 0.96, 1.0, 0.85),
        ("b", 0.60, 0.58, 0.61, 0.64, 3.0, 0.59),  # filtered below; no HMM lifts it
        ("c", 0.90, 0.90, 0.90, 0.90, None, None),  # no change and no ceiling known
    ]
    assert summary("drives", rows) == (
        "| drives (3) | 2/3 | +2.7 | -2.0 | 3/3 | +6.7 | +0.0 | 0.50 | 2.0 s | 1/2 | +2.0 |"
    )
