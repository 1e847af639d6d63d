"""Builders of small COLD sequence folders for tests (made at run time, not real data)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import cv2
import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from streamplace.classifier.configs import DBNConfig, FineTuneConfig, TrainConfig
from streamplace.classifier.model import fit_place_model
from streamplace.classifier.modelfile import save_model
from streamplace.cold import Pose, format_image_name, format_odom_line


def make_jpeg(seed: int, shape: tuple[int, int] = (48, 64)) -> bytes:
    """A small, distinct, valid JPEG (smooth random colour field)."""
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, size=(6, 8, 3), dtype=np.uint8)
    img = cv2.resize(small, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
    assert ok
    return bytes(buf.tobytes())


def write_sequence(
    seq_dir: Path,
    rows: list[tuple[str, str]],
    *,
    images: bool = True,
    odom: list[tuple[int, Pose]] | None = None,
) -> Path:
    """Lay out a COLD sequence folder: places.lst rows (name, label), JPEGs, odom.tdf."""
    (seq_dir / "localization").mkdir(parents=True, exist_ok=True)
    (seq_dir / "localization" / "places.lst").write_text(
        "".join(f"{name} {label}\n" for name, label in rows)
    )
    if images:
        (seq_dir / "std_cam").mkdir(exist_ok=True)
        for i, (name, _) in enumerate(rows):
            (seq_dir / "std_cam" / name).write_bytes(make_jpeg(i))
    if odom is not None:
        (seq_dir / "odom_scans").mkdir(exist_ok=True)
        (seq_dir / "odom_scans" / "odom.tdf").write_text(
            "".join(format_odom_line(t, p) + "\n" for t, p in odom)
        )
    return seq_dir


def synthetic_rows(
    n: int, *, t0_ns: int = 1_150_000_123_456_789_000, labels: tuple[str, ...] = ("CR-A", "PA-A")
) -> list[tuple[str, str]]:
    """n frames 0.204 s apart along a line, with a 60 s gap in the middle."""
    rows = []
    for i in range(n):
        t = t0_ns + i * 204_013_000 + (60_000_000_000 if i >= n // 2 else 0)
        pose = Pose(0.25 * i, -0.01 * i, 0.05 * i - 1.0)
        rows.append((format_image_name(t, pose), labels[(i * len(labels)) // n]))
    return rows


def small_config(dbn: DBNConfig) -> TrainConfig:
    """The training protocol with a small DBN and few fine-tuning epochs: quick, but every
    step of ``train`` (pretraining, head, fine-tuning, selection, calibration, refit)."""
    return TrainConfig(dbn=dbn, fine_tune=FineTuneConfig(max_epochs=5, patience=2))


def corrupt_entropy(jpeg: bytes) -> bytes:
    """Half the entropy-coded data cut away, every marker intact (SOI ... SOS ... EOI):
    OpenCV decodes it, with only libjpeg's 'premature end of data segment' on stderr."""
    sos = jpeg.index(b"\xff\xda")
    body = sos + 2 + int.from_bytes(jpeg[sos + 2 : sos + 4], "big")
    return jpeg[: body + (len(jpeg) - body) // 2] + b"\xff\xd9"


def fake_renderer(plan, keep_free, condition, run_seed):  # a grey 8x8 JPEG for every frame
    ok, buf = cv2.imencode(".jpeg", np.full((8, 8, 3), 128, np.uint8))
    assert ok
    return lambda pose, yaw_rate: bytes(buf.tobytes())


def noisy_renderer(plan, keep_free, condition, run_seed):  # about 60 KB a frame
    rng = np.random.default_rng(0)

    def render(pose, yaw_rate):
        ok, buf = cv2.imencode(".jpeg", rng.integers(0, 256, (240, 320, 3), dtype=np.uint8))
        assert ok
        return bytes(buf.tobytes())

    return render


def small_model(path: Path) -> Path:
    """A tiny real place model (a 6-unit DBN on noise, rooms CR and KT), saved at ``path``."""
    rng = np.random.default_rng(0)
    pixels = rng.uniform(0, 255, (40, 768)).astype(np.float32)
    model, _ = fit_place_model(
        pixels, tuple(["CR", "KT"] * 20), DBNConfig(layers=(6,), epochs=(1,))
    )
    save_model(model, path)
    return path


_T = TypeVar("_T")


def _same(value: _T) -> _T:
    return value


def rewrite_log(
    src: Path,
    dst: Path,
    *,
    topic: Callable[[str], str] = _same,
    sequence: Callable[[int], int] = _same,
    metadata: Callable[[str, dict[str, str]], dict[str, str]] = lambda name, doc: doc,
    keep: Callable[[str], bool] = lambda topic: True,
) -> Path:
    """A copy of the MCAP log ``src`` at ``dst``, every message as it was, through the mcap
    library's reader and writer, but for each channel's ``topic``, each message's
    ``sequence`` number and each metadata record (``metadata(name, doc)``) mapped, and only
    the messages of the topics ``keep`` takes."""
    with src.open("rb") as f, dst.open("wb") as g:
        reader = make_reader(f)
        writer = Writer(g, compression=CompressionType.ZSTD, enable_data_crcs=True)
        writer.start(profile="", library="test")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if not keep(channel.topic):
                continue
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    topic(channel.topic),
                    channel.message_encoding,
                    schemas[schema.id] if schema is not None else 0,
                )
            writer.add_message(
                channels[channel.id],
                message.log_time,
                message.data,
                message.publish_time,
                sequence(message.sequence),
            )
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, metadata(record.name, dict(record.metadata)))
        writer.finish()
    return dst
