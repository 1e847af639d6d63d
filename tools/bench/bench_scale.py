"""Benchmark for the scale plan (docs/scale.md): render throughput with ``--jobs 1`` and
``--jobs 2`` side by side, then the cost of ``streamplace train`` at growing training sets.

Render: ``streamplace render --places LAB`` (every real label file of the lab, one
sequence each; ``--every``/``--max-frames`` pick the same frames for both) is timed as a
command, ``--jobs 1`` and ``--jobs 2`` alternately, ``--passes`` times each; frames/s is
frames over the command's wall time (building, scenes, spawning the workers included).
A control first says how many cores two CPU-bound processes get at that moment (the
machine may be shared: 1.0 means a second worker has no core of its own).

Train: procedural lab ``twin<SEED>``'s sequences (cloudy, every frame; sequences 1.. and
runs 1..3, in the order of ``DRIVES``) are rendered and packed into ``--workdir`` once
(kept for reruns), then ``streamplace train --threads 1`` runs on the first drives that
make at least each ``--sizes`` frames, one at a time, under ``/usr/bin/time -v`` (wall
time, user + system CPU time, peak RSS; and the machine's 1-minute load average after).
The training defaults are the command's (layers 256,128, epochs 300,100, fine-tuning at
most 60 epochs with early stopping, refit).

    PYTHONPATH=. python3 tools/bench/bench_scale.py render \
        --places ../shared/data/cold-samples/freiburg
    PYTHONPATH=. python3 tools/bench/bench_scale.py train --workdir /tmp/scale \
        --sizes 2500,5000,10000
"""

from __future__ import annotations

import multiprocessing
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import click

#: (sequence N, run K) of the procedural lab, in the order they are added to a set.
DRIVES = [(n, k) for n in (1, 2, 3, 4, 5) for k in (1, 2, 3)]
#: One BLAS/OpenMP thread everywhere: the machine may be shared.
ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def _env() -> dict[str, str]:
    return {**os.environ, **ONE_THREAD}


def _spin(_: int) -> float:
    t = time.perf_counter()
    x = 0
    for i in range(5_000_000):
        x += i
    return time.perf_counter() - t


def _parallelism() -> float:
    """Cores this process gets now: a pure-Python loop run alone, then twice at once in
    two spawned processes; 2.0 when both run as fast as one alone, 1.0 when they share."""
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        alone = pool.map(_spin, [0])[0]
    with ctx.Pool(2) as pool:
        both = pool.map(_spin, [0, 1])
    return 2 * alone / max(both)


