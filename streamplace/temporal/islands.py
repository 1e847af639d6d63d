"""Independent particle filters of one drive, averaged: the replay's localization.

Contract: :class:`Islands` runs ``LocalizationConfig.islands`` filters
(:class:`~streamplace.temporal.localization.Localizer`) on the same frames, each of
``particles`` particles and its own generator (:func:`drive_seed` with the island's number),
and answers their mean: the filtered belief, the lagged one (each island's ancestry, weighed
by its own last weights) and the smoothed marginals (``backward_paths`` trajectories drawn
backward in all, shared out over the islands, at least one each; the room path the drawn
trajectory most typical of their marginals, :func:`typical_path`). One island is the single
filter, draw for draw.
"""

from __future__ import annotations

import zlib

import numpy as np
from numpy.typing import NDArray

from streamplace.temporal._checks import FloatArray
from streamplace.temporal.localization import (
    LocalizationConfig,
    Localizer,
    OdometryPose,
    PlaceMap,
)


def drive_seed(seed: int, drive: str, island: int = 0) -> np.random.Generator:
    """The generator of one drive's island: ``seed``, the CRC-32 of the drive's name and,
    after the first island, the island's number (so a single island draws as before
    islands were)."""
    words = [seed, zlib.crc32(drive.encode())] + ([island] if island else [])
    return np.random.default_rng(words)


def typical_path(rooms: NDArray[np.int64], n_rooms: int) -> tuple[FloatArray, NDArray[np.int64]]:
    """The (N, R) room marginals of drawn trajectories' rooms (N, P), and the room path:
    the drawn trajectory whose rooms have the largest sum of log marginals (a typical joint
    path, not the most probable one)."""
    n, paths = rooms.shape
    counts = np.stack([np.bincount(r, minlength=n_rooms) for r in rooms])
    marginals: FloatArray = counts / float(paths)
    score = np.log(marginals[np.arange(n)[:, None], rooms]).sum(axis=0)
    return marginals, rooms[:, int(np.argmax(score))]


class Islands:
    """``islands`` independent particle filters of one drive (:class:`Localizer`, each of
    ``particles`` particles and its own generator), their beliefs averaged: the island
    particle model without interaction (Verge, Dubarry, Del Moral & Moulines 2015, "On
    parallel implementation of sequential Monte Carlo methods: the island particle model",
    Statistics and Computing 25). Where the classifier's errors recur at one place, one
    filter's resampling commits to one explanation of them and keeps it; independent
    islands commit independently, and their average hedges. The smoother draws
    ``backward_paths`` trajectories in all, shared out over the islands."""

    def __init__(
        self,
        place_map: PlaceMap,
        n_rooms: int,
        prior: FloatArray,
        config: LocalizationConfig,
        drive: str,
        keep: bool,
    ) -> None:
        """``drive``: the drive's name, which with ``config.seed`` seeds each island
        (:func:`drive_seed`)."""
        self.members = [
            Localizer(place_map, n_rooms, prior, config, drive_seed(config.seed, drive, i), keep)
            for i in range(config.islands)
        ]
        self.config = config

    @property
    def steps(self) -> int:
        """Frames seen."""
        return self.members[0].steps

    def step(self, odom: OdometryPose | None, likelihood: FloatArray | None) -> FloatArray:
        """One frame (its odometry pose, its likelihood; None: unknown): the room belief."""
        beliefs = [m.step(odom, likelihood) for m in self.members]
        mean: FloatArray = np.mean(beliefs, axis=0)
        return mean

    def trace(self, last: int, down_to: int | None = None) -> FloatArray:
        """The islands' mean :meth:`Localizer.trace` from the step ``last`` (each weighed by
        its own weights of that step, the last one's)."""
        traces = [m.trace(last, m.last_weights, down_to) for m in self.members]
        mean: FloatArray = np.mean(traces, axis=0)
        return mean

    def forget(self, before: int) -> None:
        """Drop the ancestry of the steps before ``before`` (:meth:`Localizer.forget`)."""
        for m in self.members:
            m.forget(before)

    def smoothed(self) -> tuple[FloatArray, NDArray[np.int64]]:
        """(N, R) smoothed room marginals and the room path (:func:`typical_path`) from
        ``backward_paths`` trajectories drawn backward, an equal share from each island (at
        least one each). Needs ``keep``."""
        n = len(self.members)
        paths = self.config.backward_paths
        shares = [max(1, paths // n + (i < paths % n)) for i in range(n)]
        rooms = np.concatenate(
            [m.backward(m.last_weights, k) for m, k in zip(self.members, shares, strict=True)],
            axis=1,
        )
        return typical_path(rooms, self.members[0].n_rooms)
