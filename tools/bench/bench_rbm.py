"""Benchmark: CD-1 epochs of streamplace.classifier.rbm against this machine's GEMM peak and
learnergy.

Targets, on 10000 x 768 -> 256, minibatch 100:
  (a) seconds per CD-1 epoch;
  (b) the fraction of float32 GEMM throughput, measured in the same run: a CD-1 minibatch is
      5 GEMMs of 2*B*V*H FLOPs, so an epoch is 5 * 2 * N * V * H = 19.66 GFLOP; target >= 50%;
  (c) the ratio to learnergy's GaussianRBM (``learnergy.models.gaussian.GaussianRBM``) on the
      same data in the same run; target >= 3x faster.

Each thread count runs in its own subprocess (torch.set_num_threads is called once, at the
start of that process). The machine may be shared: compare the ratios, which are measured
side by side, rather than the absolute times.

    python3 tools/bench/bench_rbm.py                # 2 and 1 threads
    python3 tools/bench/bench_rbm.py --threads 2 --epochs 5 --rounds 5
"""

from __future__ import annotations

import itertools
import json
import logging
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

if TYPE_CHECKING:
    import torch

N, V, H, B = 10_000, 768, 256, 100
EPOCH_FLOP = 5 * 2 * N * V * H


def _data(seed: int) -> torch.Tensor:
    import numpy as np
    import torch

    from streamplace.classifier.features import local_normalize

    # Tiny-image-like rows: smooth low-rank structure plus noise, locally normalized (sigma = 1).
    rng = np.random.default_rng(seed)
    basis = rng.normal(size=(32, V)).astype(np.float32)
    x = rng.normal(size=(N, 32)).astype(np.float32) @ basis + rng.normal(size=(N, V)).astype(
        np.float32
    )
    return torch.from_numpy(local_normalize(x))


