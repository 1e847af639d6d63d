"""Sweep the Bayes filter's settings on labelled logs: how far can the filter go?

Every point of the sweep is one real replay (:func:`streamplace.replay.run_replay`, the
code path of ``streamplace replay``) of each log on its own, with a likelihood temperature
``T`` and prior exponent ``b`` (Hasasneh 2012 eq. 2.7 with the tempered posterior divided
by the class prior to the power b), a transition model (the model file's learned
transitions, or a uniform stay probability as in Wu et al. 2009) and the odometry-aware
model on or off. For each log and point it
prints the gains over per-frame accuracy of the filtered, fixed-lag and smoothed decisions
and the filtered room changes over the truth's, and marks the targets the replay aims at:

- filtered >= per-frame + 5 points, smoothed >= per-frame + 8,
- the fixed-lag decision within 1.5 points of the smoothed one,
- filtered room changes <= 3 x the truth's.

It also prints how the per-frame errors are distributed over runs of consecutive wrong
frames: an error run longer than the lag cannot be repaired by a causal filter without
also delaying every true room change by as long (Shkurti 2013 sec. 2.2 on filtering
against smoothing). The sweep chooses settings *on the logs it scores*, so its best points
are upper bounds for those settings, not figures to report as the filter's accuracy.

    PYTHONPATH=. python tools/filter_sweep.py streamplace-demo/model.safetensors \\
        streamplace-demo/twin3-seq1_{cloudy,night,sunny}2.mcap
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

TARGETS = {"filtered": 5.0, "smoothed": 8.0, "lag_gap": 1.5, "changes": 3.0}


def error_runs(wrong: NDArray[np.bool_], drive: NDArray[np.int64]) -> NDArray[np.int64]:
    """Lengths of the runs of consecutive ``wrong`` frames within one drive."""
    out: list[int] = []
    length = 0
    for k in range(len(wrong)):
        if length and (not wrong[k] or drive[k] != drive[k - 1]):
            out.append(length)
            length = 0
        length += bool(wrong[k])
    if length:
        out.append(length)
    return np.array(out, dtype=np.int64)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", type=Path)
    parser.add_argument("logs", type=Path, nargs="+")
    parser.add_argument("--temperatures", default="1,2,4,8")
    parser.add_argument("--prior-exponents", default="0.25,0.5,1")
    parser.add_argument("--transitions", default="learned,0.95,0.99")
    parser.add_argument("--lag", type=float, default=1.0)
    args = parser.parse_args()

    from streamplace.cli.process import setup_torch
    from streamplace.console import guarded

    setup_torch(1)

    return guarded(lambda: sweep(args))


def sweep(args: argparse.Namespace) -> int:
    from streamplace.errors import UsageError
    from streamplace.replay import ReplayConfig, Summary, run_replay

    try:
        temperatures = [float(t) for t in args.temperatures.split(",")]
        exponents = [float(b) for b in args.prior_exponents.split(",")]
        kinds = args.transitions.split(",")
        for kind in kinds:
            if kind != "learned":
                float(kind)  # a stay probability
    except ValueError as exc:
        raise UsageError(f"a sweep list holds something other than numbers ({exc})") from None
    for log in args.logs:
        summary = Summary()
        run_replay([log], args.model, ReplayConfig(lag=args.lag), sinks=[summary])
        labelled = np.array([t is not None for t in summary.truth], dtype=bool)
        if not labelled.any():
            print(f"\n{log.name}: no labelled frames; nothing to score")
            continue
        truth = np.array([-1 if t is None else t for t in summary.truth], dtype=np.int64)
        ids: dict[tuple[int, str], int] = {}
        drive = np.array([ids.setdefault(d, len(ids)) for d in summary.drive], dtype=np.int64)
        runs = error_runs(labelled & (summary.decisions("per_frame") != truth), drive)
        total = max(int(runs.sum()), 1)
        print(
            f"\n{log.name}: {int(runs.sum())} per-frame errors in {runs.size} runs; "
            + ", ".join(
                f"{100 * runs[(runs >= lo) & (runs <= hi)].sum() / total:.0f}% in runs of {name}"
                for lo, hi, name in ((1, 2, "1-2"), (3, 4, "3-4"), (5, 10**9, "5+ frames"))
            )
        )
        print(
            f"{'T':>5} {'b':>5} {'transitions':>11} {'odom':>4}  "
            "filtered  lag  smoothed  changes  met"
        )
        best = {"filtered": -np.inf, "smoothed": -np.inf}
        grid = itertools.product(temperatures, exponents, kinds, (True, False))
        for t, b, kind, odometry in grid:
            config = ReplayConfig(
                temperature=t,
                prior_exponent=b,
                transitions="learned" if kind == "learned" else "stay",
                stay=0.95 if kind == "learned" else float(kind),
                odometry=odometry,
                lag=args.lag,
                smooth=True,
            )
            _, figures = run_replay([log], args.model, config)
            acc = figures["accuracy"]
            changes = figures["room_changes_per_100_frames"]
            assert isinstance(acc, dict)
            assert isinstance(changes, dict)
            base = 100 * acc["per_frame"]
            gain = {s: 100 * acc[s] - base for s in ("filtered", "lagged", "smoothed")}
            ratio = changes["filtered"] / changes["truth"] if changes["truth"] else float("nan")
            met = [
                name
                for name, ok in (
                    ("F", gain["filtered"] >= TARGETS["filtered"]),
                    ("S", gain["smoothed"] >= TARGETS["smoothed"]),
                    ("L", gain["smoothed"] - gain["lagged"] <= TARGETS["lag_gap"]),
                    ("C", ratio <= TARGETS["changes"]),
                )
                if ok
            ]
            best["filtered"] = max(best["filtered"], gain["filtered"])
            best["smoothed"] = max(best["smoothed"], gain["smoothed"])
            print(
                f"{t:>5g} {b:>5g} {kind:>11} {'on' if odometry else 'off':>4}  "
                f"{gain['filtered']:+7.1f} {gain['lagged']:+5.1f} {gain['smoothed']:+8.1f}"
                f"  {'-' if ratio != ratio else f'{ratio:.1f}x':>7}  {''.join(met) or '-'}"
            )
        print(
            f"per frame {base:.1f}%; best filtered gain {best['filtered']:+.1f}, "
            f"best smoothed gain {best['smoothed']:+.1f} over the sweep"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
