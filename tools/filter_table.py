"""The filter's table: per frame, filtered, 2 s lag and smoothed accuracy of the default model
on procedural labs and on the real-trajectory twins, with the summary rows the README gives.

Procedural: each lab's run 1 cloudy (one frame in two) trains the model, run 2 cloudy, night
and sunny test it. Real trajectories (``--cold-logs``, the logs ``tools/render_eval_set.py
--cold ../shared/data/cold-samples --runs 1,2 --every 2`` writes): each sequence's run 1
cloudy trains, its run 2 tests (same path), and across sequences of one lab part.
Models and logs are kept in ``--workdir`` and reused.

    PYTHONPATH=. python tools/filter_table.py --workdir /tmp/filter-table \\
        --cold-logs /tmp/evalset/logs
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

#: (training sequence, test sequence) pairs across sequences of one part (COLD's parts:
#: freiburg seq1, seq2 are A; saarbruecken seq1, seq2 are A, seq3, seq4 B).
CROSS = (
    ("freiburg_seq1", "freiburg_seq2"),
    ("saarbruecken_seq1", "saarbruecken_seq2"),
    ("saarbruecken_seq3", "saarbruecken_seq4"),
)
TESTS = (("cloudy", 2), ("night", 2), ("sunny", 2))

Row = tuple[str, float, float, float, float, float | None]  # name, pf, filt, lag, smooth, delay


def procedural_log(workdir: Path, lab: int, condition: str, run: int) -> Path:
    from streamplace.logs.pack import pack
    from streamplace.twin import RenderRequest
    from streamplace.twin.job import render_sequence

    out = workdir / "logs" / f"twin{lab}_{condition}{run}.mcap"
    if not out.exists():
        request = RenderRequest(
            workdir / "twin", procedural=lab, condition=condition, run=run, every=2
        )
        folder, _ = render_sequence(request)
        out.parent.mkdir(parents=True, exist_ok=True)
        pack([folder], out, force=True)
    return out


def model_for(workdir: Path, name: str, log: Path) -> Path:
    from streamplace.classifier.training import train_model

    model = workdir / "models" / f"{name}.safetensors"
    if not model.exists():
        model.parent.mkdir(parents=True, exist_ok=True)
        train_model([log], model)
    return model


def replayed(name: str, log: Path, model: Path, observation: str = "fitted") -> Row:
    from streamplace.replay import ReplayConfig, run_replay
    from streamplace.temporal import HMM

    config = ReplayConfig(lag=2.0, smooth=True, observation=HMM() if observation == "hmm" else None)
    _, figures = run_replay([log], model, config)
    a = figures["accuracy"]
    delay = figures["delay_at_room_changes"]["filtered"]["median_s"]  # type: ignore[index]
    row = (name, a["per_frame"], a["filtered"], a["lagged"], a["smoothed"], delay)  # type: ignore[index]
    print(
        f"{name}: per frame {100 * row[1]:.1f}, filtered {100 * row[2]:.1f}, 2 s lag "
        f"{100 * row[3]:.1f}, smoothed {100 * row[4]:.1f}, delay {delay} s",
        flush=True,
    )
    return row  # type: ignore[return-value]


def summary(title: str, rows: list[Row]) -> str:
    """One row of the README's table."""
    n = len(rows)
    filt = [r[2] - r[1] for r in rows]
    smooth = [r[4] - r[1] for r in rows]
    share = [(r[3] - r[1]) / (r[4] - r[1]) for r in rows if r[4] > r[1]]
    delays = [r[5] for r in rows if r[5] is not None]
    return (
        f"| {title} ({n}) | {sum(g >= 0 for g in filt)}/{n} | "
        f"{100 * statistics.mean(filt):+.1f} | {100 * min(filt):+.1f} | "
        f"{sum(g >= 0 for g in smooth)}/{n} | {100 * statistics.mean(smooth):+.1f} | "
        f"{100 * min(smooth):+.1f} | {statistics.median(share):.2f} | "
        f"{statistics.median(delays):.1f} s |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workdir", type=Path, default=Path("/tmp/filter-table"))
    parser.add_argument("--labs", default="3,5,7,11,13", help="procedural lab seeds")
    parser.add_argument("--cold-logs", type=Path, help="logs of the real-trajectory twins")
    parser.add_argument(
        "--observation",
        choices=("fitted", "hmm"),
        default="fitted",
        help="the observation model train fitted (the default filter), or the plain HMM",
    )
    args = parser.parse_args()

    import torch

    torch.set_flush_denormal(True)
    torch.set_num_threads(1)

    procedural: list[Row] = []
    for lab in (int(x) for x in args.labs.split(",")):
        train = procedural_log(args.workdir, lab, "cloudy", 1)
        model = model_for(args.workdir, f"twin{lab}", train)
        for condition, run in TESTS:
            log = procedural_log(args.workdir, lab, condition, run)
            procedural.append(replayed(f"twin{lab} {condition}{run}", log, model, args.observation))
    same: list[Row] = []
    cross: list[Row] = []
    if args.cold_logs is not None:
        sequences = sorted(
            p.name[: -len("_cloudy1.mcap")] for p in args.cold_logs.glob("*_cloudy1.mcap")
        )
        pairs = [(s, s) for s in sequences] + [p for p in CROSS if p[0] in sequences]
        for train, test in pairs:
            model = model_for(args.workdir, train, args.cold_logs / f"{train}_cloudy1.mcap")
            for condition, run in TESTS:
                log = args.cold_logs / f"{test}_{condition}{run}.mcap"
                row = replayed(f"{train} -> {test} {condition}{run}", log, model, args.observation)
                (same if train == test else cross).append(row)
    print()
    for title, rows in (
        ("procedural", procedural),
        ("real paths, same path", same),
        ("real paths, across sequences", cross),
    ):
        if rows:
            print(summary(title, rows))


if __name__ == "__main__":
    main()