def _gemm_rates(repeats: int) -> dict[str, float]:
    import torch

    g = torch.Generator().manual_seed(0)
    out: dict[str, float] = {}
    shapes = {
        "gemm_100x768x256": (B, V, H),
        "gemm_2048_square": (2048, 2048, 2048),
    }
    for name, (m, k, n) in shapes.items():
        a = torch.randn(m, k, generator=g)
        b = torch.randn(k, n, generator=g)
        c = torch.empty(m, n)
        loops = repeats if m == B else max(3, repeats // 200)
        torch.mm(a, b, out=c)
        best = float("inf")
        for _ in range(3):
            start = time.perf_counter()
            for _ in range(loops):
                torch.mm(a, b, out=c)
            best = min(best, (time.perf_counter() - start) / loops)
        out[name] = 2 * m * k * n / best / 1e9
    # The five GEMMs of a CD-1 minibatch with their real shapes and transposes, nothing else.
    v0 = torch.randn(B, V, generator=g)
    w = torch.randn(V, H, generator=g) * 0.01
    c_bias = torch.zeros(H)
    b_bias = torch.zeros(V)
    h = torch.empty(B, H)
    v = torch.empty(B, V)
    inc = torch.zeros(V, H)
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(repeats // 5):
            torch.addmm(c_bias, v0, w, out=h)
            torch.addmm(b_bias, h, w.t(), out=v)
            torch.addmm(c_bias, v, w, out=h)
            inc.addmm_(v0.t(), h, beta=0.9)
            inc.addmm_(v.t(), h, alpha=-1.0)
        best = min(best, (time.perf_counter() - start) / (repeats // 5))
    out["gemm_cd1_five"] = 5 * 2 * B * V * H / best / 1e9
    return out


def _ours(data: torch.Tensor, epochs: int, **overrides: Any) -> list[float]:
    from streamplace.classifier.configs import RBMConfig
    from streamplace.classifier.rbm import train_rbm

    stamps: list[float] = []
    cfg = RBMConfig(epochs=epochs + 1, **overrides)
    stamps.append(time.perf_counter())
    train_rbm(data, cfg, on_epoch=lambda _e, _err: stamps.append(time.perf_counter()))
    return [b - a for a, b in itertools.pairwise(stamps)][1:]  # drop the warm-up epoch


class _Learnergy:
    """learnergy's GaussianRBM with the thesis settings, fitted one epoch at a time."""

    def __init__(self, data: torch.Tensor) -> None:
        import torch
        from learnergy.models.gaussian import GaussianRBM

        for name in ["learnergy", *logging.root.manager.loggerDict]:
            if name.startswith("learnergy"):
                logging.getLogger(name).setLevel(logging.WARNING)
        torch.manual_seed(0)  # learnergy draws from the global generator
        self.model = GaussianRBM(
            n_visible=V, n_hidden=H, steps=1, learning_rate=0.002, momentum=0.5, decay=0.0002
        )
        self.dataset = torch.utils.data.TensorDataset(data, torch.zeros(N))
        self.model.fit(self.dataset, batch_size=B, epochs=1)  # warm-up

    def epoch(self) -> float:
        start = time.perf_counter()
        self.model.fit(self.dataset, batch_size=B, epochs=1)
        return time.perf_counter() - start


def measure(threads: int, epochs: int, rounds: int) -> dict[str, float]:
    """Interleave ``rounds`` of (GEMM peaks, our epochs, a learnergy epoch); keep the best of each.

    On a shared machine the fastest repetition is the least disturbed one, so each figure is
    the minimum time (maximum rate) over its repetitions; medians are reported beside them.
    """
    import torch

    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)  # as the train CLI does; applies to both implementations
    data = _data(seed=0)
    theirs = _Learnergy(data)
    ours: list[float] = []
    ours_mean: list[float] = []
    learnergy: list[float] = []
    rates: dict[str, float] = {}
    for _ in range(rounds):
        for key, value in _gemm_rates(2000).items():
            rates[key] = max(rates.get(key, 0.0), value)
        ours += _ours(data, epochs)
        ours_mean += _ours(data, epochs, negative_visible="mean")
        learnergy.append(theirs.epoch())
    best = min(ours)
    achieved = EPOCH_FLOP / best / 1e9
    return {
        "threads": threads,
        "s_per_epoch": best,
        "s_per_epoch_median": statistics.median(ours),
        "s_per_epoch_mean_negative": min(ours_mean),
        "gflops_achieved": achieved,
        **rates,
        "fraction_of_shaped_gemm": achieved / rates["gemm_100x768x256"],
        "fraction_of_square_gemm": achieved / rates["gemm_2048_square"],
        "fraction_of_cd1_gemms": achieved / rates["gemm_cd1_five"],
        "learnergy_s_per_epoch": min(learnergy),
        "learnergy_s_per_epoch_median": statistics.median(learnergy),
        "speedup_vs_learnergy": min(learnergy) / best,
        "speedup_vs_learnergy_median": statistics.median(learnergy) / statistics.median(ours),
    }


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@click.option(
    "--threads", default="2,1", show_default=True, help="Comma-separated torch thread counts."
)
@click.option(
    "--epochs",
    type=int,
    default=6,
    show_default=True,
    help="Timed CD-1 epochs (after one warm-up).",
)
@click.option("--rounds", type=int, default=3, show_default=True, help="Interleaved repetitions.")
@click.option("--worker", is_flag=True, hidden=True)
def main(threads: str, epochs: int, rounds: int, worker: bool) -> None:
    sys.exit(run(threads, epochs, rounds, worker=worker))


def run(threads: str, epochs: int, rounds: int, *, worker: bool = False) -> int:
    """The benchmark, each thread count in a child of this script (``--worker``)."""
    if worker:
        print(json.dumps(measure(int(threads), epochs, rounds)))
        return 0
    repo = Path(__file__).resolve().parents[2]
    print(f"CD-1 on {N}x{V} -> {H}, minibatch {B}: {EPOCH_FLOP / 1e9:.2f} GFLOP per epoch")
    for count in threads.split(","):
        proc = subprocess.run(
            [
                sys.executable,
                __file__,
                "--worker",
                "--threads",
                count,
                "--epochs",
                str(epochs),
                "--rounds",
                str(rounds),
            ],
            capture_output=True,
            text=True,
            check=False,
            cwd=repo,
            env={**os.environ, "PYTHONPATH": str(repo)},
        )
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            return proc.returncode
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        print(f"\n--- {r['threads']} thread(s) ---")
        print(
            f"(a) streamplace CD-1: {r['s_per_epoch']:.3f} s/epoch best, "
            f"{r['s_per_epoch_median']:.3f} median "
            f"({r['gflops_achieved']:.0f} GFLOP/s); mean-field negative phase "
            f"{r['s_per_epoch_mean_negative']:.3f} s/epoch"
        )
        print(
            f"    GEMM peaks: 100x768x256 {r['gemm_100x768x256']:.0f}, the 5 CD-1 GEMMs "
            f"{r['gemm_cd1_five']:.0f}, 2048^3 {r['gemm_2048_square']:.0f} GFLOP/s"
        )
        print(
            f"(b) fraction of GEMM throughput: {r['fraction_of_shaped_gemm']:.0%} of 100x768x256, "
            f"{r['fraction_of_cd1_gemms']:.0%} of the 5 CD-1 GEMMs, "
            f"{r['fraction_of_square_gemm']:.0%} of 2048^3  (target >= 50%)"
        )
        print(
            f"(c) learnergy GaussianRBM: {r['learnergy_s_per_epoch']:.3f} s/epoch best, "
            f"{r['learnergy_s_per_epoch_median']:.3f} median -> "
            f"streamplace is {r['speedup_vs_learnergy']:.1f}x faster best to best, "
            f"{r['speedup_vs_learnergy_median']:.1f}x median to median  (target >= 3x)"
        )
        for warning in _unreliable(r):
            print(f"    WARNING: {warning}; the machine was busy, rerun when it is idle")
    return 0


def _unreliable(r: dict[str, float]) -> list[str]:
    """Signs that other load disturbed the run, so that its best-of figures mislead."""
    out: list[str] = []
    for key in ("fraction_of_shaped_gemm", "fraction_of_cd1_gemms", "fraction_of_square_gemm"):
        if r[key] > 1.0:
            out.append(f"{key} is {r[key]:.0%}, above 100% (a GEMM peak was measured while busy)")
    for best, median in (
        ("s_per_epoch", "s_per_epoch_median"),
        ("learnergy_s_per_epoch", "learnergy_s_per_epoch_median"),
    ):
        if r[median] > 2 * r[best]:
            out.append(f"{median} {r[median]:.3f} s is over twice the best {r[best]:.3f} s")
    return out


if __name__ == "__main__":
    main()