def bench_render(places: Path, every: int, max_frames: int, passes: int) -> None:
    """``streamplace render --places`` with ``--jobs 1`` and ``--jobs 2``, alternately."""
    print(f"control: two CPU-bound processes run at {_parallelism():.2f} cores")
    clip = ["--every", str(every), "--max-frames", str(max_frames)]
    base = ["streamplace", "render", "--places", str(places), "--condition", "cloudy"]
    rates: dict[int, list[float]] = {1: [], 2: []}
    frames = 0
    with tempfile.TemporaryDirectory(prefix="bench-render-") as tmp:
        for p in range(passes):
            for jobs in (1, 2):
                out = Path(tmp) / f"j{jobs}-{p}"
                cmd = [*base, *clip, "-o", str(out), "--no-progress", "--jobs", str(jobs)]
                t = time.perf_counter()
                done = subprocess.run(cmd, env=_env(), check=True, capture_output=True, text=True)
                seconds = time.perf_counter() - t
                frames = sum(int(m) for m in re.findall(r"rendered (\d+) frames", done.stdout))
                rates[jobs].append(frames / seconds)
                print(f"pass {p + 1} --jobs {jobs}: {frames} frames in {seconds:.1f} s")
                shutil.rmtree(out)
    one, two = (sorted(rates[j])[len(rates[j]) // 2] for j in (1, 2))
    print(f"frames per command: {frames}; median frames/s: --jobs 1 {one:.1f}, --jobs 2 {two:.1f}")
    print(
        f"ratio --jobs 2 / --jobs 1: {two / one:.2f} "
        f"(1-minute load after: {os.getloadavg()[0]:.1f})"
    )


def _logs(workdir: Path, seed: int, needed: int) -> list[tuple[Path, int]]:
    """The packed logs of the first drives, rendered when missing, until ``needed`` frames."""
    out: list[tuple[Path, int]] = []
    total = 0
    for n, k in DRIVES:
        if total >= needed:
            break
        name = f"seq{n}_cloudy{k}"
        log = workdir / "logs" / f"{name}.mcap"
        folder = workdir / "twin" / f"twin{seed}" / name
        if not log.exists():
            if not folder.exists():
                cmd = ["streamplace", "render", "--procedural", str(seed), "--sequence", str(n)]
                cmd += ["--run", str(k), "--condition", "cloudy", "-o", str(workdir / "twin")]
                subprocess.run([*cmd, "--no-progress"], env=_env(), check=True)
            log.parent.mkdir(parents=True, exist_ok=True)
            subprocess.run(["streamplace", "pack", str(folder), "-o", str(log)], check=True)
        count = len(list((folder / "std_cam").glob("*.jpeg")))
        out.append((log, count))
        total += count
    return out


def bench_train(workdir: Path, seed: int, sizes: list[int]) -> None:
    """``streamplace train --threads 1`` on the first drives that make each size."""
    print(
        f"{'frames':>7} {'logs':>5} {'wall s':>8} {'CPU s':>7} {'peak RSS MB':>12} "
        f"{'load 1 min':>9}"
    )
    for size in sizes:
        logs = _logs(workdir, seed, size)
        frames = sum(c for _, c in logs)
        model = workdir / f"model-{size}.safetensors"
        cmd = ["/usr/bin/time", "-v", "streamplace", "train", *[str(p) for p, _ in logs]]
        cmd += ["-o", str(model), "--force", "--threads", "1", "--no-progress"]
        done = subprocess.run(cmd, env=_env(), check=True, capture_output=True, text=True)
        wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", done.stderr)
        rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", done.stderr)
        cpu = re.findall(r"(?:User|System) time \(seconds\): ([\d.]+)", done.stderr)
        if wall is None or rss is None or len(cpu) != 2:
            raise SystemExit(f"no /usr/bin/time -v figures in:\n{done.stderr}")
        parts = [float(v) for v in wall.group(1).split(":")]
        seconds = sum(v * 60**i for i, v in enumerate(reversed(parts)))
        load = os.getloadavg()[0]
        print(
            f"{frames:>7} {len(logs):>5} {seconds:>8.1f} {sum(map(float, cpu)):>7.1f} "
            f"{int(rss.group(1)) / 1024:>12.0f} {load:>9.1f}"
        )
        for line in done.stdout.splitlines():
            print(f"        {line}")


@click.group(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
def main() -> None:
    pass


@main.command("render", help="Render throughput, --jobs 1 and 2.")
@click.option(
    "--places",
    type=click.Path(path_type=Path),
    required=True,
    help="A lab folder of label files.",
)
@click.option("--every", type=int, default=10, show_default=True, help="Keep every K-th frame.")
@click.option("--max-frames", type=int, default=100, show_default=True, help="Per sequence.")
@click.option("--passes", type=int, default=2, show_default=True, help="Commands per --jobs value.")
def render_command(places: Path, every: int, max_frames: int, passes: int) -> None:
    bench_render(places, every, max_frames, passes)


@main.command("train", help="Training wall time and peak RSS at growing sizes.")
@click.option(
    "--workdir",
    type=click.Path(path_type=Path, file_okay=False),
    required=True,
    help="Where the drives' renders and logs are kept for reruns, and the models written.",
)
@click.option("--seed", type=int, default=3, show_default=True, help="Procedural lab seed.")
@click.option("--sizes", default="2500,5000,10000", show_default=True, help="Frames, at least.")
def train_command(workdir: Path, seed: int, sizes: str) -> None:
    try:
        counts = [int(s) for s in sizes.split(",")]
    except ValueError:
        raise click.BadParameter(
            f"{sizes!r}: not comma-separated numbers", param_hint="--sizes"
        ) from None
    bench_train(workdir, seed, counts)


if __name__ == "__main__":
    main()
