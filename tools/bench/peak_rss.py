"""Peak resident memory of a replay, each in a fresh process: the memory half of
``bench_replay.py`` and ``bench_bags.py``.

A replay's memory should be flat in the length of what it reads: a replay of a log (or a
recording) ``--long`` times longer should peak within 10% of the short one. Each replay
runs in a child Python (one torch thread, subnormals flushed, as the commands set torch up:
:func:`streamplace.cli.process.setup_torch`) with the default replay settings, no Rerun, and
reports ``getrusage``'s ``ru_maxrss`` (KiB on Linux).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import TypedDict

#: The target: the long replay's peak RSS at most this many times the short one's.
TARGET_RATIO = 1.10

_CHILD = """
import json, resource, sys
from pathlib import Path
from streamplace.cli.process import setup_torch
setup_torch(1)
from streamplace.replay import ReplayConfig, run_replay
config = ReplayConfig(smooth=sys.argv[3] == "smooth")
report, _ = run_replay([Path(sys.argv[1])], Path(sys.argv[2]), config)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"frames": report.frames, "peak_kib": peak}))
"""


class Peak(TypedDict):
    frames: int  #: frames replayed
    peak_kib: int  #: the child's peak resident set size, KiB


def peak_rss(source: Path, model: Path, *, smooth: bool = False) -> Peak:
    """The frames and peak RSS of one replay of ``source`` (a log, or a recording read
    directly) with ``model``, in a fresh process; ``smooth`` as ``replay --smooth``."""
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(source), str(model), "smooth" if smooth else "-"],
        capture_output=True,
        text=True,
        check=True,
    )
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    return Peak(frames=int(doc["frames"]), peak_kib=int(doc["peak_kib"]))


def peak_rss_line(short: Path, long: Path, model: Path, *, smooth: bool = False) -> str:
    """The benchmarks' memory line: the peak RSS of a replay of ``short`` and of ``long``,
    and their ratio against :data:`TARGET_RATIO`."""
    small = peak_rss(short, model, smooth=smooth)
    big = peak_rss(long, model, smooth=smooth)
    return (
        f"peak RSS: {small['peak_kib'] / 1024:.1f} MiB for {small['frames']} frames, "
        f"{big['peak_kib'] / 1024:.1f} MiB for {big['frames']} frames: "
        f"ratio {big['peak_kib'] / small['peak_kib']:.3f} (target <= {TARGET_RATIO:.2f})"
    )
