"""``train --threads`` beyond the CPUs the process may use: torch then runs that many
threads on fewer cores, and training slows to a crawl (1024 threads on 2 cores did not
finish 40 frames in two minutes). The count is kept, since the model's bytes depend on it,
and a note says so."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
import torch
from builders import synthetic_rows, write_sequence
from click.testing import CliRunner

from streamplace.cli import main
from streamplace.logs.pack import pack

TINY = ["--layers", "8", "--epochs", "1", "--fine-tune-epochs", "1", "--quiet"]


@pytest.fixture(autouse=True)
def _torch_threads_restored() -> Iterator[None]:
    """train sets torch's thread count for the whole process; the other tests keep theirs."""
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


def cpus() -> int:
    return len(os.sched_getaffinity(0))


def train(tmp_path: Path, threads: int) -> tuple[int, list[str]]:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(12))
    log = tmp_path / "run.mcap"
    pack([seq], log, progress=False)
    model = tmp_path / "m.safetensors"
    args = ["train", str(log), "-o", str(model), "--threads", str(threads), *TINY]
    result = CliRunner().invoke(main, args)
    notes = [line for line in result.stderr.splitlines() if line.startswith("streamplace:")]
    return result.exit_code, notes


def test_more_threads_than_cpus_is_noted(tmp_path: Path) -> None:
    n = cpus()
    code, notes = train(tmp_path, n + 1)
    assert code == 0
    assert notes == [
        f"streamplace: note: --threads {n + 1} is more than the {n} CPU(s) this process may "
        f"use; training runs slower than with --threads {n} (the count is kept: the model's "
        "bytes depend on it)"
    ]


def test_threads_within_the_cpus_are_not_noted(tmp_path: Path) -> None:
    code, notes = train(tmp_path, cpus())
    assert code == 0
    assert notes == []
