"""Benchmark: replay frames/s with the Rerun timeline (``--rrd``) against without Rerun,
side by side in one run, on the same log (target: at least half the speed).

Each pass replays the log twice through the real code path (``run_replay``): once with no
sink, once with a :class:`~streamplace.viewer.RerunSink` writing an ``.rrd`` (the time
includes closing the file: the footer and the rename). The two are interleaved, pass by
pass, and each figure is the median over ``--passes`` passes (the machine may be shared).
A results log (``--out``) is written in neither, so the ratio is Rerun's cost alone.

    PYTHONPATH=. python3 tools/bench/bench_viewer.py
    PYTHONPATH=. python3 tools/bench/bench_viewer.py LOG.mcap --model M --passes 5
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import click

#: What ``streamplace demo`` (the README's first command) leaves in the current folder.
DEMO_LOG = Path("streamplace-demo/twin3-seq1_cloudy2.mcap")
DEMO_MODEL = Path("streamplace-demo/model.safetensors")


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@click.argument("log", type=click.Path(path_type=Path), default=DEMO_LOG, required=False)
@click.option(
    "--model",
    type=click.Path(path_type=Path),
    default=DEMO_MODEL,
    show_default=True,
    help="The model file (LOG's default is the demo's cloudy test drive).",
)
@click.option("--passes", type=int, default=3, show_default=True, help="Timed passes of each.")
@click.option("--smooth", is_flag=True, help="Replay with --smooth.")
def main(log: Path, model: Path, passes: int, smooth: bool) -> None:
    for path in (log, model):
        if not path.is_file():
            raise click.UsageError(
                f"{path}: not found; run `streamplace demo` first, or give LOG, --model"
            )

    from streamplace.cli.process import setup_torch

    setup_torch()
    from streamplace.replay import ReplayConfig, run_replay
    from streamplace.viewer import RerunOutputs, RerunSink

    config = ReplayConfig(smooth=smooth)
    run_replay([log], model, config)  # warm up (file cache, torch)
    plain: list[float] = []
    rerun: list[float] = []
    frames = 0
    size = 0
    with tempfile.TemporaryDirectory(prefix="bench-viewer-") as tmp:
        for k in range(passes):
            t = time.perf_counter()
            report, _ = run_replay([log], model, config)
            plain.append(report.frames / (time.perf_counter() - t))
            out = Path(tmp) / f"run{k}.rrd"
            t = time.perf_counter()
            with RerunSink(RerunOutputs(rrd=out)) as sink:
                report, _ = run_replay([log], model, config, sinks=[sink])
            rerun.append(report.frames / (time.perf_counter() - t))
            frames, size = report.frames, out.stat().st_size
    a, b = statistics.median(plain), statistics.median(rerun)
    print(f"replay of {log.name}: {frames} frames, {passes} passes, median frames/s")
    print(f"  {'without Rerun':<16} {a:8.1f} frames/s")
    print(f"  {'with --rrd':<16} {b:8.1f} frames/s   ({size / 1e6:.1f} MB .rrd)")
    print(f"  ratio            {b / a:8.2f}   (target >= 0.50)")


if __name__ == "__main__":
    main()
