"""Per-frame decisions and scores: the thesis's rejection (§5.5) and the figures of its
Tables 5.1-5.2.

A frame is kept only when ``max_r p(r | I) >= 0.55`` (§5.5); a rejected frame's decision is
:data:`UNKNOWN`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

#: The thesis's rejection threshold on the largest posterior (§5.5).
REJECT_THRESHOLD = 0.55
#: The decision for a rejected frame.
UNKNOWN = -1


def decide(
    posterior: NDArray[np.floating], threshold: float = REJECT_THRESHOLD
) -> NDArray[np.int64]:
    """The label index of each frame of ``posterior`` (N, R), or :data:`UNKNOWN` (-1) when
    its largest probability is below ``threshold`` (thesis §5.5)."""
    p = np.asarray(posterior)
    if p.ndim != 2:
        raise ValueError(f"posterior must be (N, R), got shape {p.shape}")
    best = p.argmax(axis=1).astype(np.int64)
    return np.where(p.max(axis=1) >= threshold, best, UNKNOWN).astype(np.int64)


def decide_frame(posterior: NDArray[np.floating], threshold: float = REJECT_THRESHOLD) -> int:
    """:func:`decide` for one frame's posterior (R,)."""
    return int(decide(np.asarray(posterior).reshape(1, -1), threshold)[0])


class FrameScores(NamedTuple):
    """Per-frame figures of a classifier on labelled frames (thesis Tables 5.1-5.2)."""

    accuracy: float  #: fraction of frames whose most probable room is right
    accepted: float  #: fraction of frames not rejected by the threshold
    accuracy_accepted: float  #: accuracy over the accepted frames (NaN when none is)


def score_frames(
    posterior: NDArray[np.floating],
    truth: NDArray[np.integer],
    threshold: float = REJECT_THRESHOLD,
) -> FrameScores:
    """Score a posterior (N, R) against true label indices (N,); -1 marks a room the
    classifier does not know (always wrong). Rejection is :func:`decide`'s."""
    p = np.asarray(posterior)
    correct = p.argmax(axis=1) == np.asarray(truth)
    kept = decide(p, threshold) != UNKNOWN
    accuracy_accepted = float(correct[kept].mean()) if kept.any() else float("nan")
    return FrameScores(float(correct.mean()), float(kept.mean()), accuracy_accepted)
