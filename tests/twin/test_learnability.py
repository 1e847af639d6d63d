"""The twin's task is learnable but hard, like COLD (thesis table 5.2: 70-90% per frame).

Baseline: 1-nearest-neighbour on 32x24 grey tiny images with per-image mean/std
normalization (thesis section 3.3's preprocessing), trained on one cloudy run of procedural
lab 3's extended path (sequence 2), tested per frame on other runs:

* another drive of the extended path (sequence 4: new waypoints, new run changes) in cloudy
  and in sunny light;
* the training drive itself (sequence 2, run 1) at night and in sunny light: the same poses
  and run changes, new light only;
* another drive of the extended path at night (new waypoints, new run changes, new light).

The bands hold the figures measured when this test was written, with about +-0.1
tolerance; each must beat the majority-class rate (about 0.50 here: the corridor) and stay
well below 100%. Measured on lab 3 (the run seed shared by a drive's conditions): another
drive 0.66 cloudy, 0.66 sunny and 0.58 at night; the training drive at night 0.82 and sunny
0.93. For reference, another run (K=2) of sequence 2, not asserted: 0.69 cloudy, 0.69 sunny,
0.63 at night (majority 0.55). Night costs some points, as in COLD, where the lamp light
costs 5-20 points but leaves the rooms recognisable.
"""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.neighbors import KNeighborsClassifier

from streamplace.twin.job import job_from_procedural
from streamplace.twin.probe import normalized_tiny_vector
from streamplace.twin.render.renderer import Renderer
from streamplace.twin.scene.build import build_scene

LAB_SEED = 3
TRAIN_EVERY = 4  # every 4th frame of the training run (about 0.8 s apart)
TEST_EVERY = 6  # every 6th frame of a test run


def run(number: int, condition: str, every: int) -> tuple[np.ndarray, np.ndarray]:
    job = job_from_procedural(LAB_SEED, number, condition, None)
    renderer = Renderer(build_scene(job.plan, keep_free=job.keep_free), condition, job.run_seed)
    frames = job.frames[::every]
    x = np.stack([normalized_tiny_vector(renderer.render(f.pose, f.yaw_rate)) for f in frames])
    return x, np.array([f.label for f in frames])


@pytest.fixture(scope="module")
def baseline() -> KNeighborsClassifier:
    x, y = run(2, "cloudy", TRAIN_EVERY)
    assert len(set(y)) >= 6  # the extended path visits every room
    return KNeighborsClassifier(n_neighbors=1).fit(x, y)


@pytest.mark.parametrize(
    ("number", "condition", "low", "high"),
    [
        (4, "cloudy", 0.52, 0.80),  # measured 0.66
        (4, "sunny", 0.55, 0.80),  # measured 0.66
        (2, "night", 0.70, 0.90),  # measured 0.82
        (2, "sunny", 0.80, 0.97),  # measured 0.93
        (4, "night", 0.50, 0.70),  # measured 0.58
    ],
)
@pytest.mark.slow
def test_nearest_neighbour_is_above_chance_and_below_perfect(
    baseline: KNeighborsClassifier, number: int, condition: str, low: float, high: float
) -> None:
    x, y = run(number, condition, TEST_EVERY)
    accuracy = float((baseline.predict(x) == y).mean())
    majority = max(float((y == c).mean()) for c in set(y))
    assert accuracy > majority + 0.05, (accuracy, majority)
    assert low <= accuracy <= high, accuracy
