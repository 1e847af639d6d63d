"""``export`` (streamplace.bags.export): a COLD sequence folder as a robot's ROS recording
with its ROOMS.csv. Each format reads back as a robot recording (topics, counts, the JPEG
bytes, stamps, poses, odometry); ``pack BAG --labels ROOMS.csv`` gives the frames ``pack
SEQ_DIR`` gives; refusals are one line, each with a control that succeeds; no output is
left by an error or Ctrl-C, and ``--force`` replaces only a previous export."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from bagmaker import write_bag
from builders import synthetic_rows, write_sequence
from click.testing import CliRunner, Result

import streamplace.bags.export as export_module
from streamplace.bags.export import export_sequence
from streamplace.bags.export_checks import (
    CALLERID,
    FORMATS,
    is_exported_rosbag1,
    is_exported_rosbag2,
    rooms_path,
)
from streamplace.bags.export_messages import IMAGE_TOPIC, ODOM_TOPIC, POSE_TOPIC
from streamplace.bags.messages import CompressedPicture, PoseReading
from streamplace.bags.recording_checks import open_recording
from streamplace.bags.rooms import read_rooms, room_at
from streamplace.cli import main
from streamplace.cli.twin import run_render
from streamplace.cold import ColdFrame, Pose, open_sequence
from streamplace.errors import UsageError
from streamplace.logs import LogFrame, iter_frames
from streamplace.twin import RenderRequest

#: Where each format's recording goes in a test (a rosbag2 folder, or a .bag file).
NAMES = {"rosbag2": "drive", "rosbag2-sqlite3": "drive-db3", "rosbag1": "drive.bag"}
TYPES = {
    IMAGE_TOPIC: "sensor_msgs/msg/CompressedImage",
    ODOM_TOPIC: "nav_msgs/msg/Odometry",
    POSE_TOPIC: "geometry_msgs/msg/PoseWithCovarianceStamped",
}


def cli(*args: object) -> Result:
    return CliRunner().invoke(main, [str(a) for a in args])


def one_line(result: Result, *fragments: str) -> str:
    assert result.exit_code != 0, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("streamplace: "), result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def angle(a: float, b: float) -> float:
    return abs(math.remainder(a - b, math.tau))


def same_pose(a: Pose | None, b: Pose | None) -> bool:
    """Equal poses: x and y exactly, the yaw to rounding (a quaternion on the way)."""
    if a is None or b is None:
        return a is b
    return a.x == b.x and a.y == b.y and angle(a.yaw, b.yaw) < 1e-12


def listing(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` with its bytes (hidden temporaries included)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny twin drive: every 25th frame of twin3's seq1_cloudy1 (40 frames, 7 rooms),
    rendered by the real renderer (about 10 ms a frame)."""
    root = tmp_path_factory.mktemp("twin")
    request = RenderRequest(root, procedural=3, condition="cloudy", every=25, progress=False)
    assert run_render(request) == 0
    return root / "twin3" / "seq1_cloudy1"


@pytest.fixture(scope="module")
def cold_log(drive: Path, tmp_path_factory: pytest.TempPathFactory) -> list[LogFrame]:
    """The frames of ``pack SEQ_DIR``: what a recording of the drive must pack into."""
    out = tmp_path_factory.mktemp("cold") / "cold.mcap"
    result = cli("pack", drive, "-o", out)
    assert result.exit_code == 0, result.stderr
    return list(iter_frames(out))


@pytest.fixture(scope="module")
def frames(drive: Path) -> list[ColdFrame]:
    return list(open_sequence(drive).frames())


def test_the_command_knows_every_format_and_names_its_output_dash_o() -> None:
    assert FORMATS == ("rosbag2", "rosbag2-sqlite3", "rosbag1")
    shown = CliRunner().invoke(main, ["export", "--help"], terminal_width=200).output
    assert "-o, --output" in shown and "rosbag2|rosbag2-sqlite3|rosbag1" in shown


