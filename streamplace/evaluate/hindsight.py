"""The hindsight ceiling of the causal filter on one test drive.

A plain HMM filter (thesis eq. 2.7: predict with the transitions, update with the
likelihood ``p(r | I)^(1/T) / p(r)^b``) whose temperature ``T``, prior exponent ``b`` and
stay probability are chosen on a grid *with that drive's own labels*: the best filtered
accuracy a filter of this family reaches on the drive. It is a ceiling, not a method (it
looks at the answers); a report gives it beside the default filter so that it says how far
the causal filter is from its best, drive by drive.

The HMM is the simplest one: a room stays with probability ``stay`` a frame and moves to
each other room alike (:func:`~streamplace.temporal.uniform_stay`), the belief starts at the
model's room prior, every frame with a posterior updates it (no rejection threshold) and a
frame without one (its JPEG did not decode) only predicts; frames are taken one step apart
(time gaps and odometry are not used). Accuracy is counted as the replay counts it
(:mod:`streamplace.replay.summary`): over the labelled frames, a room the model does not
know counting as wrong.

Where the replay localizes on the training map, the filter is not of that family and can
pass the hindsight HMM. Its own ceiling is the map's (:func:`map_ceiling`): the room of the
training map's nearest pose at the test drive's *own* map pose, read for this figure only
(the replay never reads a test drive's map poses): what reading the room off the map gives
where the robot's position is known exactly. Below 100% the map lacks the places the test
drive went (a drive across sequences), or its rooms' borders lie elsewhere.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from streamplace.temporal import forward_filter, likelihood, uniform_stay

if TYPE_CHECKING:
    from streamplace.classifier.model import PlaceModel
    from streamplace.logs import LogFrame

#: The grid the ceiling is chosen on: temperatures ...
HINDSIGHT_TEMPERATURES = (1.0, 2.0, 4.0, 8.0, 16.0)
#: ... prior exponents ...
HINDSIGHT_PRIOR_EXPONENTS = (0.0, 0.25, 0.5)
#: ... and stay probabilities a frame.
HINDSIGHT_STAYS = (0.6, 0.8, 0.9, 0.95, 0.98)


def hindsight_hmm(
    posteriors: Sequence[Sequence[float] | None],
    truth: Sequence[int | None],
    prior: ArrayLike,
) -> dict[str, Any] | None:
    """The best filtered accuracy over the grid, with the settings that reach it (the first
    of equal ones, in grid order): ``{"accuracy", "temperature", "prior_exponent",
    "stay"}``; None when the drive has no labelled frame or no posterior. ``posteriors``:
    each frame's (None: skipped); ``truth``: each frame's room index (-1: a room the model
    does not know; None: unlabelled); ``prior``: the model's room prior."""
    pi = np.asarray(prior, dtype=np.float64)
    rooms = pi.size
    observed = np.array([p is not None for p in posteriors], dtype=bool)
    labelled = np.array([t is not None for t in truth], dtype=bool)
    if not observed.any() or not labelled.any() or rooms < 1:
        return None
    post = np.array(
        [p if p is not None else [1.0 / rooms] * rooms for p in posteriors], dtype=np.float64
    )
    target = np.array([-2 if t is None else t for t in truth], dtype=np.int64)[labelled]
    best: dict[str, Any] | None = None
    for temperature in HINDSIGHT_TEMPERATURES:
        for exponent in HINDSIGHT_PRIOR_EXPONENTS:
            lik = likelihood(post, pi, temperature, exponent)
            lik[~observed] = 1.0  # no evidence: the belief only predicts
            for stay in HINDSIGHT_STAYS:
                trans = uniform_stay(rooms, stay, prior=pi)
                belief = forward_filter(lik, trans.matrix, pi)
                decided = belief.argmax(axis=1)[labelled]
                accuracy = float(np.mean(decided == target))
                if best is None or accuracy > best["accuracy"]:
                    best = {
                        "accuracy": accuracy,
                        "temperature": temperature,
                        "prior_exponent": exponent,
                        "stay": stay,
                    }
    return best


def map_ceiling(frames: Iterable[LogFrame], model: PlaceModel) -> dict[str, Any] | None:
    """The map's ceiling on a drive (module docstring): ``{"accuracy", "frames", "maps"}``
    over ``frames``' labelled ones with a map pose (:attr:`LogFrame.map_pose`) in a lab the
    model has a map of; None when there is none. A room the model does not know counts as
    wrong."""
    by_lab: dict[str, tuple[list[tuple[float, float]], list[str]]] = {}
    for frame in frames:
        pose = frame.map_pose
        lab = frame.sequence.split("/", 1)[0]
        if frame.label is None or pose is None or model.place_map(lab) is None:
            continue
        points, rooms = by_lab.setdefault(lab, ([], []))
        points.append((pose.x, pose.y))
        rooms.append(frame.label.room)
    if not by_lab:
        return None
    right = total = 0
    for lab, (points, truth) in sorted(by_lab.items()):
        place_map = model.place_map(lab)
        assert place_map is not None
        _, nearest = place_map.nearest(np.array(points, dtype=np.float64))
        right += sum(model.labels[r] == t for r, t in zip(nearest, truth, strict=True))
        total += len(truth)
    return {"accuracy": right / total, "frames": total, "maps": sorted(by_lab)}
