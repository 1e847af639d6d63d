"""``streamplace demo``: the whole pipeline on the embedded default, a procedural twin lab.

1. render a training drive and other drives (COLD's runs K) of one procedural lab, in the
   COLD layout, under cloudy, night and sunny light, and pack each into an MCAP log;
2. train the place model (tiny images, DBN 768-256-128, softmax; thesis §5.4) on the
   training drive, calibrating the Bayes filter on frames held out of it;
3. replay the test drives frame by frame: rejection (§5.5), localization on the training
   drive's map (or, without one, the Bayes filter, eq. 2.7), a
   1 s fixed lag and offline smoothing, into a results log and the Rerun timeline
   ``demo.rrd`` (the default blueprint of :mod:`streamplace.viewer`), and print the table of
   per-frame, rejection, filtered, lagged and smoothed accuracy per drive;
4. run the thesis protocol (:mod:`streamplace.evaluate`) on the demo's logs, reusing the
   model, into ``report/``;
5. draw the first layer's filters, write ``report.json`` and say how to open the timeline.

Everything is seeded, so two runs print the same figures. A second run reuses the renders,
logs and model it finds (each is keyed by what made it) and says so.

The work folder is the demo's own (:mod:`streamplace.outdir`, marker :data:`MARKER`): a new
or empty folder, or one an earlier demo made; another folder only with ``force``, and even
then no file the demo did not write is replaced (each is refused before any work).
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import click

from streamplace import outdir
from streamplace.atomic import atomic_file, file_sha256
from streamplace.classifier.configs import DBNConfig, TrainConfig
from streamplace.classifier.features import Normalization
from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.replay import ReplayConfig, Summary
from streamplace.replay.frames import FrameResult, LaggedResult, ReplayInfo, SmoothedResult
from streamplace.replay.summary import percent

if TYPE_CHECKING:
    from streamplace.classifier.training import TrainReport


@dataclass(frozen=True)
class DemoConfig:
    """What the demo renders and trains; defaults are the embedded default."""

    lab_seed: int = 3  # procedural lab twin3
    train_run: tuple[int, str, int] = (1, "cloudy", 1)  # (sequence, condition, run K)
    test_runs: tuple[tuple[int, str, int], ...] = (  # other drives (K=2), every condition
        (1, "cloudy", 2),
        (1, "night", 2),
        (1, "sunny", 2),
    )
    every: int = 2  # render every 2nd frame (~2.5 frames/s) to keep the demo short
    epochs: tuple[int, ...] = DBNConfig.epochs  # the thesis protocol for the two RBMs
    normalization: Normalization = "local"  # local normalization, the thesis's better choice
    seed: int = 0  # seeds the DBN and the softmax
    lag: float = ReplayConfig.lag  # the fixed-lag smoother's lag, seconds


#: The demo's name as the owner of its work folder (:mod:`streamplace.outdir`).
OWNER = "demo"
#: The marker file of a work folder the demo made.
MARKER = outdir.marker_path(Path(), OWNER).name  # .streamplace-demo.json
#: The work folder's sub-folders the demo makes (all below them is the demo's).
FOLDERS = ("twin", "report")

#: The demo's steps, as it counts them aloud.
STEPS = 5

_ROWS = (
    ("per_frame", "per frame (no threshold)"),
    ("accepted", f"with {REJECT_THRESHOLD} rejection"),
    ("filtered", "Bayes filter"),
    ("lagged", "1 s fixed lag"),
    ("smoothed", "smoothed (offline)"),
)


def run_demo(
    workdir: Path,
    config: DemoConfig = DemoConfig(),  # frozen, so one shared default is safe
    *,
    progress: bool | None = None,
    force: bool = False,
) -> int:
    """Run the demo in ``workdir``: 0 on success (errors raise). The folder is checked,
    and every file the demo will write there, before any work (:func:`claim_workdir`)."""
    claim_workdir(workdir, config, force=force)
    show = sys.stderr.isatty() if progress is None else progress
    with outdir.sealing(workdir, OWNER):  # each file written is provably the demo's
        return _run_steps(workdir, config, show)


def _run_steps(workdir: Path, config: DemoConfig, show: bool) -> int:
    """The demo's five steps in its claimed work folder."""
    from streamplace.classifier.training import draw_filters
    from streamplace.twin.plans.procedural import lab_name

    lab = lab_name(config.lab_seed)
    click.echo(f"1/{STEPS} rendering and packing procedural lab {lab} (1 frame in {config.every})")
    logs = {key: _log(workdir, config, key, show) for key in (config.train_run, *config.test_runs)}
    train_log = logs[config.train_run]

    models = _train(workdir, config, train_log, show)

    click.echo(
        f"3/{STEPS} replaying the test drives: rejection, localization on the training map "
        "(or the Bayes filter), lag, smoothing"
    )
    tests = [logs[k] for k in config.test_runs]
    results = _replay(workdir, tests, models[0], ReplayConfig(lag=config.lag, smooth=True))
    click.echo(_table(results))
    click.echo(f"    wrote {workdir / 'demo.results.mcap'} and {workdir / 'demo.rrd'}")

    click.echo(f"4/{STEPS} the thesis protocol on the demo's logs (streamplace evaluate)")
    report_dir = _evaluate(workdir, train_log, tests, models, config, show)

    click.echo(f"5/{STEPS} drawing the first layer's filters")
    draw_filters(models[0], workdir / "filters.png", force=True)
    _write_report(workdir, config, models[0], results)
    outdir.record(workdir, OWNER, outputs(workdir, config))
    click.echo(
        f"\nOpen the timeline:  rerun {workdir / 'demo.rrd'}\n"
        f"Read the report:    {report_dir / 'report.md'}"
    )
    return 0


