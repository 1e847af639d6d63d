"""Pack COLD folders into MCAP and read them back: every byte, pose, label and time."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from builders import synthetic_rows, write_sequence

from streamplace.cold import Pose, open_sequence
from streamplace.errors import DatasetError, UsageError
from streamplace.logs import (
    IMAGE_TOPIC,
    LABEL_TOPIC,
    ODOM_TOPIC,
    POSE_TOPIC,
    iter_frames,
    read_metadata,
)
from streamplace.logs.pack import SequenceClip, pack


def test_round_trip_is_exact(small_sequence: Path, tmp_path: Path) -> None:
    log = tmp_path / "out.mcap"
    report = pack([small_sequence], log, progress=False)
    assert report.frames == 12
    source = list(open_sequence(small_sequence).frames())
    back = list(iter_frames(log))
    assert len(back) == len(source)
    for src, got in zip(source, back, strict=True):
        assert got.jpeg == src.image_path.read_bytes()
        assert got.log_time_ns == src.stamp_ns
        assert got.label == src.label
        assert got.image_name == src.image_name
        assert got.sequence == "freiburg/seq1_cloudy1"
        assert got.pose.x == src.pose.x
        assert got.pose.y == src.pose.y
        assert got.pose.yaw == pytest.approx(src.pose.yaw, abs=1e-12)
    # Odometry: the latest reading at or before each frame.
    odom = list(open_sequence(small_sequence).odometry())
    for got in back:
        before = [o for o in odom if o.stamp_ns <= got.log_time_ns]
        assert got.odom == (pytest.approx(before[-1].pose, abs=1e-12) if before else None)


def test_round_trip_real_label_file(cold_samples: Path, tmp_path: Path) -> None:
    """A real places.lst (first 300 frames, made-up JPEGs): names, times, poses survive."""
    src_places = cold_samples / "saarbruecken/seq1_cloudy1/localization/places.lst"
    rows = [tuple(line.split()) for line in src_places.read_text().splitlines()[:300]]
    seq_dir = write_sequence(tmp_path / "saarbruecken" / "seq1_cloudy1", rows)  # type: ignore[arg-type]
    log = tmp_path / "real.mcap"
    pack([seq_dir], log, progress=False)
    frames = list(iter_frames(log))
    assert [f.image_name for f in frames] == [r[0] for r in rows]
    assert [f.label.text for f in frames if f.label] == [r[1] for r in rows]
    src = list(open_sequence(seq_dir).frames())
    assert [f.log_time_ns for f in frames] == [s.stamp_ns for s in src]


def test_metadata_and_topics(small_sequence: Path, tmp_path: Path) -> None:
    log = tmp_path / "out.mcap"
    pack([small_sequence], log, progress=False)
    meta = dict(read_metadata(log))
    assert meta["streamplace.log"]["dataset"] == "COLD"
    assert json.loads(meta["streamplace.log"]["label_set"]) == ["CR-A", "PA-A"]
    seq = meta["streamplace.sequence"]
    assert (seq["lab"], seq["sequence"], seq["condition"], seq["part"], seq["frames"]) == (
        "freiburg",
        "seq1_cloudy1",
        "cloudy",
        "A",
        "12",
    )
    from streamplace.logs.info import summarize

    topics = {t.topic: (t.schema, t.messages) for t in summarize(log).topics}
    assert topics[IMAGE_TOPIC] == ("foxglove.CompressedImage", 12)
    assert topics[POSE_TOPIC] == ("foxglove.PoseInFrame", 12)
    assert topics[LABEL_TOPIC] == ("streamplace.PlaceLabel", 12)
    # Odometry readings inside the frames' time span only.
    # Readings every 0.1 s from the first frame's time, up to the last frame's (61.2 s): all 40.
    assert topics[ODOM_TOPIC] == ("foxglove.PoseInFrame", 40)


def test_several_sequences_one_log(tmp_path: Path) -> None:
    a = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(5))
    b = write_sequence(
        tmp_path / "freiburg" / "seq2_night1",
        synthetic_rows(7, t0_ns=1_152_999_000_000_000_000, labels=("CR-A", "TL-A")),
    )
    log = tmp_path / "two.mcap"
    report = pack([a, b], log, progress=False)
    assert (report.frames, report.sequences) == (12, 2)
    frames = list(iter_frames(log))
    assert [f.sequence for f in frames] == ["freiburg/seq1_cloudy1"] * 5 + [
        "freiburg/seq2_night1"
    ] * 7
    assert [f.index for f in frames] == list(range(12))
    meta = read_metadata(log)
    assert [m["sequence"] for name, m in meta if name == "streamplace.sequence"] == [
        "seq1_cloudy1",
        "seq2_night1",
    ]


def test_overlapping_sequences_refused(tmp_path: Path) -> None:
    a = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(5))
    b = write_sequence(tmp_path / "freiburg" / "seq1_night1", synthetic_rows(5))
    log = tmp_path / "two.mcap"
    with pytest.raises(UsageError, match="starts before freiburg/seq1_cloudy1 ends"):
        pack([a, b], log, progress=False)
    assert not log.exists()
    assert list(tmp_path.glob(".two.mcap*")) == []  # no temporary left behind


def test_clip_options(small_sequence: Path, tmp_path: Path) -> None:
    log = tmp_path / "clip.mcap"
    # Frames 0..5 are 0.204 s apart, then a 60 s gap.
    pack([small_sequence], log, clip=SequenceClip(start=0.3, end=61.3), progress=False)
    frames = list(iter_frames(log))
    assert [f.image_name for f in frames] == [
        f.image_name for f in list(open_sequence(small_sequence).frames())[2:7]
    ]
    log2 = tmp_path / "max.mcap"
    pack([small_sequence], log2, clip=SequenceClip(max_frames=3), progress=False)
    assert len(list(iter_frames(log2))) == 3
    with pytest.raises(UsageError, match="end 1.0 is not after start 2.0"):
        SequenceClip(start=2.0, end=1.0)


def test_skip_missing_counts(small_sequence: Path, tmp_path: Path) -> None:
    names = sorted((small_sequence / "std_cam").iterdir())
    names[3].unlink()
    names[5].unlink()
    log = tmp_path / "skip.mcap"
    with pytest.raises(DatasetError, match=r"image listed in places\.lst is missing"):
        pack([small_sequence], log, progress=False)
    assert not log.exists()
    report = pack([small_sequence], log, skip_missing=True, progress=False)
    assert (report.frames, report.skipped_missing) == (10, 2)


def test_existing_output_kept_on_failure(small_sequence: Path, tmp_path: Path) -> None:
    log = tmp_path / "out.mcap"
    log.write_bytes(b"precious")
    with pytest.raises(UsageError, match="output exists; pass force"):
        pack([small_sequence], log, progress=False)
    bad = sorted((small_sequence / "std_cam").iterdir())[4]
    bad.write_bytes(bad.read_bytes()[:200])
    with pytest.raises(DatasetError, match="truncated JPEG"):
        pack([small_sequence], log, force=True, progress=False)
    assert log.read_bytes() == b"precious"  # nothing written before the failure is lost


def test_interrupted_pack_leaves_no_complete_file(
    small_sequence: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import streamplace.logs.pack as pack_module

    calls = {"n": 0}
    real = pack_module.check_jpeg

    def interrupt(data: bytes, source: Path) -> None:
        calls["n"] += 1
        if calls["n"] == 6:
            raise KeyboardInterrupt
        real(data, source)

    monkeypatch.setattr(pack_module, "check_jpeg", interrupt)
    log = tmp_path / "out.mcap"
    with pytest.raises(KeyboardInterrupt):
        pack([small_sequence], log, progress=False)
    assert not log.exists()
    assert list(tmp_path.iterdir()) == [tmp_path / "freiburg"]


def test_pose_quaternion_round_trip() -> None:
    from streamplace.logs import decode_pose, encode_pose

    for yaw in (-3.14159, -1.0, 0.0, 0.5, 3.1):
        got = decode_pose(encode_pose(5, Pose(1.5, -2.0, yaw), "map"))
        assert got.yaw == pytest.approx(yaw, abs=1e-12)


def test_frames_without_labels_stream(small_sequence: Path, tmp_path: Path) -> None:
    """A log without /place/label still replays, frame by frame, without buffering the log."""
    from streamplace.logs import decode_frames, iter_raw

    log = tmp_path / "out.mcap"
    pack([small_sequence], log, progress=False)
    consumed: list[int] = []

    def unlabelled():
        for msg in iter_raw(log):
            if msg.topic != LABEL_TOPIC:
                consumed.append(msg.sequence)
                yield msg

    frames = decode_frames(log, unlabelled())
    first = next(frames)
    assert first.label is None
    assert first.jpeg == sorted((small_sequence / "std_cam").iterdir())[0].read_bytes()
    # Only the next frame's first message was read to know that frame 0 was complete.
    assert max(consumed) == 1
    rest = list(frames)
    assert [f.index for f in rest] == list(range(1, 12))
    assert all(f.label is None for f in rest)


def test_output_has_the_usual_permissions(small_sequence: Path, tmp_path: Path) -> None:
    import os

    log = tmp_path / "perm.mcap"
    pack([small_sequence], log, progress=False)
    mask = os.umask(0)
    os.umask(mask)
    assert log.stat().st_mode & 0o777 == 0o666 & ~mask


def test_odometry_stays_with_its_sequence(small_sequence: Path, tmp_path: Path) -> None:
    b = write_sequence(
        tmp_path / "freiburg" / "seq2_night1",
        synthetic_rows(4, t0_ns=1_152_999_000_000_000_000),
    )  # no odom.tdf
    log = tmp_path / "two.mcap"
    pack([small_sequence, b], log, progress=False)
    frames = list(iter_frames(log))
    assert all(f.odom is not None for f in frames[:12])
    assert all(f.odom is None and f.odom_time_ns is None for f in frames[12:])
    assert all(f.odom_time_ns <= f.log_time_ns for f in frames[:12] if f.odom_time_ns)
