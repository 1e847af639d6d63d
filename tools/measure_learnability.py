"""Print the twin's 1-nearest-neighbour learnability figures, per lighting condition.

    python tools/measure_learnability.py                     # procedural lab 3
    python tools/measure_learnability.py --cold ../shared/data/cold-samples

The setup of ``tests/twin/test_learnability.py`` (:mod:`streamplace.twin.probe`): 32x24
grey tiny images with per-image mean/std normalization, 1-NN trained on every 4th frame of
one cloudy drive, tested on every 6th frame of other drives, on the rooms both hold.

- Procedural lab ``--lab``: trained on ``seq2_cloudy1``, tested on sequence 4 (another
  drive), on the training drive under other light and on run 2 of sequence 2.
- ``--cold FOLDER`` (real label files; images rendered, paths, times and labels real): per
  lab part, one building from all its label files; trained on the part's first sequence
  under cloudy light, tested on the part's other sequences and on run 2 of the training
  sequence, under each condition.

Each line gives the accuracy, the majority-class rate and, for night, the gap to cloudy
(the COLD-like night asks for at most 10 points).
"""

from __future__ import annotations

from pathlib import Path

import click

from streamplace.cold import CONDITIONS
from streamplace.twin.job import RenderJob, job_from_procedural, jobs_from_places
from streamplace.twin.plans.building import find_label_files, group_by_part, read_label_file
from streamplace.twin.probe import F32, Score, nearest_neighbour, tiny_images

TRAIN_EVERY = 4
TEST_EVERY = 6


def report(name: str, train: tuple[F32, list[str]], tests: dict[str, RenderJob]) -> None:
    for test_name, job in tests.items():
        scores: dict[str, Score] = {}
        for condition in CONDITIONS:
            scores[condition] = nearest_neighbour(train, tiny_images(job, condition, TEST_EVERY))
        for condition, s in scores.items():
            gap = ""
            if condition != "cloudy":
                gap = f"  ({100 * (s.accuracy - scores['cloudy'].accuracy):+.1f} points)"
            print(
                f"  {name} -> {test_name} {condition:6s}: {s.accuracy:.3f}  "
                f"(majority {s.majority:.3f}, {s.frames} frames){gap}",
                flush=True,
            )


def procedural(lab: int) -> None:
    train_job = job_from_procedural(lab, 2, "cloudy", None, run=1)
    train = tiny_images(train_job, "cloudy", TRAIN_EVERY)
    print(f"1-NN trained on twin{lab}/seq2_cloudy1 ({len(train[1])} frames)")
    tests = {
        "seq4 run 1": job_from_procedural(lab, 4, "cloudy", None, run=1),
        "seq2 run 1 (same drive)": train_job,
        "seq2 run 2": job_from_procedural(lab, 2, "cloudy", None, run=2),
    }
    report(f"twin{lab}/seq2", train, tests)


def real(folder: Path) -> None:
    files = [read_label_file(p) for p in find_label_files(folder)]
    for group in group_by_part(files):
        paths = [f.places for f in group]
        first = jobs_from_places(paths, "cloudy", None)
        second = jobs_from_places(paths, "cloudy", None, 2)
        lab, part = group[0].info.lab, group[0].info.part
        train = tiny_images(first[0], "cloudy", TRAIN_EVERY)
        print(
            f"1-NN trained on the twin of {lab} part {part} {first[0].name} "
            f"({len(train[1])} frames)"
        )
        tests = {f"{j.name.split('_')[0]} run 1": j for j in first[1:]}
        tests[f"{first[0].name.split('_')[0]} run 2"] = second[0]
        report(f"{lab}/{first[0].name.split('_')[0]}", train, tests)


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@click.option("--lab", type=int, default=3, show_default=True, help="Procedural lab seed.")
@click.option(
    "--cold",
    type=click.Path(path_type=Path, file_okay=False, exists=True),
    help="A folder of real COLD label files (e.g. ../shared/data/cold-samples).",
)
def main(lab: int, cold: Path | None) -> None:
    if cold is None:
        procedural(lab)
    else:
        real(cold)


if __name__ == "__main__":
    main()
