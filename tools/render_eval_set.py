"""Render and pack an evaluation set of twin logs: sequences x conditions of one lab.

    python tools/render_eval_set.py --procedural 7 --sequences 1,2 -o /tmp/evalset
    python tools/eval_tables.py /tmp/evalset/logs/*.mcap

Sequences of one lab are separate drives (odd: standard path, even: extended path), each
rendered under every condition. Logs go to ``<out>/logs/<lab>_seq<N>_<cond>1.mcap``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from streamplace.cli import run_pack
from streamplace.cold import CONDITIONS
from streamplace.twin.command import render_sequence


@click.command()
@click.option("--procedural", "seed", type=int, default=7, show_default=True)
@click.option("--sequences", default="1,2", show_default=True, help="Sequence numbers.")
@click.option("--conditions", default=",".join(CONDITIONS), show_default=True)
@click.option("--every", type=int, default=1, show_default=True, help="Keep every K-th frame.")
@click.option("-o", "--out", type=click.Path(path_type=Path), required=True)
def main(seed: int, sequences: str, conditions: str, every: int, out: Path) -> None:
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    for number in (int(s) for s in sequences.split(",")):
        for condition in conditions.split(","):
            folder, _ = render_sequence(
                out / "twin",
                procedural=seed,
                sequence=number,
                condition=condition,
                every=every,
                force=True,
            )
            log = logs / f"{folder.parent.name}_{folder.name}.mcap"
            if run_pack([folder], log, force=True) != 0:
                sys.exit(1)


if __name__ == "__main__":
    main()
