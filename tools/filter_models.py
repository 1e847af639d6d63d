"""Measure the filter's observation models (HMM, switching, discounted, dwell) on labs.

For each lab (a folder of logs: one ``*cloudy1*`` training drive, and the test drives
``*cloudy2*``, ``*night2*``, ``*sunny2*``):

1. the current place model is trained on the training drive (``--trainer``, default the
   library's ``train_model`` with the demo's DBN settings), or taken from ``--model-path``;
2. held-out posteriors on the training drive: it is cut into blocks of ``--block`` frames
   (10, 4 s at 2.5 frames/s), block k of a sequence in fold ``k mod --folds`` (5), the
   folds of ``train``'s calibration (:func:`streamplace.classifier.calibrate.folds`, which
   holds out one of them, 20%; here every frame is held out once); for each fold a model
   is fitted on the other folds' frames (``--fold-trainer``, default
   :func:`streamplace.classifier.fitting.fit_model` with the same settings) and gives the
   posteriors of the fold's blocks. Contiguous
   segments of a quarter of the drive do not work: a procedural drive visits each room
   once, so such a segment takes whole rooms out of the fit (demo0: 43% per frame on the
   held-out quarters; 20-frame blocks in 3 folds: 56%; 10-frame blocks in 5 folds: 60%,
   against 60-75% on the test drives);
3. every observation model (and T, b) is fitted on the posteriors so made, the whole drive
   filtered as one segment (each frame's posterior from a model that did not see it), by
   the filtered accuracy over a joint grid (``--objective``)
   (:func:`streamplace.temporal.modelfit.fit_observation_model`), with the final model's
   learned transitions;
4. each test drive is replayed with each fitted model (and ``shipped``: the HMM with the
   model file's own T and b, as ``replay --observation hmm`` runs it) (lag 1 s with
   smoothing, and lag 2 s) and one table per model is printed: per frame, filtered, 1 s,
   2 s, smoothed, the filtered median delay at true room changes, and filtered room
   changes / the truth's.

Everything is cached under ``--out`` (models, held-out posteriors, fits, figures).

    python3 tools/filter_models.py -o runs/filters \\
        demo=streamplace-demo lab5=evalset/lab5/logs

A trainer is ``module:function``; ``function(train_log: Path, out: Path) -> None`` writes a
model file; a fold trainer ``function(pixels, rooms) -> model`` returns an object with
``labels`` and ``posterior(pixels)``.
"""

from __future__ import annotations

import importlib
import json
import statistics
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol

import click
import numpy as np
from numpy.typing import NDArray

from streamplace.cli.options import output_option
from streamplace.temporal.observation import MODELS as OBSERVATION_MODELS

if TYPE_CHECKING:
    from streamplace.classifier.configs import DBNConfig
    from streamplace.replay.classify import Likelihood
    from streamplace.temporal import Transitions

#: ``shipped`` is the HMM with the T and b that ``train`` stored in the model file; the
#: others are the observation models (hmm, switching, discounted, dwell), each fitted here.
MODELS = ("shipped", *OBSERVATION_MODELS)
TESTS = ("cloudy2", "night2", "sunny2")


class Posterior(Protocol):
    @property
    def labels(self) -> tuple[str, ...]: ...

    def posterior(self, tiny_images: NDArray[np.floating]) -> NDArray[np.float64]: ...


def _dbn_config() -> DBNConfig:
    from streamplace.classifier.configs import DBNConfig
    from streamplace.demo import DemoConfig

    demo = DemoConfig()
    return DBNConfig(epochs=demo.epochs, normalization=demo.normalization, seed=demo.seed)


def default_trainer(train_log: Path, out: Path) -> None:
    """The current model, as ``streamplace demo`` trains it (calibrated)."""
    from streamplace.classifier.configs import TrainConfig
    from streamplace.classifier.training import train_model

    train_model([train_log], out, TrainConfig(dbn=_dbn_config()), force=True)


