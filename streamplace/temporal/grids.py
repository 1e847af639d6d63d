"""The grids each observation model is fitted on (:func:`candidates`), HMM-like settings
first, so that :func:`~streamplace.temporal.modelfit.fit_observation_model`'s ties go to
them; and the mean dwell in a room of labelled segments, which the dwell model's grid
is built around (:func:`mean_dwell_frames`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from streamplace.errors import UsageError
from streamplace.temporal.novelty import Novelty
from streamplace.temporal.observation import (
    HMM,
    Discounted,
    Dwell,
    ObservationModel,
    Switching,
)


def mean_dwell_frames(truth: ArrayLike, segments: Sequence[tuple[int, int]]) -> float:
    """Mean length in frames of the runs of one true room within the segments (labelled
    runs only; a run cut by a segment's end counts as it is)."""
    y = np.asarray(truth, dtype=np.int64)
    lengths: list[int] = []
    for start, end in segments:
        run = 0
        for t in range(start, end):
            if y[t] < 0:
                if run:
                    lengths.append(run)
                run = 0
            elif t > start and y[t - 1] == y[t] and run:
                run += 1
            else:
                if run:
                    lengths.append(run)
                run = 1
        if run:
            lengths.append(run)
    return float(np.mean(lengths)) if lengths else 50.0


def candidates(name: str, mean_dwell: float) -> Sequence[ObservationModel]:
    """The grid of one model kind (HMM-like settings first). The regimes have none of their
    own: :func:`~streamplace.temporal.modelfit.fit_observation_model` fits the switching
    model and wraps it."""
    if name == HMM.name:
        return [HMM()]
    if name == Switching.name:
        return [Switching(confused_exponent=1.0)] + [
            Switching(sr, sc, g)
            for g in (0.0, 0.25, 0.5)
            for sr in (0.9, 0.95, 0.98, 0.99)
            for sc in (0.8, 0.9, 0.95, 0.98)
        ]
    if name == Discounted.name:
        return [Discounted(Novelty(floor=1.0))] + [
            Discounted(Novelty(image_scale=s, metres_scale=m, floor=f))
            for f in (0.0, 0.05, 0.1, 0.2, 0.4)
            for s in (0.01, 0.02, 0.05, 0.1, 0.2)
            for m in (None, 0.1, 0.3)
        ]
    if name == Dwell.name:
        out: list[ObservationModel] = []
        for d in (0, 2, 4, 6, 8, 12, 16):
            base = 1.0 / max(mean_dwell - d, 1.0)
            for factor in (0.5, 1.0, 2.0):
                out.append(Dwell(d, min(1.0, base * factor)))
        return out
    raise UsageError(f"unknown observation model {name!r}.")