@pytest.mark.parametrize("fmt", FORMATS)
def test_each_format_reads_back_as_a_robot_recording(
    tmp_path: Path, drive: Path, frames: list[ColdFrame], fmt: str
) -> None:
    out = tmp_path / NAMES[fmt]
    report = export_sequence(drive, out, fmt)  # type: ignore[arg-type]
    times = [f.stamp_ns for f in frames]
    odometry = list(open_sequence(drive).odometry())
    assert (report.frames, report.odometry, report.intervals) == (40, 40, 7)
    assert (report.start_ns, report.end_ns) == (times[0], times[-1])
    with open_recording([out]) as recording:
        topics = {t.name: (t.msgtype, t.messages) for t in recording.topics}
        assert topics == {topic: (msgtype, 40) for topic, msgtype in TYPES.items()}
        assert recording.start_ns == times[0]
        messages = list(recording.messages(list(TYPES)))
    images = [m for m in messages if m.topic == IMAGE_TOPIC]
    poses = [m for m in messages if m.topic == POSE_TOPIC]
    odoms = [m for m in messages if m.topic == ODOM_TOPIC]
    # the JPEG bytes unchanged, header stamps and log times the frame times
    assert [m.value for m in images] == [
        CompressedPicture(f.stamp_ns, f.image_path.read_bytes(), "jpeg") for f in frames
    ]
    assert [m.log_time_ns for m in images] == [m.log_time_ns for m in poses] == times
    for message, frame in zip(poses, frames, strict=True):
        assert isinstance(message.value, PoseReading)
        assert (message.value.stamp_ns, message.value.frame_id) == (frame.stamp_ns, "map")
        assert same_pose(Pose(message.value.x, message.value.y, message.value.yaw), frame.pose)
    assert [m.log_time_ns for m in odoms] == [o.stamp_ns for o in odometry]
    for message, sample in zip(odoms, odometry, strict=True):
        assert isinstance(message.value, PoseReading)
        assert (message.value.stamp_ns, message.value.frame_id) == (sample.stamp_ns, "odom")
        assert same_pose(Pose(message.value.x, message.value.y, message.value.yaw), sample.pose)
    # at one time: odometry, then the pose, then the image (what pack joins to the frame)
    order = [m.topic for m in messages if m.log_time_ns == times[5]]
    assert order == [ODOM_TOPIC, POSE_TOPIC, IMAGE_TOPIC]
    # the labels, by interval, from the first message
    assert report.rooms == rooms_path(out, fmt)
    assert report.rooms == (out / "ROOMS.csv" if fmt != "rosbag1" else tmp_path / "drive.rooms.csv")
    rooms = read_rooms(report.rooms)
    assert len(rooms) == 7 and rooms[0].start_s == 0.0
    assert [room_at(rooms, (t - times[0]) / 1e9) for t in times] == [f.label.text for f in frames]
    # the mark --force looks for
    assert (is_exported_rosbag2 if fmt != "rosbag1" else is_exported_rosbag1)(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [out.name] + (["drive.rooms.csv"] if fmt == "rosbag1" else [])
    )


def test_a_ros1_bag_counts_header_seq_per_topic_and_names_its_caller(
    tmp_path: Path, drive: Path
) -> None:
    from rosbags.highlevel import AnyReader

    out = tmp_path / "drive.bag"
    export_sequence(drive, out, "rosbag1")
    with AnyReader([out]) as reader:
        assert {c.ext.callerid for c in reader.connections} == {CALLERID}  # type: ignore[union-attr]
        images = [c for c in reader.connections if c.topic == IMAGE_TOPIC]
        seqs = [
            reader.deserialize(raw, c.msgtype).header.seq
            for c, _, raw in reader.messages(connections=images)
        ]
    assert seqs == list(range(40))


