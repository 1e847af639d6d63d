"""Reading a recording back for the tests, with ``rerun.chunk.RrdReader``: every row of
every entity, as plain Python values, in frame order."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
from processes import HANG
from rerun.chunk import RrdReader


@dataclass
class Recording:
    path: Path
    rows: dict[str, list[dict[str, Any]]] = field(default_factory=dict)  #: per entity, timed
    static: dict[str, dict[str, Any]] = field(default_factory=dict)  #: per entity
    recording_ids: list[str] = field(default_factory=list)
    blueprints: int = 0

    def column(self, entity: str, name: str) -> list[Any]:
        return [row.get(name) for row in self.rows[entity]]

    def frames(self, entity: str) -> list[int]:
        return [int(row["frame"]) for row in self.rows[entity]]


def _comparable(value: Any) -> Any:
    """NaN (a skipped frame's confidence) as a string, so that rows compare equal."""
    if isinstance(value, float) and math.isnan(value):
        return "NaN"
    if isinstance(value, list):
        return [_comparable(v) for v in value]
    if isinstance(value, dict):
        return {k: _comparable(v) for k, v in value.items()}
    return value


def read(path: Path) -> Recording:
    reader = RrdReader(path)
    out = Recording(path)
    out.recording_ids = [r.recording_id for r in reader.recordings()]
    out.blueprints = len(reader.blueprints())
    rows: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for chunk in reader.stream().collect().stream():
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if n != "rerun.controls.RowId"]
        table = {}
        for n in names:
            col = batch.column(n)
            if pa.types.is_timestamp(col.type):  # capture_time: keep the nanoseconds
                col = col.cast(pa.int64())
            table[n] = [_comparable(v) for v in col.to_pylist()]
        for i in range(batch.num_rows):
            row = {n: table[n][i] for n in names}
            if chunk.is_static:
                out.static.setdefault(chunk.entity_path, {}).update(
                    {k: v for k, v in row.items() if v is not None}
                )
            else:
                rows[chunk.entity_path].append(row)
    for entity, got in rows.items():
        out.rows[entity] = sorted(got, key=lambda r: int(r["frame"]))
    return out


def rerun_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    return subprocess.run(
        [exe, *args], cwd=cwd, capture_output=True, text=True, env=env, timeout=HANG, check=False
    )
