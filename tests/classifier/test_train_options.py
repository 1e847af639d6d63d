"""``train`` options whose values each pass their range but ask too much of the machine.

- ``--threads`` beyond the CPUs the process may use: torch then runs that many threads on
  fewer cores, and training slows to a crawl (1024 threads on 2 cores did not finish 40
  frames in two minutes). The count is kept, since the model's bytes depend on it, and a
  note says so.
- ``--layers`` whose sizes multiply into more weights than a stack may have (each size is
  at most 16384, but ``16384,16384,16384`` is 3 GiB of weights): an option error before
  any log is read."""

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


@pytest.mark.parametrize("layers", ["16384,16384", "4096,16384,16384", "16384," * 9 + "1"])
def test_a_stack_of_too_many_weights_is_refused_before_any_log_is_read(
    tmp_path: Path, layers: str
) -> None:
    """Defect: the stack was built, and took the machine's memory, when the log was read.
    The log given does not exist: the layers are refused before anything is read."""
    epochs = ",".join("1" for _ in layers.split(","))
    model = tmp_path / "m.safetensors"
    args = ["train", str(tmp_path / "none.mcap"), "-o", str(model)]
    result = CliRunner().invoke(main, [*args, "--layers", layers, "--epochs", epochs])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"streamplace: --layers {layers}: "), lines
    assert "weights, more than the 268,435,456 a stack may have" in lines[0]
    assert not model.exists()


def test_the_largest_stack_allowed_is_accepted(tmp_path: Path) -> None:
    """768*16384 + 16384*8192 weights: under the limit, so the missing log is what is said."""
    args = ["train", str(tmp_path / "none.mcap"), "-o", str(tmp_path / "m.safetensors")]
    result = CliRunner().invoke(main, [*args, "--layers", "16384,8192", "--epochs", "1,1"])
    assert result.exit_code == 1
    assert "none.mcap: no such log file" in result.stderr


def test_the_stack_limit_is_the_configs_so_evaluate_and_the_library_keep_it_too() -> None:
    from streamplace.classifier.configs import DBNConfig

    with pytest.raises(ValueError, match="weights, more than the 268,435,456 a stack may have"):
        DBNConfig(layers=(16384, 16384), epochs=(1, 1))
    DBNConfig(layers=(16384, 8192), epochs=(1, 1))  # the largest allowed is accepted
