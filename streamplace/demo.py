"""``streamplace demo``: the main job end to end on the embedded default, a procedural twin.

1. render a training drive and other drives (COLD's runs K) of one procedural lab, in the
   COLD layout, under cloudy, night and sunny light;
2. pack each into an MCAP log and summarize the training log;
3. train the place model (tiny images, DBN 768-256-128, softmax) on the training log;
4. classify every frame of the test logs, with and without the 0.55 rejection;
5. draw the first layer's filters, and write ``report.json``.

Everything is seeded, so two runs print the same figures. Re-running reuses the rendered
sequences already in the work folder; the logs, model and report are rewritten.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import click
import numpy as np
from numpy.typing import NDArray

from streamplace.classifier.features import Normalization
from streamplace.classifier.model import PlaceModel
from streamplace.classifier.scoring import FrameScores, score_frames
from streamplace.logs.info import format_summary, summarize
from streamplace.logs.pack import pack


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
    epochs: tuple[int, int] = (300, 100)  # the thesis protocol for the two RBMs
    normalization: Normalization = "local"  # local normalization, the thesis's better choice
    seed: int = 0  # seeds the DBN and the softmax


@dataclass(frozen=True)
class RunScore:
    log: str
    frames: int
    accuracy: float  #: fraction of frames whose most probable room is right
    accepted: float  #: fraction of frames whose max posterior reaches the threshold
    accuracy_accepted: float  #: accuracy over the accepted frames
    majority: float  #: accuracy of always answering the commonest training room


def score(model: PlaceModel, pixels: NDArray[np.float32], rooms: tuple[str, ...]) -> FrameScores:
    """:func:`score_frames` of ``model`` on tiny images with their true rooms."""
    index = {label: i for i, label in enumerate(model.labels)}
    truth = np.array([index.get(room, -1) for room in rooms], dtype=np.int64)
    return score_frames(model.posterior(pixels), truth)


def run_demo(
    workdir: Path,
    config: DemoConfig = DemoConfig(),  # frozen, so one shared default is safe
    *,
    progress: bool | None = None,
) -> int:
    from streamplace.classifier.dbn import DBNConfig
    from streamplace.classifier.model import fit_place_model
    from streamplace.classifier.modelfile import save_model
    from streamplace.classifier.softmax import SoftmaxConfig
    from streamplace.classifier.training import draw_filters
    from streamplace.classifier.trainingset import read_training_set
    from streamplace.twin.job import render_sequence
    from streamplace.twin.procedural import lab_name

    show = sys.stderr.isatty() if progress is None else progress
    twin = workdir / "twin"
    logs: dict[tuple[int, str, int], Path] = {}
    lab = lab_name(config.lab_seed)
    click.echo(f"1/5 rendering procedural lab {lab} (1 frame in {config.every})")
    for number, condition, run in (config.train_run, *config.test_runs):
        folder = twin / lab / f"seq{number}_{condition}{run}"
        if not (folder / "localization" / "places.lst").is_file():
            folder, count = render_sequence(
                twin,
                procedural=config.lab_seed,
                sequence=number,
                run=run,
                condition=condition,
                every=config.every,
                progress=progress,
            )
            click.echo(f"    rendered {count} frames into {folder}")
        else:
            click.echo(f"    reusing {folder}")
        log = workdir / f"{lab}-{folder.name}.mcap"
        report = pack([folder], log, force=True, progress=progress)
        click.echo(f"    packed {report.frames} frames into {log}")
        logs[(number, condition, run)] = log

    train_log = logs[config.train_run]
    click.echo(f"2/5 the training log\n{_indent(format_summary(summarize(train_log)))}")

    click.echo(
        f"3/5 training the place model on {train_log.name} "
        f"(DBN 768-256-128, {config.epochs[0]}+{config.epochs[1]} epochs, softmax)"
    )
    data = read_training_set([train_log], progress=show)
    dbn_config = DBNConfig(
        epochs=config.epochs, normalization=config.normalization, seed=config.seed
    )
    model, errors = fit_place_model(
        data.pixels, data.rooms, dbn_config, SoftmaxConfig(), progress=show
    )
    model_path = workdir / "model.safetensors"
    save_model(model, model_path, force=True)
    click.echo(
        f"    wrote {model_path}; rooms {', '.join(model.labels)}; final reconstruction "
        f"error {errors[0][-1]:.4f} (layer 1), {errors[1][-1]:.4f} (layer 2)"
    )

    click.echo("4/5 classifying the test drives frame by frame")
    scores = []
    train_acc = score(model, data.pixels, data.rooms).accuracy
    click.echo(f"    {'log':<32} {'frames':>6} {'accuracy':>9} {'accepted':>9} {'acc@0.55':>9}")
    click.echo(f"    {train_log.name:<32} {len(data.rooms):>6} {train_acc:>9.1%}   (training data)")
    for key in config.test_runs:
        test = read_training_set([logs[key]], progress=show)
        acc, accepted, acc_accepted = score(model, test.pixels, test.rooms)
        majority = test.rooms.count(max(set(data.rooms), key=data.rooms.count)) / len(test.rooms)
        scores.append(
            RunScore(logs[key].name, len(test.rooms), acc, accepted, acc_accepted, majority)
        )
        click.echo(
            f"    {logs[key].name:<32} {len(test.rooms):>6} {acc:>9.1%} "
            f"{accepted:>9.1%} {acc_accepted:>9.1%}"
        )
    commonest = max(set(data.rooms), key=data.rooms.count)
    click.echo(
        f"    (always answering the commonest training room, {commonest}, would score "
        + ", ".join(f"{s.majority:.1%}" for s in scores)
        + " on the test drives)"
    )

    click.echo("5/5 drawing the first layer's filters")
    draw_filters(model_path, workdir / "filters.png", force=True)
    report_path = workdir / "report.json"
    report_path.write_text(
        json.dumps(
            {
                "config": asdict(config),
                "model": str(model_path),
                "rooms": list(model.labels),
                "training_accuracy": train_acc,
                "tests": [asdict(s) for s in scores],
            },
            indent=2,
        )
        + "\n"
    )
    click.echo(f"wrote {report_path}")
    return 0


def _indent(text: str) -> str:
    return "\n".join("    " + line for line in text.splitlines())
