"""``streamplace train`` and ``streamplace filters``: fit a place model on logs, draw its filters.

``train`` streams the frames of MCAP logs (:func:`streamplace.logs.recording.iter_frames`),
decodes each JPEG straight into its tiny image and keeps only those: memory grows with the
768 floats per frame, never with the JPEGs. It then trains the DBN layer by layer and the
softmax on the codes (thesis §5.4) and writes one model file (:mod:`streamplace.classifier.model`).

``filters`` draws the first RBM layer's weights as 24x32 tiles, as thesis figures
4.13-4.14 show them.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import click
import numpy as np
import torch
from numpy.typing import NDArray
from tqdm import tqdm

from streamplace.atomic import check_output
from streamplace.console import guarded
from streamplace.classifier.dbn import DBNConfig, parse_sizes
from streamplace.errors import RecordingError, UsageError
from streamplace.classifier.features import (
    NORMALIZATIONS,
    TINY_HEIGHT,
    TINY_PIXELS,
    TINY_WIDTH,
    tiny_image,
)
from streamplace.classifier.filtergrid import draw_filter_grid
from streamplace.classifier.model import PlaceModel, fit_place_model
from streamplace.logs.recording import iter_frames, read_metadata
from streamplace.classifier.softmax import SoftmaxConfig


@dataclass(frozen=True, eq=False)
class TrainingSet:
    """The tiny images of the labelled frames of some logs, with their rooms."""

    pixels: NDArray[np.float32]  #: (N, 768) float32, 0..255
    rooms: tuple[str, ...]  #: the room of each row (PlaceLabel.room, e.g. "2PO1")
    sequences: tuple[str, ...]  #: the "<lab>/<sequence>" of each row
    skipped: int  #: frames without a label


def expand_logs(paths: Sequence[Path]) -> list[Path]:
    """Log files, with each folder replaced by its ``*.mcap`` files in name order."""
    out: list[Path] = []
    for path in paths:
        if path.is_dir():
            found = sorted(path.glob("*.mcap"))
            if not found:
                raise RecordingError(f"{path}: folder holds no .mcap logs")
            out.extend(found)
        else:
            out.append(path)
    return out


class _Rows:
    """A float32 (N, D) array that grows by doubling, so appends are amortized O(D)."""

    def __init__(self, width: int) -> None:
        self._data = np.empty((1024, width), dtype=np.float32)
        self._n = 0

    def append(self, row: NDArray[np.float32]) -> None:
        if self._n == self._data.shape[0]:
            grown = np.empty((2 * self._n, self._data.shape[1]), dtype=np.float32)
            grown[: self._n] = self._data
            self._data = grown
        self._data[self._n] = row
        self._n += 1

    def array(self) -> NDArray[np.float32]:
        return np.ascontiguousarray(self._data[: self._n])


def _frame_total(path: Path) -> int | None:
    """The frame count the log's metadata states, for the progress bar (None if absent)."""
    try:
        for name, doc in read_metadata(path):
            if name == "streamplace.log" and doc.get("frames", "").isdigit():
                return int(doc["frames"])
    except RecordingError:
        return None
    return None


def read_training_set(logs: Sequence[Path], *, progress: bool = False) -> TrainingSet:
    """Stream the frames of ``logs`` into tiny images; frames without a label are skipped."""
    rows = _Rows(TINY_PIXELS)
    rooms: list[str] = []
    sequences: list[str] = []
    skipped = 0
    for path in logs:
        bar = tqdm(
            iter_frames(path),
            total=_frame_total(path),
            desc=f"reading {path.name}",
            unit="frame",
            disable=not progress,
            leave=False,
        )
        for frame in bar:
            if frame.label is None:
                skipped += 1
                continue
            source = f"{path} frame {frame.index}"
            rows.append(tiny_image(frame.jpeg, source=source).reshape(TINY_PIXELS))
            rooms.append(frame.label.room)
            sequences.append(frame.sequence)
    return TrainingSet(rows.array(), tuple(rooms), tuple(sequences), skipped)


def _sizes(text: str | Sequence[int], what: str) -> tuple[int, ...]:
    if isinstance(text, str):
        try:
            return parse_sizes(text, what)
        except ValueError as exc:
            raise UsageError(f"--{what}: {exc}") from None
    return tuple(int(v) for v in text)