def _train(workdir: Path, config: DemoConfig, train_log: Path, show: bool) -> tuple[Path, Path]:
    """Step 2: the place model and its thesis-mode (frozen-code) twin, trained on the
    training drive (DBN, softmax, fine-tuning, calibration; thesis §5.4), or reused when
    ``.model.key`` says they were trained on the same log with the same settings."""
    from streamplace.classifier.training import train_model
    from streamplace.evaluate.cache import cache_key

    dbn_config = DBNConfig(
        epochs=config.epochs, normalization=config.normalization, seed=config.seed
    )
    model_path = workdir / "model.safetensors"
    frozen_path = workdir / "model.frozen.safetensors"
    stamp = workdir / ".model.key"
    train_config = TrainConfig(dbn=dbn_config)
    # the evaluation cache's key: a new streamplace (calibration, model format) trains again
    key = cache_key({"train_log": file_sha256(train_log), "train": asdict(train_config)})
    click.echo(
        f"2/{STEPS} training the place model on {train_log.name} "
        f"(DBN 768-256-128, {config.epochs[0]}+{config.epochs[1]} epochs, softmax, "
        "fine-tuning, calibration)"
    )
    fresh = model_path.is_file() and frozen_path.is_file() and stamp.is_file()
    if fresh and stamp.read_text() == key:
        click.echo(f"    reusing {model_path} (same training log and settings)")
        return model_path, frozen_path
    report = train_model(
        [train_log],
        model_path,
        train_config,
        force=True,
        progress=show,
        frozen_output=frozen_path,
    )
    with atomic_file(stamp) as stream:
        stream.write(key.encode())
    _say_trained(report, model_path)
    return model_path, frozen_path


def _say_trained(report: TrainReport, model_path: Path) -> None:
    """What the training did: the fine-tuning (thesis §2.4.6), the observation model and
    the filter's calibration, fitted on the held-out frames."""
    assert report.calibration is not None
    assert report.training is not None
    tuned = report.training.fine_tune
    fit = report.calibration.observation
    if tuned is not None:
        click.echo(
            f"    fine-tuned {tuned.max_epochs} epochs (weight decay {tuned.weight_decay:g}, "
            f"chosen on held-out frames; frames varied by "
            f"{', '.join(report.training.augment.parts) or 'nothing'})"
        )
    if fit is not None:
        shown = ", ".join(f"{k} {v:.3g}" for k, v in fit.parameters if v is not None)
        click.echo(
            f"    observation model {fit.name} ({shown}; temperature {fit.temperature:.3g}, "
            f"prior exponent {fit.prior_exponent:.3g}), fitted on the held-out frames"
        )
    click.echo(
        f"    wrote {model_path}; rooms {', '.join(report.rooms)}; the plain HMM's "
        f"temperature {report.calibration.temperature:.3g}, prior exponent "
        f"{report.calibration.prior_exponent:.3g}, from {report.calibration.held_out} "
        "held-out frames"
    )
    click.echo(f"    {report.maps_line()}")


