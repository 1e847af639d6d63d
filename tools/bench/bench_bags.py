"""Benchmark: replay of a ROS 2 bag read directly against replay of the same frames packed
by streamplace, and replay memory against the bag's length.

Measured side by side in one run, on one twin drive (procedural lab ``--seed``,
``seq1_cloudy1``, rendered once into ``--workdir``):

- **packed**: ``streamplace.replay.run_replay`` of the drive packed from its COLD folder
  (``pack``), default settings, no Rerun;
- **bag**: the same replay of the drive exported as a rosbag2 MCAP folder
  (``streamplace export``: ``sensor_msgs/CompressedImage`` with the same JPEG bytes,
  ``nav_msgs/Odometry``, the map pose), read directly with its ``ROOMS.csv``: rosbags
  reads and deserializes the CDR messages, the frames are joined by time and read back
  as the log pack would write;
- the ratio bag / packed, frames per second, each the median of ``--passes`` passes,
  alternated so that both see the same machine (target: at least 0.9); the two replays'
  figures are checked equal;
- **peak RSS** of a replay of the bag in a fresh process, and of a bag ``--long`` times
  longer (the drive's messages written again by rosbags' writer, later in time): the long
  one should be within 10% of the short one (memory flat in the length of the recording;
  :mod:`peak_rss`, shared with ``bench_replay.py``).

    PYTHONPATH=. python tools/bench/bench_bags.py --workdir /tmp/bench-bags
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import TYPE_CHECKING

import click
from peak_rss import peak_rss_line

if TYPE_CHECKING:
    from streamplace.replay import ReplayInput


def build(workdir: Path, seed: int, long: int) -> tuple[Path, Path, Path, Path, Path]:
    """The packed log, the bag and its ROOMS.csv, the long bag and a model, made once."""
    from streamplace.bags.export import export_sequence
    from streamplace.classifier.configs import DBNConfig, TrainConfig
    from streamplace.classifier.training import train_model
    from streamplace.logs.pack import pack
    from streamplace.twin import RenderRequest
    from streamplace.twin.job import render_sequence

    workdir.mkdir(parents=True, exist_ok=True)
    folder = workdir / "twin" / f"twin{seed}" / "seq1_cloudy1"
    if not (folder / "localization" / "places.lst").is_file():
        folder, _ = render_sequence(
            RenderRequest(workdir / "twin", procedural=seed, sequence=1, condition="cloudy")
        )
    log = workdir / "packed.mcap"
    if not log.exists():
        pack([folder], log, force=True)
    bag = workdir / "bag"
    if not bag.exists():
        export_sequence(folder, bag, "rosbag2")
    rooms = bag / "ROOMS.csv"
    long_bag = workdir / f"bag-x{long}"
    if not long_bag.exists():
        _repeat(bag, long_bag, long)
    model = workdir / "model.safetensors"
    if not model.exists():
        # the replay's cost does not depend on how long the DBN was trained
        train_model([log], model, TrainConfig(dbn=DBNConfig(epochs=(5, 5), seed=0)), force=True)
    return log, bag, rooms, long_bag, model


def _repeat(bag: Path, out: Path, times: int) -> None:
    """``bag``'s messages written ``times`` over into the rosbag2 MCAP folder ``out`` by
    rosbags' writer, each copy after the previous (the CDR bytes as they are)."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    with AnyReader([bag]) as reader, Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        span = reader.end_time - reader.start_time + 10**9
        conns = {
            c.topic: w.add_connection(c.topic, c.msgtype, typestore=ts) for c in reader.connections
        }
        for k in range(times):
            for connection, t_ns, raw in reader.messages():
                w.write(conns[connection.topic], t_ns + k * span, raw)


def replay_once(source: Path | ReplayInput, model: Path) -> tuple[int, dict[str, object]]:
    from streamplace.replay import ReplayConfig, run_replay

    report, figures = run_replay([source], model, ReplayConfig())
    return report.frames, figures


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@click.option(
    "--workdir",
    type=click.Path(path_type=Path, file_okay=False),
    default=Path("/tmp/bench-bags"),
    show_default=True,
    help="Where the drive, its bag, the long bag and the model are made once and kept.",
)
@click.option("--seed", type=int, default=3, show_default=True, help="Procedural lab seed.")
@click.option("--long", type=int, default=10, show_default=True, help="Long bag length, in drives.")
@click.option("--passes", type=int, default=3, show_default=True, help="Timed passes of each.")
def main(workdir: Path, seed: int, long: int, passes: int) -> None:
    from streamplace.cli.process import setup_torch

    setup_torch(1)

    from streamplace.bags.importer import ImportConfig
    from streamplace.replay import open_input

    log, bag, rooms, long_bag, model = build(workdir, seed, long)
    config = ImportConfig(labels=rooms, lab=f"twin{seed}", sequence="seq1_cloudy1")
    packed_times: list[float] = []
    bag_times: list[float] = []
    frames = 0
    for _ in range(passes):
        t = time.perf_counter()
        frames, packed_figures = replay_once(log, model)
        packed_times.append(time.perf_counter() - t)
        t = time.perf_counter()
        bag_frames, bag_figures = replay_once(open_input(bag, config), model)
        bag_times.append(time.perf_counter() - t)
        if bag_frames != frames or bag_figures != packed_figures:
            raise SystemExit("the replays of the bag and of the packed log differ")
    packed_fps = frames / statistics.median(packed_times)
    bag_fps = frames / statistics.median(bag_times)
    print(
        f"drive: twin{seed}/seq1_cloudy1, {frames} frames; 1 torch thread; median of "
        f"{passes} passes"
    )
    print(f"replay of the packed log:          {packed_fps:8.1f} frames/s")
    print(f"replay of the rosbag2 MCAP bag:    {bag_fps:8.1f} frames/s (same figures)")
    print(f"ratio bag / packed: {bag_fps / packed_fps:.3f} (target >= 0.9)")
    print(peak_rss_line(bag, long_bag, model))


if __name__ == "__main__":
    main()