def default_fold_trainer(pixels: NDArray[np.float32], rooms: list[str]) -> Posterior:
    """The current classifier (DBN, softmax, fine-tuning with the default settings) fitted
    on some rows of a training drive, without a selection of its own."""
    from streamplace.classifier.configs import TrainConfig
    from streamplace.classifier.fitting import fit_model

    config = TrainConfig(dbn=_dbn_config())
    return fit_model(pixels, rooms, tuple(sorted(set(rooms))), config).model


def _load(spec: str) -> Callable[..., Any]:
    module, _, name = spec.partition(":")
    fn: Callable[..., Any] = getattr(importlib.import_module(module), name)
    return fn


def heldout_posteriors(
    train_log: Path,
    labels: tuple[str, ...],
    folds: int,
    fold_trainer: Callable[[NDArray[np.float32], list[str]], Posterior],
    block: int = 10,
) -> dict[str, NDArray[Any]]:
    """Posteriors (N, R) of the training drive's labelled frames, each from a model fitted
    without its fold (:func:`streamplace.classifier.calibrate.folds`: blocks of ``block``
    frames of each sequence, in turn); with truth, times, novelty features and segments."""
    from streamplace.classifier.calibrate import folds as fold_of_rows
    from streamplace.classifier.calibrate import label_indices
    from streamplace.classifier.trainingset import read_training_set
    from streamplace.temporal.novelty import novelty_of_rows

    data = read_training_set([train_log])
    n = len(data.rooms)
    index = {room: i for i, room in enumerate(labels)}
    truth = label_indices(data.rooms, labels)
    fold_of = fold_of_rows(data, block, folds)
    post = np.zeros((n, len(labels)), dtype=np.float64)
    for k in range(folds):
        held = np.flatnonzero(fold_of == k)
        rest = np.flatnonzero(fold_of != k)
        model = fold_trainer(data.pixels[rest], [data.rooms[i] for i in rest])
        p = model.posterior(data.pixels[held])
        for j, room in enumerate(model.labels):
            if room in index:
                post[held, index[room]] = p[:, j]
    post = post + 1e-6  # a room the fold's model did not know
    post /= post.sum(axis=1, keepdims=True)
    times = (data.times_ns - data.times_ns[0]) / 1e9
    odo = data.odometry if data.odometry.shape[0] == n else None
    # the training set keeps no heading: radians unknown
    novelty = novelty_of_rows(data.pixels, odo, [0])
    segments = np.array([[0, n]])  # the whole drive, filtered as one
    return {
        "posteriors": post,
        "truth": truth,
        "times": times,
        "novelty": novelty,
        "segments": segments,
    }


def _replay_settings(model_path: Path) -> tuple[Transitions, Likelihood, tuple[str, ...]]:
    """What a default replay takes from the model file: its learned transitions (with the
    replay's relaxation and odometry step), the HMM's likelihood settings (``replay
    --observation hmm``: the model file's own T and b), and the model's rooms
    (:func:`streamplace.replay.config.transitions_for`)."""
    from streamplace.classifier.modelfile import load_model
    from streamplace.replay import ReplayConfig
    from streamplace.replay.config import transitions_for
    from streamplace.temporal import HMM

    model = load_model(model_path)
    transitions, _ = transitions_for(model, ReplayConfig())
    _, hmm = transitions_for(model, ReplayConfig(observation=HMM()))
    return transitions, hmm, model.labels


def figures_for(
    logs: Sequence[Path], model_path: Path, fit: dict[str, Any]
) -> dict[str, dict[str, Any]]:
    from streamplace.replay import ReplayConfig, run_replay
    from streamplace.temporal.observation import model_from_parameters

    obs = model_from_parameters(fit["observation_model"], fit["parameters"])
    out: dict[str, dict[str, Any]] = {}
    for log in logs:
        base = dict(
            observation=obs, temperature=fit["temperature"], prior_exponent=fit["prior_exponent"]
        )
        _, f1 = run_replay([log], model_path, ReplayConfig(lag=1.0, smooth=True, **base))
        _, f2 = run_replay([log], model_path, ReplayConfig(lag=2.0, **base))
        acc1: dict[str, float] = f1["accuracy"]  # type: ignore[assignment]
        acc2: dict[str, float] = f2["accuracy"]  # type: ignore[assignment]
        delay: dict[str, dict[str, Any]] = f1["delay_at_room_changes"]  # type: ignore[assignment]
        changes: dict[str, float] = f1["room_changes_per_100_frames"]  # type: ignore[assignment]
        out[log.name] = {
            "per_frame": acc1["per_frame"],
            "filtered": acc1["filtered"],
            "lag1": acc1["lagged"],
            "lag2": acc2["lagged"],
            "smoothed": acc1["smoothed"],
            "delay_s": delay["filtered"]["median_s"],
            "missed": delay["filtered"]["missed"],
            "changes_ratio": changes["filtered"] / changes["truth"] if changes["truth"] else None,
        }
    return out


