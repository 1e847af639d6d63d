"""Print the twin's 1-nearest-neighbour learnability figures (issue 3's baseline).

    python tools/measure_learnability.py [--lab 3]

The setup of ``tests/twin/test_learnability.py``: 32x24 grey tiny images with per-image
mean/std normalization, 1-NN trained on every 4th frame of ``seq2_cloudy1`` of a procedural
lab, tested on every 6th frame of other drives (sequence 4, and run 2 of sequence 2) and of
the training drive under other light. Prints accuracy and the majority-class rate.
"""

from __future__ import annotations

import click
import cv2
import numpy as np
from sklearn.neighbors import KNeighborsClassifier

from streamplace.twin.job import job_from_procedural
from streamplace.twin.render import Renderer
from streamplace.twin.scene import build_scene

TESTS = [
    (4, "cloudy", 1),
    (4, "sunny", 1),
    (4, "night", 1),
    (2, "night", 1),
    (2, "sunny", 1),
    (2, "cloudy", 2),
    (2, "sunny", 2),
    (2, "night", 2),
]


def tiny(rgb: np.ndarray) -> np.ndarray:
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    t = cv2.resize(grey, (32, 24), interpolation=cv2.INTER_AREA).astype(np.float32).ravel()
    return (t - t.mean()) / (t.std() + 1e-6)


def run(lab: int, number: int, condition: str, run: int, every: int):
    job = job_from_procedural(lab, number, condition, None, run=run)
    renderer = Renderer(build_scene(job.plan, keep_free=job.keep_free), condition, job.run_seed)
    frames = job.frames[::every]
    x = np.stack([tiny(renderer.render(f.pose, f.yaw_rate)) for f in frames])
    return x, np.array([f.label for f in frames])


@click.command()
@click.option("--lab", type=int, default=3, show_default=True, help="Procedural lab seed.")
def main(lab: int) -> None:
    x, y = run(lab, 2, "cloudy", 1, 4)
    knn = KNeighborsClassifier(n_neighbors=1).fit(x, y)
    print(f"1-NN trained on twin{lab}/seq2_cloudy1 ({len(y)} frames)")
    for number, condition, k in TESTS:
        xt, yt = run(lab, number, condition, k, 6)
        accuracy = float((knn.predict(xt) == yt).mean())
        majority = max(float((yt == c).mean()) for c in set(yt))
        print(f"  seq{number}_{condition}{k}: {accuracy:.3f}  (majority {majority:.3f})")


if __name__ == "__main__":
    main()