def _write_report(
    workdir: Path, config: DemoConfig, model_path: Path, results: dict[str, dict[str, object]]
) -> None:
    """``report.json``: the demo's settings, its model, and each test drive's figures."""
    report_path = workdir / "report.json"
    doc = {
        "config": asdict(config),
        "model": str(model_path),
        "rooms": next(iter(results.values()))["rooms"],
        "tests": results,
    }
    with atomic_file(report_path) as stream:
        stream.write((json.dumps(doc, indent=2, sort_keys=True) + "\n").encode())
    click.echo(f"wrote {report_path}")


def outputs(workdir: Path, config: DemoConfig) -> list[Path]:
    """The files the demo writes in ``workdir`` (besides its :data:`FOLDERS`)."""
    from streamplace.cold import sequence_name
    from streamplace.twin.plans.procedural import lab_name

    lab = lab_name(config.lab_seed)
    logs = [
        workdir / f"{lab}-{sequence_name(n, c, k)}.mcap"
        for n, c, k in (config.train_run, *config.test_runs)
    ]
    names = ["model.safetensors", "model.frozen.safetensors", ".model.key"]
    names += ["demo.results.mcap", "demo.rrd", "filters.png", "report.json"]
    return [*(workdir / n for n in names), *logs]


def claim_workdir(workdir: Path, config: DemoConfig, *, force: bool = False) -> None:
    """Take ``workdir`` for the demo and every file it will write there, or refuse in one
    line: a folder neither new, empty nor made by a demo (unless ``force``), and a file of
    one of the demo's names that the demo did not write or that changed since (``force`` or
    not)."""
    outdir.claim_folder(workdir, OWNER, force=force, what="the work folder")
    outdir.reserve(workdir, OWNER, outputs(workdir, config), [workdir / f for f in FOLDERS])


class _PerLog:
    """A sink that keeps one :class:`Summary` per input log of a replay."""

    def __init__(self, count: int) -> None:
        self.summaries = [Summary() for _ in range(count)]
        self._log_of: dict[int, int] = {}

    def start(self, info: ReplayInfo) -> None:
        for s in self.summaries:
            s.start(info)

    def frame(self, result: FrameResult) -> None:
        self._log_of[result.frame] = result.log
        self.summaries[result.log].frame(result)

    def lagged(self, result: LaggedResult) -> None:
        self.summaries[self._log_of[result.frame]].lagged(result)

    def smoothed(self, result: SmoothedResult) -> None:
        log = self._log_of[int(result.indices[0])]
        self.summaries[log].smoothed(result)

    def finish(self, summary: dict[str, object]) -> None:
        pass


def _replay(
    workdir: Path, tests: list[Path], model: Path, config: ReplayConfig
) -> dict[str, dict[str, object]]:
    """One replay of every test drive into the results log and ``demo.rrd``; the figures of
    each drive (frame indices run on over the drives, and each drive resets the belief)."""
    from streamplace.replay import ReplayOutputs, replay
    from streamplace.viewer import open_rerun

    per_log = _PerLog(len(tests))
    outputs = ReplayOutputs(
        out=workdir / "demo.results.mcap",
        rrd=workdir / "demo.rrd",
        force=True,
        open_rerun=open_rerun,
    )
    replay(tests, model, [per_log], config, outputs=outputs)
    out: dict[str, dict[str, object]] = {}
    for log, summary in zip(tests, per_log.summaries, strict=True):
        out[log.name] = summary.figures()
    return out


