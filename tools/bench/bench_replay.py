"""Benchmark: replay speed against a decode-only loop, and replay memory against log length.

Measured side by side in one run, on one twin log of ``--frames`` frames (procedural lab
``--seed``, its standard and extended paths, rendered once into ``--workdir``):

- **decode-only**: read the log (``iter_frames``), decode each JPEG into its tiny image
  (``tiny_image``): the least any replay must do;
- **replay**: ``streamplace.replay.run_replay`` with the default settings and ``--smooth``
  (DBN + softmax, rejection, Bayes filter, fixed lag, forward-backward, Viterbi), no Rerun;
- the ratio of the two (target: at least 0.85), each the median of ``--passes`` passes,
  alternated so that both see the same machine;
- **peak RSS** of a replay in a fresh process, on the log and on a log ``--long`` times
  longer (the same frames repeated as further drives, later in time): the long one should be
  within 10% of the short one (memory flat in the length of the log; :mod:`peak_rss`,
  shared with ``bench_bags.py``).

    PYTHONPATH=. python tools/bench/bench_replay.py --workdir /tmp/bench-replay
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import click
from peak_rss import peak_rss_line


def build(workdir: Path, seed: int, frames: int, long: int) -> tuple[Path, Path, Path]:
    """The short log, the long log and a model, made once into ``workdir``."""
    from streamplace.classifier.configs import DBNConfig, TrainConfig
    from streamplace.classifier.training import train_model
    from streamplace.logs import FrameRecord, SequenceMeta, create_log, iter_frames
    from streamplace.logs.pack import SequenceClip, pack
    from streamplace.twin import RenderRequest
    from streamplace.twin.job import render_sequence

    workdir.mkdir(parents=True, exist_ok=True)
    short = workdir / f"twin{seed}-{frames}.mcap"
    if not short.exists():
        folders = []
        for number in (1, 2):
            folder = workdir / "twin" / f"twin{seed}" / f"seq{number}_cloudy1"
            if not (folder / "localization" / "places.lst").is_file():
                folder, _ = render_sequence(
                    RenderRequest(
                        workdir / "twin", procedural=seed, sequence=number, condition="cloudy"
                    )
                )
            folders.append(folder)
        pack(folders, short, clip=SequenceClip(max_frames=frames // 2 + frames % 2), force=True)
    long_log = workdir / f"twin{seed}-{frames}x{long}.mcap"
    if not long_log.exists():
        span = 0
        with create_log(long_log, force=True) as writer:
            for k in range(long):
                by_seq: dict[str, list[FrameRecord]] = {}
                for f in iter_frames(short):
                    assert f.label is not None
                    rec = FrameRecord(
                        f.log_time_ns + k * (span + 10**12), f.jpeg, f.pose, f.label, f.image_name
                    )
                    by_seq.setdefault(f.sequence, []).append(rec)
                for name, recs in by_seq.items():
                    lab, seq = name.split("/")
                    meta = SequenceMeta("COLD twin", lab, f"{seq[:-1]}{k + 1}", "cloudy", "A", "")
                    writer.add_sequence(meta, recs, [])
                if k == 0:
                    times = [r.stamp_ns for recs in by_seq.values() for r in recs]
                    span = max(times) - min(times)
    model = workdir / "model.safetensors"
    if not model.exists():
        # the replay's cost does not depend on how long the DBN was trained
        train_model([short], model, TrainConfig(dbn=DBNConfig(epochs=(5, 5), seed=0)), force=True)
    return short, long_log, model


def decode_only(log: Path) -> int:
    from streamplace.classifier.features import tiny_image
    from streamplace.logs import iter_frames

    n = 0
    for frame in iter_frames(log):
        tiny_image(frame.jpeg)
        n += 1
    return n


def replay_once(log: Path, model: Path, smooth: bool) -> int:
    from streamplace.replay import ReplayConfig, run_replay

    report, _ = run_replay([log], model, ReplayConfig(smooth=smooth))
    return report.frames


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@click.option(
    "--workdir",
    type=click.Path(path_type=Path, file_okay=False),
    default=Path("/tmp/bench-replay"),
    show_default=True,
    help="Where the logs and the model are made once and kept.",
)
@click.option("--seed", type=int, default=3, show_default=True, help="Procedural lab seed.")
@click.option(
    "--frames", type=int, default=2000, show_default=True, help="Frames of the short log."
)
@click.option(
    "--long", type=int, default=10, show_default=True, help="Long log length, in short logs."
)
@click.option("--passes", type=int, default=3, show_default=True, help="Timed passes of each.")
def main(workdir: Path, seed: int, frames: int, long: int, passes: int) -> None:
    from streamplace.cli.process import setup_torch

    setup_torch(1)

    short, long_log, model = build(workdir, seed, frames, long)
    decode_times: list[float] = []
    replay_times: list[float] = []
    smooth_times: list[float] = []
    count = 0
    for _ in range(passes):
        t = time.perf_counter()
        count = decode_only(short)
        decode_times.append(time.perf_counter() - t)
        t = time.perf_counter()
        assert replay_once(short, model, smooth=False) == count
        replay_times.append(time.perf_counter() - t)
        t = time.perf_counter()
        assert replay_once(short, model, smooth=True) == count
        smooth_times.append(time.perf_counter() - t)
    decode_fps = count / statistics.median(decode_times)
    replay_fps = count / statistics.median(replay_times)
    smooth_fps = count / statistics.median(smooth_times)
    print(f"log: {short} ({count} frames), 1 torch thread, median of {passes} passes")
    print(f"decode only (read + JPEG + tiny image): {decode_fps:8.1f} frames/s")
    print(f"replay (filter + 1 s lag, no Rerun):    {replay_fps:8.1f} frames/s")
    print(f"replay --smooth (+ forward-backward):   {smooth_fps:8.1f} frames/s")
    print(f"ratio replay / decode-only: {replay_fps / decode_fps:.3f} (target >= 0.85)")
    print(f"ratio replay --smooth / decode-only: {smooth_fps / decode_fps:.3f}")
    print(peak_rss_line(short, long_log, model, smooth=True))


if __name__ == "__main__":
    main()
