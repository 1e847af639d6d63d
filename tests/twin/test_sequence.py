"""Writing rendered sequences in the COLD layout (streamplace.twin.sequence)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from streamplace.cold import TWIN_MARKER, ColdFrame, PlaceLabel, Pose, open_sequence
from streamplace.errors import UsageError
from streamplace.twin.plans.procedural import procedural_plan
from streamplace.twin.routes.odometry import drifting_odometry
from streamplace.twin.routes.tour import cold_route, plan_tour
from streamplace.twin.sequence import (
    TwinFrame,
    frames_from_cold,
    frames_from_tour,
    subset,
    write_sequence,
    yaw_rates,
)


def fake_jpeg(pose: Pose, yaw_rate: float) -> bytes:
    """A tiny JPEG whose colour encodes the pose (a stand-in for the renderer)."""
    value = int(abs(pose.x * 37 + pose.y * 11 + yaw_rate * 5)) % 256
    ok, buf = cv2.imencode(".jpeg", np.full((8, 8, 3), value, np.uint8))
    assert ok
    return bytes(buf.tobytes())


@pytest.fixture(scope="module")
def tour_frames() -> list[TwinFrame]:
    plan = procedural_plan(1)
    tour = plan_tour(plan, cold_route(plan, 1), [1, 1])
    return frames_from_tour(tour, drifting_odometry(tour.poses, 1))


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_written_sequence_reads_back_with_the_cold_reader(tmp_path, tour_frames) -> None:
    frames = tour_frames[:40]
    folder = write_sequence(tmp_path, "twin1", "seq1_cloudy1", frames, fake_jpeg, meta={"x": 1})
    assert folder == tmp_path / "twin1" / "seq1_cloudy1"
    seq = open_sequence(folder)
    assert (seq.info.lab, seq.info.number, seq.info.condition) == ("twin1", 1, "cloudy")
    back = list(seq.frames())
    assert [f.image_name for f in back] == [f.name for f in frames]
    assert [f.label.text for f in back] == [f.label for f in frames]
    assert [f.stamp_ns for f in back] == [f.stamp_ns for f in frames]
    for got, want in zip(back, frames, strict=True):
        assert got.pose == pytest.approx(want.pose, abs=1e-6)
        assert got.read_jpeg() == fake_jpeg(want.pose, want.yaw_rate)
    odom = list(seq.odometry())
    assert [o.stamp_ns for o in odom] == [f.stamp_ns for f in frames]
    assert np.allclose([list(o.pose) for o in odom], [list(f.odom) for f in frames], atol=1e-6)
    doc = json.loads((folder / TWIN_MARKER).read_text())
    assert doc["frames"] == 40 and doc["x"] == 1 and doc["lab"] == "twin1"
    assert sorted(p.name for p in (folder / "std_cam").iterdir()) == sorted(f.name for f in frames)
    assert leftovers(tmp_path / "twin1") == []
    # places.lst is plain COLD text: LF, one space, no header
    text = (folder / "localization" / "places.lst").read_bytes()
    assert text.count(b"\n") == 40 and b"\r" not in text
    assert text.splitlines()[0] == f"{frames[0].name} {frames[0].label}".encode()


def test_existing_sequence_needs_force(tmp_path, tour_frames) -> None:
    write_sequence(tmp_path, "twin1", "seq1_cloudy1", tour_frames[:5], fake_jpeg)
    with pytest.raises(UsageError, match="exists"):
        write_sequence(tmp_path, "twin1", "seq1_cloudy1", tour_frames[5:8], fake_jpeg)
    folder = write_sequence(
        tmp_path, "twin1", "seq1_cloudy1", tour_frames[5:8], fake_jpeg, force=True
    )
    assert [f.image_name for f in open_sequence(folder).frames()] == [
        f.name for f in tour_frames[5:8]
    ]
    assert len(list((folder / "std_cam").iterdir())) == 3  # the old images are gone
    assert leftovers(tmp_path / "twin1") == []


def test_interrupted_render_leaves_nothing_complete(tmp_path, tour_frames) -> None:
    calls = []

    def failing(pose: Pose, rate: float) -> bytes:
        calls.append(pose)
        if len(calls) == 4:
            raise KeyboardInterrupt
        return fake_jpeg(pose, rate)

    with pytest.raises(KeyboardInterrupt):
        write_sequence(tmp_path, "twin1", "seq1_cloudy1", tour_frames[:10], failing)
    assert not (tmp_path / "twin1" / "seq1_cloudy1").exists()
    assert leftovers(tmp_path / "twin1") == []
    # an interrupted --force render keeps the old sequence
    old = write_sequence(tmp_path, "twin1", "seq1_cloudy1", tour_frames[:3], fake_jpeg)
    calls.clear()
    with pytest.raises(KeyboardInterrupt):
        write_sequence(tmp_path, "twin1", "seq1_cloudy1", tour_frames[:10], failing, force=True)
    assert len(list(open_sequence(old).frames())) == 3
    assert leftovers(tmp_path / "twin1") == []


def test_bad_names_and_frames_are_refused(tmp_path, tour_frames) -> None:
    with pytest.raises(UsageError, match="seq<N>"):
        write_sequence(tmp_path, "lab", "sequence1", tour_frames[:2], fake_jpeg)
    with pytest.raises(UsageError, match="lab name"):
        write_sequence(tmp_path, "../x", "seq1_cloudy1", tour_frames[:2], fake_jpeg)
    with pytest.raises(ValueError, match="twice"):
        write_sequence(tmp_path, "lab", "seq1_cloudy1", [tour_frames[0]] * 2, fake_jpeg)
    with pytest.raises(ValueError, match="backwards"):
        write_sequence(tmp_path, "lab", "seq1_cloudy1", tour_frames[1::-1], fake_jpeg)
    assert not (tmp_path / "lab" / "seq1_cloudy1").exists()
    assert leftovers(tmp_path / "lab") == []


def test_real_frames_keep_their_names_exactly() -> None:
    names = [
        "t1150000123.456789_x22_y-3.5_a0.jpeg",
        "t1150000123.660802_x22.1_y-3.5_a0.1.jpeg",
        "t1150000123.864815_x22.2_y-3.50000_a0.2.jpeg",
    ]
    from streamplace.cold import parse_image_name

    frames = []
    for k, name in enumerate(names):
        image = parse_image_name(name)
        frames.append(
            ColdFrame(k, image.stamp_ns, image.pose, PlaceLabel.parse("CR-A"), Path(name))
        )
    twin = frames_from_cold(frames, np.zeros((3, 3)))
    assert [f.name for f in twin] == names
    assert twin[1].yaw_rate == pytest.approx(0.1 / 0.2040, rel=0.01)
    with pytest.raises(ValueError, match="one pose per frame"):
        frames_from_cold(frames, np.zeros((2, 3)))


def test_yaw_rates_ignore_pauses_and_wrap() -> None:
    stamps = np.array([0, 200, 400, 600, 60_600, 60_800], dtype=np.int64) * 1_000_000
    yaws = np.array([3.0, 3.1, 3.2 - 2 * np.pi, 3.3 - 2 * np.pi, 0.0, 0.1])
    rates = yaw_rates(stamps, yaws)
    assert rates[:4] == pytest.approx([0.5] * 4)
    assert rates[4:] == pytest.approx([0.5, 0.5])  # the 60 s pause counts for nothing


def test_subset_selects_clips(tour_frames) -> None:
    n = len(tour_frames)
    assert subset(tour_frames) == list(tour_frames)
    assert subset(tour_frames, start=10, end=20) == list(tour_frames[10:20])
    assert subset(tour_frames, every=100) == list(tour_frames[::100])
    assert subset(tour_frames, start=5, every=3, max_frames=4) == list(tour_frames[5:17:3])
    with pytest.raises(UsageError, match="selects none"):
        subset(tour_frames, start=n)
    with pytest.raises(UsageError, match="every must be at least 1"):
        subset(tour_frames, every=0)
    with pytest.raises(UsageError, match="max_frames must be at least 1"):
        subset(tour_frames, max_frames=0)


def test_a_clip_counts_frames_from_the_start_only(tour_frames) -> None:
    assert subset(tour_frames, start=2, end=5) == list(tour_frames[2:5])
    with pytest.raises(UsageError, match="start must be a frame index >= 0"):
        subset(tour_frames, start=-3)
    with pytest.raises(UsageError, match="end must be a frame index >= 0"):
        subset(tour_frames, end=-1)
