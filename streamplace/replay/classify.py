"""The classifier's side of a replay, batch by batch: JPEGs to tiny images (a corrupt one is
*skipped*; one smaller than the tiny image is refused, as ``train`` refuses it), the DBN
and softmax's posteriors p(r | I_t) (thesis §5.4), and the filter's likelihood
p_T(r | I_t) / p(r)^b of each frame (one whose largest posterior falls below the rejection
threshold, §5.5, tempered more: weak evidence, for a model calibrated so; else none).

Every DBN call and every likelihood block has exactly :data:`PADDED_ROWS` rows (padded), so
that on one machine a frame's numbers are bit for bit the same whatever batch it is
replayed in.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from streamplace.classifier.features import tiny_image
from streamplace.classifier.model import PlaceModel
from streamplace.errors import DatasetError
from streamplace.jpeg import MIN_FRAME_HEIGHT, MIN_FRAME_WIDTH, check_frame_size, jpeg_size
from streamplace.logs import LogFrame
from streamplace.temporal.calibration import frame_temperatures, likelihood
from streamplace.temporal.observation import HMM, ObservationModel

_T = TypeVar("_T")
_F = TypeVar("_F")

#: Rows per DBN call and per likelihood block. Every call has exactly this many rows
#: (zero-padded), so on one machine a frame's posterior is bit for bit the same whatever the
#: batch it is replayed in: BLAS
#: kernels sum in an order that depends on the matrix shape, and rounding would differ
#: otherwise. Another CPU's kernels round differently (README, "What 'same bytes' means").
PADDED_ROWS = 64


class Likelihood(NamedTuple):
    """How a replay turns a posterior into the filter's likelihood, p_T(r | I) / pi(r)^b."""

    temperature: float  #: T
    prior_exponent: float  #: b
    #: the filter's observation model (:mod:`streamplace.temporal.observation`)
    observation: ObservationModel = HMM()
    #: a rejected frame's T is this many times T (None: a rejected frame is no evidence)
    rejected_factor: float | None = None

    def as_dict(self) -> dict[str, object]:
        """JSON values: the filter a replay ran (its ``--json`` ``filter``)."""
        return {
            "observation_model": self.observation.name,
            "parameters": self.observation.parameters(),
            "temperature": self.temperature,
            "prior_exponent": self.prior_exponent,
            "rejected_temperature_factor": self.rejected_factor,
        }


def batches(frames: Iterator[LogFrame], size: int) -> Iterator[list[LogFrame]]:
    """``frames`` in lists of ``size`` (the last one shorter)."""
    batch: list[LogFrame] = []
    for frame in frames:
        batch.append(frame)
        if len(batch) == size:
            yield batch
            batch = []
    if batch:
        yield batch


def classify(
    model: PlaceModel, path: Path, batch: list[LogFrame]
) -> tuple[NDArray[np.float64], list[int], list[NDArray[np.float32] | None], list[str | None]]:
    """The posteriors (G, R) of the G frames of a batch whose JPEG decodes and their
    positions in the batch; each frame's tiny image (None: not decodable) and why its JPEG
    does not decode (None: it does)."""
    tinies: list[NDArray[np.float32] | None] = []
    problems: list[str | None] = []
    for frame in batch:
        size = jpeg_size(frame.jpeg)
        if size is not None and (size[0] < MIN_FRAME_WIDTH or size[1] < MIN_FRAME_HEIGHT):
            # not a camera frame: refused, as train and pack refuse it (streamplace.jpeg)
            check_frame_size(frame.jpeg, f"{path} frame {frame.index}")
        try:
            tinies.append(tiny_image(frame.jpeg, source=f"{path} frame {frame.index}"))
            problems.append(None)
        except DatasetError as exc:
            tinies.append(None)
            problems.append(str(exc).split(": ", 2)[-1])
    good = [i for i, t in enumerate(tinies) if t is not None]
    if not good:
        return np.empty((0, len(model.labels)), dtype=np.float64), good, tinies, problems
    stacked = np.stack([t for t in tinies if t is not None]).reshape(len(good), -1)
    return _posterior_in_blocks(model, stacked), good, tinies, problems


def _posterior_in_blocks(model: PlaceModel, pixels: NDArray[np.float32]) -> NDArray[np.float64]:
    out = np.empty((pixels.shape[0], len(model.labels)), dtype=np.float64)
    block = np.zeros((PADDED_ROWS, pixels.shape[1]), dtype=np.float32)
    for start in range(0, pixels.shape[0], PADDED_ROWS):
        rows = pixels[start : start + PADDED_ROWS]
        block[: len(rows)] = rows
        block[len(rows) :] = 0.0
        out[start : start + len(rows)] = model.posterior(block)[: len(rows)]
    return out


def likelihoods(
    posteriors: NDArray[np.float64],
    prior: NDArray[np.float64],
    settings: Likelihood,
    threshold: float,
) -> list[NDArray[np.float64] | None]:
    """The filter's likelihood of each row of ``posteriors`` at its
    :func:`~streamplace.temporal.calibration.frame_temperatures` temperature (a rejected
    row's ``settings.rejected_factor`` times T: weak evidence; None when that is None: no
    evidence). Computed in blocks of :data:`PADDED_ROWS` rows of one temperature (padded),
    so that every frame gets the same numbers whatever its batch (numpy's vector loops split
    arrays by length)."""
    out: list[NDArray[np.float64] | None] = [None] * posteriors.shape[0]
    temps = frame_temperatures(
        posteriors, settings.temperature, threshold, settings.rejected_factor
    )
    block = np.full((PADDED_ROWS, prior.shape[0]), 1.0 / prior.shape[0])
    for temperature in np.unique(temps[~np.isnan(temps)]):
        kept = np.flatnonzero(temps == temperature).tolist()
        for start in range(0, len(kept), PADDED_ROWS):
            chunk = kept[start : start + PADDED_ROWS]
            block[: len(chunk)] = posteriors[chunk]
            block[len(chunk) :] = 1.0 / prior.shape[0]
            rows = likelihood(block, prior, float(temperature), settings.prior_exponent)
            for k, i in enumerate(chunk):
                out[i] = rows[k]
    return out


def spread(values: Sequence[_T], rows: list[int], size: int, fill: _F) -> list[_T | _F]:
    """``values`` at the positions ``rows`` of a list of ``size``, ``fill`` elsewhere."""
    out: list[_T | _F] = [fill] * size
    for i, value in zip(rows, values, strict=True):
        out[i] = value
    return out
