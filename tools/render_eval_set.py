"""Render and pack an evaluation set of twin logs: sequences x conditions of one lab.

    python tools/render_eval_set.py --procedural 7 -o /tmp/evalset
    python tools/render_eval_set.py --cold ../shared/data/cold-samples -o /tmp/evalset
    streamplace evaluate /tmp/evalset/logs -o /tmp/evalset/report

With ``--cold``, every real label file below the folder is rendered through the building
of its lab part (one building per part, from all its label files), run 1 along the
recorded path and runs 2, 3 ... along it on other days (the images are rendered; paths,
times and labels are real). Nothing is written next to the label files.

Every run K of every sequence N is a drive of its own (odd N: standard path, even N:
extended path; runs of one N follow the same kind of path), rendered under every
condition. The default, sequence 1 with runs 1 and 2, is COLD's protocol: train on one
run, test on other runs of the same path. Logs go to ``<out>/logs/<lab>_seq<N>_<cond><K>.mcap``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from streamplace.cli import run_pack
from streamplace.cli.logs import PackRequest
from streamplace.cli.options import output_option
from streamplace.cold import CONDITIONS
from streamplace.twin import RenderRequest
from streamplace.twin.job import render_sequence, render_sequences


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@click.option(
    "--procedural", "seed", type=int, default=7, show_default=True, help="Procedural lab seed."
)
@click.option(
    "--cold",
    type=click.Path(path_type=Path, file_okay=False, exists=True),
    help="Render the real label files below this folder instead of a procedural lab.",
)
@click.option("--sequences", default="1", show_default=True, help="Sequence numbers N.")
@click.option("--runs", default="1,2", show_default=True, help="Run numbers K of each.")
@click.option(
    "--conditions", default=",".join(CONDITIONS), show_default=True, help="Lighting conditions."
)
@click.option("--every", type=int, default=1, show_default=True, help="Keep every K-th frame.")
@output_option(
    "--out",
    name="out",
    type=click.Path(path_type=Path),
    required=True,
    help="The set's folder: renders in <out>/twin, logs in <out>/logs.",
)
def main(
    seed: int,
    cold: Path | None,
    sequences: str,
    runs: str,
    conditions: str,
    every: int,
    out: Path,
) -> None:
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    if cold is not None:
        for run in (int(k) for k in runs.split(",")):
            for condition in conditions.split(","):
                started = time.perf_counter()
                done = render_sequences(
                    RenderRequest(
                        out / "twin",
                        places=(cold,),
                        run=run,
                        condition=condition,
                        every=every,
                        force=True,
                    )
                )
                seconds = time.perf_counter() - started
                frames = sum(count for _, count in done)
                print(
                    f"run {run} {condition}: {frames} frames in {seconds:.0f} s "
                    f"({1000 * seconds / frames:.1f} ms/frame)",
                    flush=True,
                )
                for folder, _ in done:
                    log = logs / f"{folder.parent.name}_{folder.name}.mcap"
                    if run_pack(PackRequest(seq_dirs=(folder,), output=log, force=True)) != 0:
                        sys.exit(1)
        return
    drives = [(int(n), int(k)) for n in sequences.split(",") for k in runs.split(",")]
    for number, run in drives:
        for condition in conditions.split(","):
            folder, _ = render_sequence(
                RenderRequest(
                    out / "twin",
                    procedural=seed,
                    sequence=number,
                    run=run,
                    condition=condition,
                    every=every,
                    force=True,
                )
            )
            log = logs / f"{folder.parent.name}_{folder.name}.mcap"
            if run_pack(PackRequest(seq_dirs=(folder,), output=log, force=True)) != 0:
                sys.exit(1)


if __name__ == "__main__":
    main()
