"""Benchmark: the twin's rendering rate at 640x480 on one core (target: >= 30 frames/s).

Renders the frames of a real planned tour (procedural lab ``--seed``, extended path,
sequence 2) with the real code path (``build_scene`` + ``Renderer.render``), under each
lighting condition, and reports frames/s for render only and for render + JPEG
(``encode_jpeg``, as ``streamplace render`` writes them), plus the split between the
geometry pass and the shading pass. One thread: ``torch.set_num_threads(1)`` and
``cv2.setNumThreads(1)`` are called once at start; numpy's element-wise work is single-threaded.
The machine may be shared, so each figure is the median over ``--passes`` passes.

    PYTHONPATH=. python3 tools/bench/bench_render.py
    PYTHONPATH=. python3 tools/bench/bench_render.py --frames 300 --passes 5
"""

from __future__ import annotations

import statistics
import time

import click


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@click.option("--seed", type=int, default=3, show_default=True, help="Procedural lab seed.")
@click.option(
    "--frames", "count", type=int, default=200, show_default=True, help="Frames per pass."
)
@click.option("--passes", type=int, default=3, show_default=True, help="Passes per measurement.")
def main(seed: int, count: int, passes: int) -> None:
    import cv2
    import torch

    torch.set_num_threads(1)
    cv2.setNumThreads(1)

    from streamplace.twin.job import job_from_procedural
    from streamplace.twin.render.renderer import Renderer, encode_jpeg
    from streamplace.twin.scene.build import build_scene

    print(
        f"streamplace twin renderer, 640x480, 1 thread, lab twin{seed} seq2, "
        f"{count} frames x {passes} passes"
    )
    print(
        f"{'condition':<8} {'render fps':>11} {'+jpeg fps':>10} {'geometry ms':>12} "
        f"{'shade ms':>9} {'jpeg kB':>8}"
    )
    for condition in ("cloudy", "sunny", "night"):
        job = job_from_procedural(seed, 2, condition, None)
        t0 = time.perf_counter()
        scene = build_scene(job.plan, keep_free=job.keep_free)
        renderer = Renderer(scene, condition, job.run_seed)
        setup = time.perf_counter() - t0
        step = max(len(job.frames) // count, 1)
        frames = job.frames[::step][:count]
        renderer.render(frames[0].pose)  # warm up
        render_fps, jpeg_fps, geo_ms, shade_ms, sizes = [], [], [], [], []
        for _ in range(passes):
            t = time.perf_counter()
            for f in frames:
                renderer.render(f.pose, f.yaw_rate)
            render_fps.append(len(frames) / (time.perf_counter() - t))
            t = time.perf_counter()
            for f in frames:
                sizes.append(len(encode_jpeg(renderer.render(f.pose, f.yaw_rate))))
            jpeg_fps.append(len(frames) / (time.perf_counter() - t))
            t = time.perf_counter()
            geos = [renderer.geometry(f.pose) for f in frames[:50]]
            geo_ms.append((time.perf_counter() - t) / len(geos) * 1e3)
            t = time.perf_counter()
            for f, g in zip(frames[:50], geos, strict=True):
                renderer.shade(g, f.pose, f.yaw_rate)
            shade_ms.append((time.perf_counter() - t) / len(geos) * 1e3)
        print(
            f"{condition:<8} {statistics.median(render_fps):>11.1f} "
            f"{statistics.median(jpeg_fps):>10.1f} {statistics.median(geo_ms):>12.1f} "
            f"{statistics.median(shade_ms):>9.1f} {statistics.mean(sizes) / 1e3:>8.1f}"
            f"   (scene + renderer setup {setup:.2f} s)"
        )
    print("target: >= 30 frames/s render only, at 640x480 on one core")


if __name__ == "__main__":
    main()
