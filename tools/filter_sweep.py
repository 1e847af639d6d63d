"""Sweep the Bayes filter's settings on labelled logs: how far can the filter go?

Every point of the sweep is one real replay (:func:`streamplace.replay.run_replay`, the
code path of ``streamplace replay``) of each log on its own, with a likelihood temperature
``T`` and prior exponent ``b`` (Hasasneh 2012 eq. 2.7 with the tempered posterior divided
by the class prior to the power b), a transition model (the model file's learned
transitions, or a uniform stay probability as in Wu et al. 2009) and the odometry-aware
model on or off. For each log and point it prints the gains over per-frame accuracy of the
filtered, fixed-lag and smoothed decisions and the filtered room changes over the truth's,
and marks the targets the replay aims at:

- filtered >= per-frame + 5 points, smoothed >= per-frame + 8,
- the fixed-lag decision within 1.5 points of the smoothed one,
- filtered room changes <= 3 x the truth's.

It also prints how the per-frame errors fall into runs of consecutive wrong frames (the
replay's own ``error_runs`` figures, :mod:`streamplace.replay.summary`: the errors, the
runs, their mean length and the share of the errors in runs of 5 frames or more): an error
run longer than the lag cannot be repaired by a causal filter without also delaying every
true room change by as long (Shkurti 2013 sec. 2.2 on filtering against smoothing). The
sweep chooses settings *on the logs it scores*, so its best points are upper bounds for
those settings, not figures to report as the filter's accuracy.

    PYTHONPATH=. python tools/filter_sweep.py streamplace-demo/model.safetensors \\
        streamplace-demo/twin3-seq1_{cloudy,night,sunny}2.mcap
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path
from typing import Any

import click

TARGETS = {"filtered": 5.0, "smoothed": 8.0, "lag_gap": 1.5, "changes": 3.0}


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@click.argument("model", type=click.Path(path_type=Path))
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--temperatures", default="1,2,4,8", show_default=True, help="Likelihood temperatures T."
)
@click.option(
    "--prior-exponents", default="0.25,0.5,1", show_default=True, help="Prior exponents b."
)
@click.option(
    "--transitions",
    default="learned,0.95,0.99",
    show_default=True,
    help="Transition models: learned (the model file's), or a stay probability.",
)
@click.option("--lag", type=float, default=1.0, show_default=True, help="Fixed lag, seconds.")
def main(
    model: Path,
    logs: tuple[Path, ...],
    temperatures: str,
    prior_exponents: str,
    transitions: str,
    lag: float,
) -> None:
    from streamplace.cli.process import setup_torch
    from streamplace.console import guarded

    setup_torch(1)

    sys.exit(
        guarded(lambda: sweep(model, list(logs), temperatures, prior_exponents, transitions, lag))
    )


def sweep(
    model: Path,
    logs: list[Path],
    temperatures: str,
    prior_exponents: str,
    transitions: str,
    lag: float,
) -> int:
    """Print each log's error runs and its table of sweep points (the module docstring)."""
    from streamplace.errors import UsageError
    from streamplace.replay import ReplayConfig, run_replay
    from streamplace.replay.summary import LONG_RUN

    try:
        ts = [float(t) for t in temperatures.split(",")]
        bs = [float(b) for b in prior_exponents.split(",")]
        kinds = transitions.split(",")
        for kind in kinds:
            if kind != "learned":
                float(kind)  # a stay probability
    except ValueError as exc:
        raise UsageError(f"a sweep list holds something other than numbers ({exc})") from None
    for log in logs:
        _, plain = run_replay([log], model, ReplayConfig(lag=lag))
        by_stream = plain.get("error_runs")  # absent without labelled frames
        runs: dict[str, Any] | None = (
            by_stream.get("per_frame") if isinstance(by_stream, dict) else None
        )
        if runs is None:
            print(f"\n{log.name}: no labelled frames; nothing to score")
            continue
        share = runs["share_in_long_runs"]
        mean = runs["mean_length"]
        print(
            f"\n{log.name}: {runs['errors']} per-frame errors in {runs['runs']} runs"
            + ("" if mean is None else f" (mean {mean:.1f} frames)")
            + ("" if share is None else f"; {100 * share:.0f}% in runs of {LONG_RUN}+ frames")
        )
        print(
            f"{'T':>5} {'b':>5} {'transitions':>11} {'odom':>4}  "
            "filtered  lag  smoothed  changes  met"
        )
        best = {"filtered": -float("inf"), "smoothed": -float("inf")}
        base = 0.0
        grid = itertools.product(ts, bs, kinds, (True, False))
        for t, b, kind, odometry in grid:
            config = ReplayConfig(
                temperature=t,
                prior_exponent=b,
                transitions="learned" if kind == "learned" else "stay",
                stay=0.95 if kind == "learned" else float(kind),
                odometry=odometry,
                lag=lag,
                smooth=True,
            )
            _, figures = run_replay([log], model, config)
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
    main()