def run_train(
    logs: Sequence[Path],
    output: Path,
    *,
    normalization: str = "local",
    layers: str | Sequence[int] = "256,128",
    epochs: str | Sequence[int] = "300,100",
    seed: int = 0,
    force: bool = False,
    progress: bool = True,
) -> int:
    """Train a place model on the labelled frames of ``logs`` and write it to ``output``.

    Returns the exit code: 0, or the code of the :class:`StreamplaceError` it reports.
    """

    def body() -> int:
        out = Path(output)
        check_output(out, force=force)
        if normalization not in NORMALIZATIONS:
            raise UsageError(f"--normalization must be one of {', '.join(NORMALIZATIONS)}")
        sizes = _sizes(layers, "layers")
        counts = _sizes(epochs, "epochs")
        if len(counts) != len(sizes):
            raise UsageError(
                f"--epochs gives {len(counts)} count(s) for {len(sizes)} layer(s); give one each"
            )
        config = DBNConfig(
            layers=sizes,
            epochs=counts,
            normalization=normalization,
            seed=seed,
        )
        paths = expand_logs([Path(p) for p in logs])
        if not paths:
            raise UsageError("give at least one log to train on")
        data = read_training_set(paths, progress=progress)
        where = paths[0] if len(paths) == 1 else f"{paths[0]} (and {len(paths) - 1} more)"
        if not data.rooms:
            raise RecordingError(f"{where}: no labelled frames to train on")
        label_set = sorted(set(data.rooms))
        if len(label_set) < 2:
            raise RecordingError(
                f"{where}: all labelled frames are in room {label_set[0]}; need at least two rooms"
            )
        if data.pixels.shape[0] < 2:
            raise RecordingError(f"{where}: only one labelled frame; need at least two")
        click.echo(
            f"read {data.pixels.shape[0]} labelled frames of {len(label_set)} rooms "
            f"({', '.join(label_set)}) from {len(paths)} log(s); "
            f"skipped {data.skipped} without a label",
            err=True,
        )
        model, errors = fit_place_model(
            data.pixels, data.rooms, config, SoftmaxConfig(), progress=progress
        )
        model.save(out)
        final = ", ".join(f"layer {i + 1}: {curve[-1]:.4g}" for i, curve in enumerate(errors))
        click.echo(f"wrote {out} (final reconstruction error {final})")
        return 0

    return guarded(body)


def run_filters(model_path: Path, output: Path, *, force: bool = False, scale: int = 2) -> int:
    """Draw the first layer's filters of the model at ``model_path`` into ``output`` (PNG)."""

    def body() -> int:
        out = Path(output)
        check_output(out, force=force)
        model = PlaceModel.load(model_path)
        weights = model.dbn.rbms[0].weights.detach().to(torch.float32).numpy()
        if scale < 1:
            raise UsageError(f"--scale must be at least 1, got {scale}")
        draw_filter_grid(weights, out, (TINY_HEIGHT, TINY_WIDTH), scale=scale)
        click.echo(f"wrote {out} ({weights.shape[1]} filters of {TINY_HEIGHT}x{TINY_WIDTH})")
        return 0

    return guarded(body)


def _set_threads(threads: int | None) -> None:
    """Process-wide torch settings, made once at the command's entry.

    Flushing subnormal floats to zero matters: on locally normalized twin logs, CD epochs
    of the first RBM slow down from 0.04 to 0.31 s (1796 frames, one thread) by epoch
    250 as saturated sigmoids produce subnormal probabilities; with the flush they stay
    at 0.04 s. Results change only below 1.2e-38.
    """
    torch.set_flush_denormal(True)
    if threads is not None:
        if threads < 1:
            raise click.BadParameter("must be at least 1", param_hint="--threads")
        torch.set_num_threads(threads)


@click.command("train")
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(path_type=Path),
    help="The model file to write (safetensors).",
)
@click.option(
    "--normalization",
    type=click.Choice(list(NORMALIZATIONS)),
    default="local",
    show_default=True,
    help="Local normalization, or local then ZCA whitening.",
)
@click.option(
    "--layers", default="256,128", show_default=True, help="Hidden layer sizes, bottom up."
)
@click.option(
    "--epochs",
    default="300,100",
    show_default=True,
    help="CD epochs per layer (the thesis used 300,100).",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of all training.")
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--threads", type=int, default=None, help="Torch CPU threads (default: torch's).")
@click.option("--quiet", is_flag=True, help="No progress bars.")
def train_command(
    logs: tuple[Path, ...],
    output: Path,
    normalization: str,
    layers: str,
    epochs: str,
    seed: int,
    force: bool,
    threads: int | None,
    quiet: bool,
) -> None:
    """Train the DBN and softmax place model on LOGS (MCAP files or folders of them)."""
    _set_threads(threads)
    sys.exit(
        run_train(
            logs,
            output,
            normalization=normalization,
            layers=layers,
            epochs=epochs,
            seed=seed,
            force=force,
            progress=not quiet,
        )
    )


@click.command("filters")
@click.argument("model", type=click.Path(path_type=Path))
@click.option(
    "-o", "--output", required=True, type=click.Path(path_type=Path), help="The PNG to write."
)
@click.option("--scale", type=int, default=2, show_default=True, help="Pixels per filter weight.")
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
def filters_command(model: Path, output: Path, scale: int, force: bool) -> None:
    """Draw the first RBM layer's filters of MODEL as a grid of 24x32 tiles."""
    sys.exit(run_filters(model, output, force=force, scale=scale))