def _evaluate(
    workdir: Path,
    train_log: Path,
    tests: list[Path],
    models: tuple[Path, Path],
    config: DemoConfig,
    show: bool,
) -> Path:
    """The evaluation report of the demo's logs: the training condition's column, the
    demo's model and its thesis-mode twin reused, with the scikit-learn baselines on its
    codes and on the tiny images."""
    from streamplace.evaluate import EvaluateConfig, TrainedModel, evaluate

    report_dir = workdir / "report"
    train_condition = config.train_run[1]
    report = evaluate(
        [train_log, *tests],
        report_dir,
        EvaluateConfig(
            epochs=config.epochs,
            normalizations=(config.normalization,),
            conditions=(train_condition,),
            lag=config.lag,
            seed=config.seed,
        ),
        trained=[TrainedModel(train_log, models[0], frozen=models[1])],
        progress=show,
    )
    click.echo(f"    wrote {report_dir / 'report.md'} ({report.work.describe()})")
    return report_dir


def _log(workdir: Path, config: DemoConfig, key: tuple[int, str, int], show: bool) -> Path:
    """The packed log of one drive, rendered and packed unless already there."""
    from streamplace.cold import sequence_name
    from streamplace.logs.pack import pack
    from streamplace.twin.job import render_sequence
    from streamplace.twin.plans.procedural import lab_name
    from streamplace.twin.request import RenderRequest

    number, condition, run = key
    lab = lab_name(config.lab_seed)
    twin = workdir / "twin"
    folder = twin / lab / sequence_name(number, condition, run)
    log = workdir / f"{lab}-{folder.name}.mcap"
    if (folder / "localization" / "places.lst").is_file():
        click.echo(f"    reusing {folder}")
    else:
        request = RenderRequest(
            twin,
            condition,
            procedural=config.lab_seed,
            sequence=number,
            run=run,
            every=config.every,
            progress=show,
        )
        folder, count = render_sequence(request)
        click.echo(f"    rendered {count} frames into {folder}")
        log.unlink(missing_ok=True)
    if log.is_file():
        click.echo(f"    reusing {log}")
    else:
        report = pack([folder], log, progress=show)
        click.echo(f"    packed {report.frames} frames into {log}")
    return log


def _table(results: dict[str, dict[str, object]]) -> str:
    names = list(results)
    width = max(len(n) for n in names)
    head = f"    {'accuracy':<26}" + "".join(
        f" {n.removesuffix('.mcap'):>{width - 5}}" for n in names
    )
    lines = [head]
    for key, label in _ROWS:
        cells = []
        for n in names:
            acc = results[n].get("accuracy", {})
            assert isinstance(acc, dict)
            cells.append(f" {percent(acc.get(key)):>{width - 5}}")
        lines.append(f"    {label:<26}" + "".join(cells))
    accepted = "".join(f" {percent(results[n].get('acceptance')):>{width - 5}}" for n in names)
    lines.append(f"    {f'acceptance at {REJECT_THRESHOLD}':<26}" + accepted)
    changes = []
    for n in names:
        ch = results[n].get("room_changes_per_100_frames", {})
        assert isinstance(ch, dict)
        changes.append(
            f" {ch.get('per_frame', 0):.1f}/{ch.get('filtered', 0):.1f}/{ch.get('truth', 0):.1f}"
        )
    lines.append(
        f"    {'changes/100 (frame/filt/true)':<26}" + "".join(f"{c:>{width - 4}}" for c in changes)
    )
    delays = []
    for n in names:
        d = results[n].get("delay_at_room_changes", {})
        assert isinstance(d, dict)
        cells = [d.get(s, {}).get("median_s") for s in ("filtered", "lagged", "smoothed")]
        delays.append(" " + "/".join("-" if c is None else f"{c:.1f}" for c in cells))
    lines.append(
        f"    {'delay s (filt/lag/smooth)':<26}" + "".join(f"{c:>{width - 4}}" for c in delays)
    )
    runs = []
    for n in names:
        e = results[n].get("error_runs", {})
        assert isinstance(e, dict)
        got = e.get("per_frame") or {}
        length, share = got.get("mean_length"), got.get("share_in_long_runs")
        runs.append(" -" if length is None else f" {length:.1f} fr, {percent(share)}")
    lines.append(
        f"    {'error runs (mean, >=5 fr)':<26}" + "".join(f"{c:>{width - 4}}" for c in runs)
    )
    return "\n".join(lines)