def run_lab(
    name: str,
    folder: Path,
    out: Path,
    models: Sequence[str],
    trainer: Callable[[Path, Path], None],
    fold_trainer: Callable[[NDArray[np.float32], list[str]], Posterior],
    folds: int,
    model_path: Path | None,
    block: int = 10,
    objective: Literal["accuracy", "nll"] = "accuracy",
) -> dict[str, Any]:
    from streamplace.classifier.scoring import REJECT_THRESHOLD
    from streamplace.temporal.modelfit import FitSettings, HeldOutSegments, fit_observation_model

    work = out / name
    work.mkdir(parents=True, exist_ok=True)
    train = sorted(folder.glob("*cloudy1*.mcap"))
    tests = [p for t in TESTS for p in sorted(folder.glob(f"*{t}*.mcap"))]
    if not train or not tests:
        raise SystemExit(f"{folder}: no *cloudy1* training log or no test logs")
    if model_path is None:
        model_path = work / "model.safetensors"
        if not model_path.exists():
            print(f"[{name}] training on {train[0].name}", file=sys.stderr, flush=True)
            trainer(train[0], model_path)
    trans, hmm, labels = _replay_settings(model_path)
    held_path = work / f"heldout-{folds}x{block}.npz"
    if held_path.exists():
        held = dict(np.load(held_path))
    else:
        print(f"[{name}] held-out posteriors, {folds} folds", file=sys.stderr, flush=True)
        held = heldout_posteriors(train[0], labels, folds, fold_trainer, block)
        np.savez(held_path, **held)  # type: ignore[arg-type]
    results: dict[str, Any] = {}
    for m in models:
        cached = work / f"{m}-{folds}x{block}-{objective}.json"
        if cached.exists():
            results[m] = json.loads(cached.read_text())
            continue
        if m == "shipped":
            fit = {
                "observation_model": "hmm",
                "parameters": {},
                "temperature": hmm.temperature,
                "prior_exponent": hmm.prior_exponent,
            }
            results[m] = {"fit": fit, "drives": figures_for(tests, model_path, fit)}
            cached.write_text(json.dumps(results[m], indent=1))
            continue
        frames = HeldOutSegments(
            held["posteriors"],
            held["truth"],
            held["times"],
            held["novelty"],
            [tuple(s) for s in held["segments"]],
        )
        fit = fit_observation_model(
            m,
            frames,
            trans,
            threshold=REJECT_THRESHOLD,
            settings=FitSettings(objective=objective),
        ).as_dict()
        print(f"[{name}] {m}: {fit}", file=sys.stderr, flush=True)
        results[m] = {"fit": fit, "drives": figures_for(tests, model_path, fit)}
        cached.write_text(json.dumps(results[m], indent=1))
    return results


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def print_tables(all_results: dict[str, dict[str, Any]], models: Sequence[str]) -> None:
    for m in models:
        print(f"\n### {m}\n")
        print(
            "| drive | per frame | filtered | 1 s lag | 2 s lag | smoothed | delay (s) | "
            "changes / truth | fit |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
        gains: list[float] = []
        half: list[float] = []
        delays: list[float] = []
        for lab, res in all_results.items():
            fit = res[m]["fit"]
            desc = f"T={fit['temperature']:.3g} b={fit['prior_exponent']:.3g} " + " ".join(
                f"{k}={v:.3g}" for k, v in fit["parameters"].items() if v is not None
            )
            for drive, f in res[m]["drives"].items():
                gains.append(f["filtered"] - f["per_frame"])
                sm = f["smoothed"] - f["per_frame"]
                half.append((f["lag2"] - f["per_frame"]) / sm if sm > 0 else float("nan"))
                if f["delay_s"] is not None:
                    delays.append(f["delay_s"])
                ratio = "-" if f["changes_ratio"] is None else f"{f['changes_ratio']:.1f}"
                delay = "-" if f["delay_s"] is None else f"{f['delay_s']:.1f}"
                print(
                    f"| {lab}/{drive.removesuffix('.mcap')} | {_pct(f['per_frame'])} | "
                    f"{_pct(f['filtered'])} | {_pct(f['lag1'])} | {_pct(f['lag2'])} | "
                    f"{_pct(f['smoothed'])} | {delay} | {ratio} | {desc} |"
                )
                desc = ""
        finite = [h for h in half if h == h]
        print(
            f"\n{m}: drives {len(gains)}, filtered >= per frame on {sum(g >= 0 for g in gains)}, "
            f"mean gain {100 * statistics.mean(gains):+.1f}, worst {100 * min(gains):+.1f}; "
            f"2 s lag share of smoother gain (median drive) "
            f"{statistics.median(finite) if finite else float('nan'):.2f}; "
            f"median of drives' delay {statistics.median(delays) if delays else float('nan'):.1f} s"
        )


def _lab(text: str) -> tuple[str, Path]:
    """``NAME=FOLDER`` as the lab's name and folder, or a one-line usage error."""
    name, sep, folder = text.partition("=")
    if not sep or not name or not folder:
        raise click.BadParameter(f"{text!r}: not NAME=FOLDER", param_hint="LABS")
    return name, Path(folder)


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]},
    help=(__doc__ or "").split("\n\n")[0],
    epilog="LABS: NAME=FOLDER, one or more; each folder holds a *cloudy1* training log and "
    "the test logs *cloudy2*, *night2*, *sunny2*.",
)
@click.argument("labs", nargs=-1, required=True)
@output_option(
    "--out",
    name="out",
    type=click.Path(path_type=Path, file_okay=False),
    required=True,
    help="Cache and figures folder.",
)
@click.option(
    "--models",
    default=",".join(MODELS),
    show_default=True,
    help="The observation models to fit and replay, comma-separated.",
)
@click.option("--folds", type=int, default=5, show_default=True, help="Held-out folds.")
@click.option("--block", type=int, default=10, show_default=True, help="Frames per held-out block.")
@click.option(
    "--objective",
    type=click.Choice(["accuracy", "nll"]),
    default="accuracy",
    show_default=True,
    help="The fit's objective: the filtered accuracy (largest) or NLL (smallest).",
)
@click.option("--trainer", help="module:function(train_log, out) writing a model.")
@click.option("--fold-trainer", help="module:function(pixels, rooms) -> model.")
@click.option(
    "--model-path",
    type=click.Path(path_type=Path, dir_okay=False),
    help="One model file for every lab (none is trained).",
)
def main(
    labs: tuple[str, ...],
    out: Path,
    models: str,
    folds: int,
    block: int,
    objective: Literal["accuracy", "nll"],
    trainer: str | None,
    fold_trainer: str | None,
    model_path: Path | None,
) -> None:
    from streamplace.cli.process import setup_torch

    chosen = [m for m in models.split(",") if m]
    unknown = [m for m in chosen if m not in MODELS]
    if unknown:
        raise click.BadParameter(
            f"{', '.join(unknown)}: not one of {', '.join(MODELS)}", param_hint="--models"
        )
    folders = [_lab(spec) for spec in labs]
    setup_torch(1)
    train = _load(trainer) if trainer else default_trainer
    train_folds = _load(fold_trainer) if fold_trainer else default_fold_trainer
    all_results: dict[str, dict[str, Any]] = {}
    for name, folder in folders:
        all_results[name] = run_lab(
            name,
            folder,
            out,
            chosen,
            train,
            train_folds,
            folds,
            model_path,
            block,
            objective,
        )
    print_tables(all_results, chosen)


if __name__ == "__main__":
    main()