@pytest.mark.parametrize("fmt", FORMATS)
def test_pack_of_the_recording_with_its_rooms_gives_the_frames_of_pack_of_the_folder(
    tmp_path: Path, drive: Path, cold_log: list[LogFrame], fmt: str
) -> None:
    out = tmp_path / NAMES[fmt]
    result = cli("export", drive, "-o", out, "--format", fmt)
    assert result.exit_code == 0, result.stderr
    rooms = rooms_path(out, fmt)
    assert result.stdout == (
        f"exported 40 frames and 40 odometry readings of {drive} into {out} ({fmt}, "
        f"{export_module._size(out) / 1e6:.1f} MB); labels: {rooms} (7 intervals)\n"
    )
    assert (
        cli("info", out)
        .stdout.splitlines()[-1]
        .startswith(f"would read: images {IMAGE_TOPIC}; pose {POSE_TOPIC}; odometry {ODOM_TOPIC};")
    )
    log = tmp_path / "bag.mcap"
    result = cli(
        "pack", out, "--labels", rooms, "--lab", "twin3", "--sequence", "seq1_cloudy1", "-o", log
    )
    assert result.exit_code == 0, result.stderr
    assert "(40 labelled;" in result.stdout
    packed = list(iter_frames(log))
    assert len(packed) == len(cold_log) == 40
    for a, b in zip(packed, cold_log, strict=True):
        assert (a.index, a.log_time_ns, a.label, a.sequence) == (
            b.index,
            b.log_time_ns,
            b.label,
            b.sequence,
        )
        assert a.jpeg == b.jpeg
        assert same_pose(a.pose, b.pose)
    # odometry: the frames' readings, at their times
    assert all(same_pose(a.odom, b.odom) for a, b in zip(packed, cold_log, strict=True))
    assert [a.odom_time_ns for a in packed] == [b.odom_time_ns for b in cold_log]


def test_the_first_frame_keeps_the_odometry_reading_at_its_own_time(
    tmp_path: Path, drive: Path, cold_log: list[LogFrame]
) -> None:
    out = tmp_path / "drive.bag"
    export_sequence(drive, out, "rosbag1")
    log = tmp_path / "bag.mcap"
    assert cli("pack", out, "--labels", rooms_path(out, "rosbag1"), "-o", log).exit_code == 0
    first = next(iter_frames(log))
    assert same_pose(first.odom, cold_log[0].odom)


@pytest.fixture
def early_odometry(tmp_path: Path) -> Path:
    """A COLD sequence whose odometry starts 2.5 s before its first frame (and ends after
    its last), with a 60 s gap between its two rooms."""
    rows = synthetic_rows(12)
    t0 = 1_150_000_123_456_789_000
    odom = [(t0 - 2_500_000_000 + k * 102_006_500, Pose(0.01 * k, 0.0, 0.0)) for k in range(30)]
    odom += [(t0 + 62_000_000_000 + k * 500_000_000, Pose(1.0, 0.5, 0.1 * k)) for k in range(8)]
    return write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", rows, odom=odom)


@pytest.mark.parametrize("fmt", FORMATS)
def test_rooms_count_from_the_first_message_when_odometry_starts_before_the_first_frame(
    tmp_path: Path, early_odometry: Path, fmt: str
) -> None:
    out = tmp_path / NAMES[fmt]
    report = export_sequence(early_odometry, out, fmt)  # type: ignore[arg-type]
    seq = open_sequence(early_odometry)
    first_odom = next(seq.odometry()).stamp_ns
    frames = list(seq.frames())
    assert report.start_ns == first_odom == frames[0].stamp_ns - 2_500_000_000
    with open_recording([out]) as recording:
        assert recording.start_ns == first_odom
    rooms = read_rooms(report.rooms)
    assert rooms[0].start_s == 2.5
    assert [r.room for r in rooms] == ["CR-A", "PA-A"]
    log, cold = tmp_path / "bag.mcap", tmp_path / "cold.mcap"
    assert cli("pack", early_odometry, "-o", cold).exit_code == 0
    result = cli("pack", out, "--labels", report.rooms, "-o", log)
    assert result.exit_code == 0, result.stderr
    packed, expected = list(iter_frames(log)), list(iter_frames(cold))
    assert [(f.log_time_ns, f.label, f.jpeg) for f in packed] == [
        (f.log_time_ns, f.label, f.jpeg) for f in expected
    ]
    assert all(same_pose(a.pose, b.pose) for a, b in zip(packed, expected, strict=True))
    assert all(same_pose(a.odom, b.odom) for a, b in zip(packed, expected, strict=True))


