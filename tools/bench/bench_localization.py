"""Benchmark: the cost of localizing on the training map, against the filter over rooms.

Measured side by side in one run, on one twin log of ``--frames`` frames (procedural lab
``--seed``, two drives with wheel odometry, rendered once into ``--workdir`` as
``bench_replay.py`` makes it; its model, trained on it, holds the lab's map):

- **frames/s** of ``streamplace.replay.run_replay`` with the default settings (1 s lag) over
  rooms alone (``localization=None``), localized with one island, and localized as by default
  (:class:`~streamplace.temporal.LocalizationConfig`: 3 islands of 3000 particles), each
  without and with ``--smooth``; each the median of ``--passes`` passes, alternated so that
  all see the same machine;
- **what the islands cost**: the localization's time a frame (localized minus rooms alone)
  with the default islands over that with one (target: at most :data:`TARGET_FILTER`, three
  filters' work and little more), and the smoother's (with ``--smooth`` minus without) over
  one island's (target: at most :data:`TARGET_SMOOTH`: the islands share the backward
  trajectories out, so smoothing costs what one island's does);
- **memory**: the peak of the replay's traced allocations (``tracemalloc``, numpy's
  included) with ``--smooth``, localized by default minus rooms alone, per frame of the
  longest drive: with ``--smooth`` every frame's particles are kept until the drive ends
  (target: at most :data:`TARGET_KIB_PER_FRAME` KiB a frame, so that a 2500-frame COLD
  drive stays under 600 MiB).

    python tools/bench/bench_localization.py --workdir /tmp/bench-replay
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import click
from bench_replay import build

#: Targets: the default islands' localization time over one island's, and their smoother's.
TARGET_FILTER = 3.3
TARGET_SMOOTH = 1.2
#: Target: the default localization's ``--smooth`` memory, KiB per frame of a drive.
TARGET_KIB_PER_FRAME = 240

#: name -> the localization's settings (None: rooms alone)
SETTINGS: dict[str, dict[str, int] | None] = {
    "rooms alone": None,
    "localized, 1 island": {"islands": 1},
    "localized (default)": {},
}


def replay_once(log: Path, model: Path, smooth: bool, settings: dict[str, int] | None) -> int:
    from streamplace.replay import ReplayConfig, run_replay
    from streamplace.temporal import LocalizationConfig

    localization = None if settings is None else LocalizationConfig(**settings)
    report, figures = run_replay(
        [log], model, ReplayConfig(smooth=smooth, localization=localization)
    )
    drives = figures["localization"]["drives"]  # type: ignore[index]
    assert bool(drives) == (settings is not None), drives  # the log is localized, or not
    return report.frames


def drive_frames(log: Path) -> int:
    from collections import Counter

    from streamplace.logs import iter_frames

    return max(Counter(f.sequence for f in iter_frames(log)).values())


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@click.option(
    "--workdir",
    type=click.Path(path_type=Path, file_okay=False),
    default=Path("/tmp/bench-replay"),
    show_default=True,
    help="Where the log and the model are made once and kept (bench_replay.py's).",
)
@click.option("--seed", type=int, default=3, show_default=True, help="Procedural lab seed.")
@click.option("--frames", type=int, default=1000, show_default=True, help="Frames of the log.")
@click.option("--passes", type=int, default=3, show_default=True, help="Timed passes of each.")
def main(workdir: Path, seed: int, frames: int, passes: int) -> None:
    from streamplace.cli.process import setup_torch

    setup_torch(1)
    log, _, model = build(workdir, seed, frames, 2)
    times: dict[tuple[str, bool], list[float]] = {}
    count = 0
    for _ in range(passes):
        for smooth in (False, True):
            for name, settings in SETTINGS.items():
                t = time.perf_counter()
                count = replay_once(log, model, smooth, settings)
                times.setdefault((name, smooth), []).append(time.perf_counter() - t)
    rate = {key: count / statistics.median(ts) for key, ts in times.items()}
    ratio = {key: r / rate[("rooms alone", key[1])] for key, r in rate.items()}
    print(f"log: {log} ({count} frames), 1 torch thread, median of {passes} passes")
    for (name, smooth), r in rate.items():
        shown = f"{name}{', --smooth' if smooth else ''}"
        print(f"{shown:34s} {r:8.1f} frames/s  ratio {ratio[(name, smooth)]:.3f}")
    ms = {key: 1000.0 / r for key, r in rate.items()}  # per frame
    one, default = "localized, 1 island", "localized (default)"
    filter_cost = {n: ms[(n, False)] - ms[("rooms alone", False)] for n in (one, default)}
    smooth_cost = {n: ms[(n, True)] - ms[(n, False)] for n in (one, default)}
    print(
        f"localization a frame: {filter_cost[one]:.2f} ms one island, {filter_cost[default]:.2f} "
        f"ms default: ratio {filter_cost[default] / filter_cost[one]:.2f} (target <= "
        f"{TARGET_FILTER})"
    )
    print(
        f"smoothing a frame: {smooth_cost[one]:.2f} ms one island, {smooth_cost[default]:.2f} ms "
        f"default: ratio {smooth_cost[default] / smooth_cost[one]:.2f} (target <= "
        f"{TARGET_SMOOTH})"
    )
    rooms = traced_peak(log, model, None)
    localized = traced_peak(log, model, {})
    longest = drive_frames(log)
    per_frame = (localized - rooms) / 1024 / longest
    print(
        f"traced peak with --smooth: {rooms / 2**20:.1f} MiB rooms alone, "
        f"{localized / 2**20:.1f} MiB localized; {per_frame:.0f} KiB a frame of the longest "
        f"drive ({longest} frames) (target <= {TARGET_KIB_PER_FRAME})"
    )


def traced_peak(log: Path, model: Path, settings: dict[str, int] | None) -> int:
    """The peak of a ``--smooth`` replay's traced allocations, bytes."""
    import tracemalloc

    tracemalloc.start()
    try:
        replay_once(log, model, True, settings)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


if __name__ == "__main__":
    main()
