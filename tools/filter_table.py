"""The filter's table: per frame, filtered, 2 s lag and smoothed accuracy of the default model
on procedural labs and on the real-trajectory twins, with the summary rows of docs/measurements.md.

Procedural: each lab's run 1 cloudy (one frame in two) trains the model, run 2 cloudy, night
and sunny test it. Real trajectories (``--cold-logs``, the logs ``tools/render_eval_set.py
--cold ../shared/data/cold-samples --runs 1,2 --every 2`` writes): each sequence's run 1
cloudy trains, its run 2 tests (same path), and across sequences of one lab part.
Models and logs are kept in ``--workdir`` and reused. Beside each drive, its hindsight
ceiling (:func:`streamplace.evaluate.hindsight.hindsight_hmm`: the best plain HMM on a grid
chosen with the drive's own labels, as ``evaluate`` reports it); a drive whose ceiling is
below its per-frame accuracy is one that no filter of that family lifts.

    PYTHONPATH=. python tools/filter_table.py --workdir /tmp/filter-table \\
        --cold-logs /tmp/evalset/logs
"""

from __future__ import annotations

import functools
import math
import statistics
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import click
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from streamplace.replay import FrameResult

#: (training sequence, test sequence) pairs across sequences of one part (COLD's parts:
#: freiburg seq1, seq2 are A; saarbruecken seq1, seq2 are A, seq3, seq4 B).
CROSS = (
    ("freiburg_seq1", "freiburg_seq2"),
    ("saarbruecken_seq1", "saarbruecken_seq2"),
    ("saarbruecken_seq3", "saarbruecken_seq4"),
)
TESTS = (("cloudy", 2), ("night", 2), ("sunny", 2))

#: name, per frame, filtered, 2 s lag, smoothed, delay at true changes (s), hindsight ceiling
Row = tuple[str, float, float, float, float, float | None, float | None]


class Frames:
    """A replay sink keeping what the tools need of each frame: its posterior (None:
    skipped), the interval and odometry distance since the drive's previous frame (NaN:
    unknown), whether it starts a drive, and its true room."""

    def __init__(self) -> None:
        self.posteriors: list[NDArray[np.float64] | None] = []
        self.gap_s: list[float] = []
        self.moved_m: list[float] = []
        self.new_drive: list[bool] = []
        self.truth: list[int | None] = []

    def start(self, info: object) -> None:
        pass

    def frame(self, result: FrameResult) -> None:
        self.posteriors.append(result.posterior)
        self.gap_s.append(result.gap_s)
        self.moved_m.append(math.nan if result.moved_m is None else result.moved_m)
        self.new_drive.append(result.new_drive)
        self.truth.append(result.truth)

    def lagged(self, result: object) -> None:
        pass

    def smoothed(self, result: object) -> None:
        pass

    def finish(self, summary: object) -> None:
        pass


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


@functools.cache
def room_prior(model: Path) -> list[float] | None:
    """The room prior ``model`` stores (None: no calibration), read once per model file."""
    from streamplace.classifier.modelfile import load_model

    calibration = load_model(model).calibration
    return None if calibration is None else [float(p) for p in calibration.prior]


#: the kinds of drive, each with its title in the summary rows
KINDS = {
    "procedural": "procedural",
    "same": "real paths, same path",
    "cross": "real paths, across sequences",
}


class Drive(NamedTuple):
    """One test drive of the table: its name, kind (a key of KINDS), log and model."""

    name: str
    kind: str
    log: Path
    model: Path


def drives(workdir: Path, labs: str, cold_logs: Path | None) -> Iterator[Drive]:
    """The table's drives, in its order, rendering logs and training models on first use."""
    for lab in (int(x) for x in labs.split(",")):
        train_log = procedural_log(workdir, lab, "cloudy", 1)
        model = model_for(workdir, f"twin{lab}", train_log)
        for condition, run in TESTS:
            log = procedural_log(workdir, lab, condition, run)
            yield Drive(f"twin{lab} {condition}{run}", "procedural", log, model)
    if cold_logs is None:
        return
    sequences = sorted(p.name[: -len("_cloudy1.mcap")] for p in cold_logs.glob("*_cloudy1.mcap"))
    pairs = [(s, s) for s in sequences] + [p for p in CROSS if p[0] in sequences]
    for train, test in pairs:
        model = model_for(workdir, train, cold_logs / f"{train}_cloudy1.mcap")
        for condition, run in TESTS:
            log = cold_logs / f"{test}_{condition}{run}.mcap"
            kind = "same" if train == test else "cross"
            yield Drive(f"{train} -> {test} {condition}{run}", kind, log, model)