def test_a_sequence_without_odometry_has_no_odom_topic_and_still_packs(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq2_night1", synthetic_rows(6))
    out = tmp_path / "drive"
    report = export_sequence(seq, out, "rosbag2")
    assert report.odometry == 0
    with open_recording([out]) as recording:
        assert {t.name for t in recording.topics} == {IMAGE_TOPIC, POSE_TOPIC}
    result = cli("pack", out, "--labels", report.rooms, "-o", tmp_path / "log.mcap")
    assert result.exit_code == 0, result.stderr
    assert "(6 labelled;" in result.stdout and "odometry" not in result.stdout


def test_a_lone_frame_gets_one_frame_interval(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_sunny1", synthetic_rows(1))
    report = export_sequence(seq, tmp_path / "one.bag", "rosbag1")
    assert [tuple(r) for r in read_rooms(report.rooms)] == [(0.0, 0.204, "CR-A")]


# --- refusals: one line, a non-zero exit, nothing changed; each with its control --------


@pytest.fixture
def area(tmp_path: Path, drive: Path) -> Path:
    """An empty folder to export into (``drive`` is elsewhere)."""
    folder = tmp_path / "area"
    folder.mkdir()
    return folder


def refused_then_allowed(
    area: Path, bad: list[object], good: list[object], *fragments: str
) -> None:
    """``bad`` is refused in one line and changes nothing in ``area``; ``good``, which
    differs only in what is refused, succeeds."""
    before = listing(area)
    one_line(cli(*bad), *fragments)
    assert listing(area) == before
    result = cli(*good)
    assert result.exit_code == 0, result.stderr


@pytest.mark.parametrize("fmt", FORMATS)
def test_an_existing_output_is_refused_without_force(area: Path, drive: Path, fmt: str) -> None:
    out = area / NAMES[fmt]
    assert cli("export", drive, "-o", out, "--format", fmt).exit_code == 0
    refused_then_allowed(
        area,
        ["export", drive, "-o", out, "--format", fmt],
        ["export", drive, "-o", out, "--format", fmt, "--force"],
        f"{out}: output exists; pass --force to replace it",
    )


def test_the_rooms_file_beside_a_bag_is_an_output_too(area: Path, drive: Path) -> None:
    (area / "drive.rooms.csv").write_text("start_s,end_s,room\n0.0,1.0,KT-A\n")
    refused_then_allowed(
        area,
        ["export", drive, "-o", area / "drive.bag", "--format", "rosbag1"],
        ["export", drive, "-o", area / "drive.bag", "--format", "rosbag1", "--force"],
        f"{area / 'drive.rooms.csv'}: output exists; pass --force to replace it",
    )
    assert read_rooms(area / "drive.rooms.csv")[0].room == "CR-A"


def test_force_never_replaces_a_robots_own_recording(area: Path, drive: Path) -> None:
    """A rosbag2 folder of another tool (bagmaker's, as a robot writes it) and a ROS 1 bag
    of another tool are no previous export: --force leaves them as they are."""
    theirs = write_bag(area / "robot", "mcap")
    theirs1 = write_bag(area / "robot.bag", "rosbag1")
    assert not is_exported_rosbag2(theirs) and not is_exported_rosbag1(theirs1)
    refused_then_allowed(
        area,
        ["export", drive, "-o", theirs, "--force"],
        ["export", drive, "-o", area / "ours", "--force"],
        f"{theirs}: not a rosbag2 folder streamplace exported; --force replaces only such",
    )
    refused_then_allowed(
        area,
        ["export", drive, "-o", theirs1, "--format", "rosbag1", "--force"],
        ["export", drive, "-o", area / "ours.bag", "--format", "rosbag1", "--force"],
        f"{theirs1}: not a ROS 1 bag streamplace exported",
    )


@pytest.mark.parametrize(
    ("name", "fmt", "make", "fragment"),
    [
        ("folder", "rosbag2", "folder", "not a rosbag2 folder streamplace exported"),
        ("file", "rosbag2", "file", "not a rosbag2 folder streamplace exported"),
        ("notes.bag", "rosbag1", "file", "not a ROS 1 bag streamplace exported"),
        ("dir.bag", "rosbag1", "folder", "not a ROS 1 bag streamplace exported"),
    ],
)
def test_force_never_replaces_a_file_or_folder_of_another_kind(
    area: Path, drive: Path, name: str, fmt: str, make: str, fragment: str
) -> None:
    target = area / name
    if make == "folder":
        target.mkdir()
        (target / "notes.txt").write_text("mine\n")
    else:
        target.write_text("mine\n")
    refused_then_allowed(
        area,
        ["export", drive, "-o", target, "--format", fmt, "--force"],
        ["export", drive, "-o", area / ("new.bag" if fmt == "rosbag1" else "new"), "--format", fmt],
        f"{target}: {fragment}",
    )


def test_force_replaces_a_rooms_file_only(area: Path, drive: Path) -> None:
    (area / "drive.rooms.csv").write_text("my notes\n")
    args = ["export", drive, "-o", area / "drive.bag", "--format", "rosbag1", "--force"]
    before = listing(area)
    one_line(cli(*args), f"{area / 'drive.rooms.csv'}: not a rooms file; --force replaces only")
    assert listing(area) == before
    (area / "drive.rooms.csv").write_text("start_s,end_s,room\n0.0,1.0,KT-A\n")
    assert cli(*args).exit_code == 0


def test_the_storage_of_a_rosbag2_export_may_change_under_force(area: Path, drive: Path) -> None:
    out = area / "drive"
    assert cli("export", drive, "-o", out).exit_code == 0
    assert cli("export", drive, "-o", out, "--format", "rosbag2-sqlite3", "--force").exit_code == 0
    assert sorted(p.name for p in out.iterdir()) == ["ROOMS.csv", "drive.db3", "metadata.yaml"]
    assert sorted(p.name for p in area.iterdir()) == ["drive"]


@pytest.mark.parametrize(
    ("bad", "good", "fragment"),
    [
        ("drive.mcap", "drive", "a rosbag2 recording is a folder; give a folder name"),
        ("drive.bag", "drive", "not one ending in .bag (or --format rosbag1)"),
    ],
)
def test_a_rosbag2_output_is_a_folder_name(
    area: Path, drive: Path, bad: str, good: str, fragment: str
) -> None:
    refused_then_allowed(
        area, ["export", drive, "-o", area / bad], ["export", drive, "-o", area / good], fragment
    )


def test_a_ros1_output_ends_in_bag(area: Path, drive: Path) -> None:
    refused_then_allowed(
        area,
        ["export", drive, "-o", area / "drive", "--format", "rosbag1"],
        ["export", drive, "-o", area / "drive.bag", "--format", "rosbag1"],
        f"{area / 'drive'}: a ROS 1 recording is a .bag file; give a name ending in .bag",
    )


def test_an_output_inside_the_input_or_holding_it_is_refused(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(4))
    for target, fragment in [
        (seq / "std_cam" / "x.bag", "the output would be inside the input sequence folder"),
        (seq / "x", "the output would be inside the input sequence folder"),
        (seq, "the output would be inside the input sequence folder"),
        (tmp_path / "freiburg", "holds the input sequence folder"),
    ]:
        fmt = "rosbag1" if target.suffix == ".bag" else "rosbag2"
        before = listing(tmp_path)
        one_line(cli("export", seq, "-o", target, "--format", fmt, "--force"), fragment)
        assert listing(tmp_path) == before
    assert cli("export", seq, "-o", tmp_path / "x").exit_code == 0  # the control


def test_a_link_a_missing_folder_and_a_missing_input_are_refused(area: Path, drive: Path) -> None:
    (area / "elsewhere").mkdir()
    os.symlink(area / "elsewhere", area / "link")
    os.symlink(area / "nowhere.bag", area / "dangling.bag")
    refused_then_allowed(
        area,
        ["export", drive, "-o", area / "link", "--force"],
        ["export", drive, "-o", area / "elsewhere" / "drive", "--force"],
        f"{area / 'link'}: is a symbolic link",
    )
    refused_then_allowed(
        area,
        ["export", drive, "-o", area / "dangling.bag", "--format", "rosbag1", "--force"],
        ["export", drive, "-o", area / "fine.bag", "--format", "rosbag1", "--force"],
        f"{area / 'dangling.bag'}: is a symbolic link",
    )
    refused_then_allowed(
        area,
        ["export", drive, "-o", area / "no" / "drive"],
        ["export", drive, "-o", area / "drive"],
        f"{area / 'no' / 'drive'}: output folder {area / 'no'} does not exist",
    )
    result = cli("export", area / "seq1_cloudy1", "-o", area / "x")
    one_line(result, f"{area / 'seq1_cloudy1'}: no such sequence folder")
    assert result.exit_code == 1 and not (area / "x").exists()


def test_an_unknown_format_is_refused_by_the_library(tmp_path: Path, drive: Path) -> None:
    with pytest.raises(UsageError, match="fmt mcap: give one of rosbag2, "):
        export_sequence(drive, tmp_path / "x", "mcap")  # type: ignore[arg-type]


# --- no partial output ---------------------------------------------------------------


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_bad_frame_leaves_no_output(tmp_path: Path, fmt: str) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(8))
    bad = sorted((seq / "std_cam").iterdir())[5]
    bad.write_bytes(bad.read_bytes()[:200])  # cut short
    area = tmp_path / "area"
    area.mkdir()
    one_line(cli("export", seq, "-o", area / NAMES[fmt], "--format", fmt), str(bad))
    assert list(area.iterdir()) == []


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("force", [False, True])
def test_ctrl_c_leaves_no_output_and_a_previous_one_as_it_was(
    monkeypatch: pytest.MonkeyPatch, area: Path, drive: Path, fmt: str, force: bool
) -> None:
    out = area / NAMES[fmt]
    if force:
        assert cli("export", drive, "-o", out, "--format", fmt).exit_code == 0
    before = listing(area)
    read = ColdFrame.read_jpeg
    calls = []

    def interrupted(self: ColdFrame) -> bytes:
        calls.append(self.index)
        if len(calls) == 20:
            raise KeyboardInterrupt
        return read(self)

    monkeypatch.setattr(ColdFrame, "read_jpeg", interrupted)
    args = ["export", drive, "-o", out, "--format", fmt] + (["--force"] if force else [])
    result = cli(*args)
    assert result.exit_code == 130, result.output
    one_line(result, "interrupted; nothing was written at the target")
    assert listing(area) == before  # no temporary left, the previous output intact


def test_a_failed_rename_puts_a_previous_bag_and_its_rooms_back(
    monkeypatch: pytest.MonkeyPatch, area: Path, drive: Path
) -> None:
    """All or none: the bag is in place, the rooms file's rename fails; the new bag is
    taken away and the previous pair put back."""
    out = area / "drive.bag"
    seq = write_sequence(area.parent / "freiburg" / "seq1_cloudy1", synthetic_rows(6))
    export_sequence(seq, out, "rosbag1")
    before = listing(area)
    commit = export_module.commit
    done = []

    def second_fails(tmp: Path, path: Path, *, force: bool) -> None:
        if done:
            raise OSError(28, "No space left on device")
        done.append(path)
        commit(tmp, path, force=force)

    monkeypatch.setattr(export_module, "commit", second_fails)
    result = cli("export", drive, "-o", out, "--format", "rosbag1", "--force")
    one_line(result, f"{out}: cannot write the output: no space left on the device")
    assert done == [out]
    assert listing(area) == before


def test_a_stale_temporary_of_a_stopped_run_is_removed(area: Path, drive: Path) -> None:
    stale = area / ".drive.bag.999999999.0123abcd.partial"
    stale.write_bytes(b"half a bag")
    result = cli("export", drive, "-o", area / "drive.bag", "--format", "rosbag1")
    assert result.exit_code == 0, result.stderr
    assert not stale.exists()
    assert "removed 1 temporary file(s) left by an earlier run" in result.stderr
    assert sorted(p.name for p in area.iterdir()) == ["drive.bag", "drive.rooms.csv"]