def replayed(
    name: str,
    log: Path,
    model: Path,
    observation: str = "fitted",
    localize: bool = True,
    seed: int = 0,
) -> Row:
    from streamplace.evaluate.hindsight import hindsight_hmm
    from streamplace.replay import ReplayConfig, run_replay
    from streamplace.temporal import HMM, LocalizationConfig

    config = ReplayConfig(
        lag=2.0,
        smooth=True,
        observation=HMM() if observation == "hmm" else None,
        localization=LocalizationConfig(seed=seed) if localize else None,
    )
    kept = Frames()
    _, figures = run_replay([log], model, config, sinks=[kept])
    prior = room_prior(model)
    posteriors = [None if p is None else p.tolist() for p in kept.posteriors]
    best = None if prior is None else hindsight_hmm(posteriors, kept.truth, prior)
    ceiling: float | None = None if best is None else float(best["accuracy"])
    a = figures["accuracy"]
    delays = figures["delay_at_room_changes"]
    assert isinstance(a, dict)  # the log has labelled frames
    assert isinstance(delays, dict)
    delay: float | None = delays["filtered"]["median_s"]
    row: Row = (name, a["per_frame"], a["filtered"], a["lagged"], a["smoothed"], delay, ceiling)
    shown = "none" if ceiling is None else f"{100 * ceiling:.1f}"
    print(
        f"{name}: per frame {100 * row[1]:.1f}, filtered {100 * row[2]:.1f}, 2 s lag "
        f"{100 * row[3]:.1f}, smoothed {100 * row[4]:.1f}, delay {delay} s, "
        f"hindsight HMM {shown}",
        flush=True,
    )
    return row


def summary(title: str, rows: list[Row]) -> str:
    """One row of the table in docs/measurements.md."""
    n = len(rows)
    filt = [r[2] - r[1] for r in rows]
    smooth = [r[4] - r[1] for r in rows]
    share = [(r[3] - r[1]) / (r[4] - r[1]) for r in rows if r[4] > r[1]]
    delays = [r[5] for r in rows if r[5] is not None]
    ceiling = [r[6] - r[1] for r in rows if r[6] is not None]
    return (
        f"| {title} ({n}) | {sum(g >= 0 for g in filt)}/{n} | "
        f"{100 * statistics.mean(filt):+.1f} | {100 * min(filt):+.1f} | "
        f"{sum(g >= 0 for g in smooth)}/{n} | {100 * statistics.mean(smooth):+.1f} | "
        f"{100 * min(smooth):+.1f} | {statistics.median(share):.2f} | "
        f"{statistics.median(delays):.1f} s | "
        f"{sum(g >= 0 for g in ceiling)}/{len(ceiling)} | "
        f"{100 * statistics.mean(ceiling) if ceiling else float('nan'):+.1f} |"
    )


#: The options that say which drives: ``--workdir``, ``--labs``, ``--cold-logs`` (the
#: arguments of :func:`drives`), shared by the tools that walk the table's drives.
DRIVE_OPTIONS = (
    click.option(
        "--workdir",
        type=click.Path(path_type=Path, file_okay=False),
        default=Path("/tmp/filter-table"),
        show_default=True,
        help="Where the procedural renders, logs and models are made once and reused.",
    ),
    click.option("--labs", default="3,5,7,11,13", show_default=True, help="Procedural lab seeds."),
    click.option(
        "--cold-logs",
        type=click.Path(path_type=Path, file_okay=False),
        help="Logs of the real-trajectory twins (render_eval_set.py --cold writes them).",
    ),
)


def drive_options(command: Callable[..., None]) -> Callable[..., None]:
    """``command`` with :data:`DRIVE_OPTIONS`, in that order in its help."""
    for option in reversed(DRIVE_OPTIONS):
        command = option(command)
    return command


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@drive_options
@click.option(
    "--observation",
    type=click.Choice(["fitted", "hmm"]),
    default="fitted",
    show_default=True,
    help="The observation model train fitted (the default filter), or the plain HMM.",
)
@click.option(
    "--localize/--no-localize",
    default=True,
    show_default=True,
    help="Localize on the model's map where a drive has odometry (as replay does), or "
    "filter over rooms alone.",
)
@click.option(
    "--seed",
    type=int,
    default=0,
    show_default=True,
    help="The localization's seed (its particles' draws; the replay's default is 0).",
)
def main(
    workdir: Path, labs: str, cold_logs: Path | None, observation: str, localize: bool, seed: int
) -> None:
    from streamplace.cli.process import setup_torch

    setup_torch(1)

    rows: dict[str, list[Row]] = {kind: [] for kind in KINDS}
    for drive in drives(workdir, labs, cold_logs):
        rows[drive.kind].append(
            replayed(drive.name, drive.log, drive.model, observation, localize, seed)
        )
    print()
    for kind, title in KINDS.items():
        if rows[kind]:
            print(summary(title, rows[kind]))


if __name__ == "__main__":
    main()
