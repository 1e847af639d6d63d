"""``pack`` and ``info`` of a robot's own recording (streamplace.bags): rosbag2 MCAP and
sqlite3 folders, ROS 1 ``.bag`` files, compressed and raw images; labels from ROOMS.csv or
a label topic; the log then trains and replays as any other."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from bagmaker import IMAGE, ODOM, POSE, RAW, ROOM, STEP_NS, T0, write_bag
from click.testing import CliRunner, Result
from replaylab import ROOMS, ROUTE

from streamplace.cli import main
from streamplace.logs import iter_frames, read_metadata

#: ROOMS.csv of the drive of bagmaker: ROUTE at 5 frames a second.
ROOMS_CSV = (
    "start_s,end_s,room\n0.0,6.0,CR-A\n6.0,11.0,1PO1-A\n11.0,15.0,CR-A\n"
    "15.0,20.0,KT-A\n20.0,30.0,CR-A\n"
)


def cli(*args: object) -> Result:
    return CliRunner().invoke(main, [str(a) for a in args])


def one_line(result: Result) -> str:
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("streamplace: "), result.stderr
    assert "Traceback" not in result.stderr
    return lines[0]


@pytest.fixture
def rooms_csv(tmp_path: Path) -> Path:
    path = tmp_path / "ROOMS.csv"
    path.write_text(ROOMS_CSV)
    return path


def recording(tmp_path: Path, kind: str, **kw: object) -> Path:
    name = "drive.bag" if kind == "rosbag1" else f"drive-{kind}"
    return write_bag(tmp_path / name, kind, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kind", "raw"), [("mcap", False), ("sqlite3", False), ("rosbag1", False), ("mcap", True)]
)
def test_a_recording_packs_into_a_log_with_its_labels_poses_and_odometry(
    tmp_path: Path, rooms_csv: Path, kind: str, raw: bool
) -> None:
    bag = recording(tmp_path, kind, raw=raw)
    out = tmp_path / "drive.mcap"
    result = cli("pack", bag, "--labels", rooms_csv, "-o", out)
    assert result.exit_code == 0, result.stderr
    assert result.stdout.startswith("packed 120 frames (120 labelled; images ")
    frames = list(iter_frames(out))
    assert [f.label.text if f.label else None for f in frames] == [ROOMS[r] for r in ROUTE]
    assert [f.log_time_ns for f in frames] == [T0 + i * STEP_NS for i in range(len(ROUTE))]
    assert frames[10].pose.x == pytest.approx(1.0) and frames[10].pose.y == pytest.approx(0.5)
    assert frames[10].odom is not None and frames[10].odom.x == pytest.approx(0.9)
    meta = dict(read_metadata(out))
    topics = json.loads(meta["streamplace.import"]["topics"])
    assert topics == {"image": RAW if raw else IMAGE, "pose": POSE, "odom": ODOM, "label": None}
    assert meta["streamplace.sequence"]["dataset"] == "ros"
    assert meta["streamplace.sequence"]["part"] == "A"


def test_a_label_topic_gives_the_labels_of_the_rooms_csv(tmp_path: Path, rooms_csv: Path) -> None:
    bag = recording(tmp_path, "mcap")
    by_csv, by_topic = tmp_path / "csv.mcap", tmp_path / "topic.mcap"
    assert cli("pack", bag, "--labels", rooms_csv, "-o", by_csv).exit_code == 0
    result = cli("pack", bag, "--label-topic", ROOM, "-o", by_topic)
    assert result.exit_code == 0, result.stderr
    labels = [[f.label for f in iter_frames(p)] for p in (by_csv, by_topic)]
    assert labels[0] == labels[1] and None not in labels[0]


def test_frames_outside_every_interval_are_unlabelled_and_count_in_no_accuracy(
    tmp_path: Path,
) -> None:
    bag = recording(tmp_path, "mcap")
    rooms = tmp_path / "part.csv"
    rooms.write_text("start_s,end_s,room\n0.0,6.0,CR-A\n15.0,20.0,KT-A\n")
    out = tmp_path / "part.mcap"
    result = cli("pack", bag, "--labels", rooms, "-o", out)
    assert result.exit_code == 0, result.stderr
    assert "(55 labelled;" in result.stdout
    labels = [f.label.text if f.label else None for f in iter_frames(out)]
    assert labels[:30] == ["CR-A"] * 30 and labels[30:75] == [None] * 45
    assert labels[75:100] == ["KT-A"] * 25 and labels[100:] == [None] * 20


def test_info_lists_every_topic_and_what_streamplace_would_read(tmp_path: Path) -> None:
    bag = recording(tmp_path, "sqlite3")
    result = cli("info", bag)
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == f"recording: {bag} (ros)"
    odom = next(line for line in lines if line.strip().startswith(ODOM))
    assert "nav_msgs/msg/Odometry" in odom and " 239 msgs" in odom and "10.00/s" in odom
    assert lines[-1].startswith(f"would read: images {IMAGE}; pose {POSE}; odometry {ODOM};")
    doc = json.loads(cli("info", bag, "--json").stdout)
    assert {t["name"] for t in doc["topics"]} == {IMAGE, POSE, ODOM, ROOM}
    assert doc["would_read"] == {"image": IMAGE, "pose": POSE, "odom": ODOM}


def test_several_image_topics_are_listed_and_one_is_chosen_by_name(
    tmp_path: Path, rooms_csv: Path
) -> None:
    bag = recording(tmp_path, "mcap", both=True)
    out = tmp_path / "out.mcap"
    refused = cli("pack", bag, "--labels", rooms_csv, "-o", out)
    assert refused.exit_code == 2 and not out.exists()
    line = one_line(refused)
    assert f"{bag}: 2 image topics, give one with --image-topic: " in line
    assert f"{RAW} (sensor_msgs/msg/Image, 120 messages)" in line
    assert f"{IMAGE} (sensor_msgs/msg/CompressedImage, 120 messages)" in line
    chosen = cli("pack", bag, "--labels", rooms_csv, "--image-topic", RAW, "-o", out)
    assert chosen.exit_code == 0, chosen.stderr
    assert json.loads(dict(read_metadata(out))["streamplace.import"]["topics"])["image"] == RAW


def test_info_of_several_image_topics_says_the_flag_that_chooses_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from streamplace.bags.inspect import format_recording, inspect_recording
    from streamplace.cli import InfoRequest, run_info

    bag = recording(tmp_path, "mcap", both=True)
    listed = (
        f"{RAW} (sensor_msgs/msg/Image, 120 messages)",
        f"{IMAGE} (sensor_msgs/msg/CompressedImage, 120 messages)",
    )
    result = cli("info", bag)
    assert result.exit_code == 0, result.stderr
    last = result.stdout.splitlines()[-1]
    assert last.startswith("would read: nothing yet: 2 image topics, give one with --image-topic: ")
    assert all(topic in last for topic in listed)
    doc = json.loads(cli("info", bag, "--json").stdout)
    assert doc["would_read"] is None
    assert doc["cannot_choose"].startswith("2 image topics, give one with --image-topic: ")
    # run_info called directly says what the command line says
    assert run_info(InfoRequest(bag)) == 0
    assert capsys.readouterr().out.splitlines()[-1] == last
    # the library's summary names the field
    summary = inspect_recording([bag])
    assert summary.chosen is None and summary.cannot is not None
    assert summary.cannot.fields == ("image_topic",)
    assert summary.why_not() == last.removeprefix("would read: nothing yet: ").replace(
        "--image-topic", "image_topic"
    )
    assert "--" not in format_recording(summary)


def test_info_of_a_recording_it_can_read_says_the_label_flags(tmp_path: Path) -> None:
    from streamplace.bags.inspect import format_recording, inspect_recording

    bag = recording(tmp_path, "mcap")
    result = cli("info", bag)
    assert result.exit_code == 0, result.stderr
    assert result.stdout.splitlines()[-1].endswith(
        "labels: give --labels ROOMS.csv or --label-topic"
    )
    summary = inspect_recording([bag])
    assert summary.why_not() is None
    assert format_recording(summary).endswith("labels: give labels ROOMS.csv or label_topic")


@pytest.mark.parametrize(
    ("flag", "topic", "expected"),
    [
        ("--image-topic", "/nothing", "no topic /nothing (--image-topic); its image topics: "),
        (
            "--image-topic",
            ODOM,
            f"--image-topic {ODOM} is a nav_msgs/msg/Odometry topic, not an image topic",
        ),
        (
            "--label-topic",
            POSE,
            f"--label-topic {POSE} is a geometry_msgs/msg/PoseWithCovarianceStamped topic",
        ),
        ("--pose-topic", IMAGE, f"--pose-topic {IMAGE} is a sensor_msgs/msg/CompressedImage topic"),
    ],
)
def test_a_topic_given_that_is_absent_or_of_another_kind_is_refused(
    tmp_path: Path, flag: str, topic: str, expected: str
) -> None:
    bag = recording(tmp_path, "rosbag1")
    out = tmp_path / "out.mcap"
    result = cli("pack", bag, flag, topic, "-o", out)
    assert result.exit_code == 2 and expected in one_line(result) and not out.exists()


def test_an_unlabelled_recording_trains_nothing_but_replays(
    tmp_path: Path, rooms_csv: Path
) -> None:
    """A drive packed with labels trains; the same drive packed without replays through
    that model, every frame shown, none counted."""
    bag = recording(tmp_path, "mcap")
    labelled, bare = tmp_path / "labelled.mcap", tmp_path / "bare.mcap"
    assert cli("pack", bag, "--labels", rooms_csv, "-o", labelled).exit_code == 0
    assert cli("pack", bag, "-o", bare).exit_code == 0
    model = tmp_path / "m.safetensors"
    trained = cli(
        "train", labelled, "-o", model, "--epochs", "2,1", "--layers", "16,8", "--no-fine-tune"
    )
    assert trained.exit_code == 0, trained.stderr
    replayed = cli("replay", bare, "--model", model, "--json")
    assert replayed.exit_code == 0, replayed.stderr
    figures = json.loads(replayed.stdout)
    assert figures["frames"] == 120 and figures["labelled"] == 0


def test_bad_recordings_are_one_line(tmp_path: Path, rooms_csv: Path) -> None:
    empty = tmp_path / "seq1_cloudy1"
    empty.mkdir()
    result = cli("pack", empty, "-o", tmp_path / "a.mcap")
    assert result.exit_code != 0  # an empty COLD-named folder: COLD pack refuses it
    bag = recording(tmp_path, "rosbag1")
    cut = tmp_path / "cut.bag"
    cut.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    result = cli("pack", cut, "--labels", rooms_csv, "-o", tmp_path / "b.mcap")
    assert result.exit_code == 1 and one_line(result).startswith(f"streamplace: {cut}: ")
    assert not (tmp_path / "b.mcap").exists()
    into_itself = cli("pack", bag, "-o", bag, "--force")
    assert into_itself.exit_code == 2 and "is also an input" in one_line(into_itself)
    assert bag.stat().st_size > cut.stat().st_size  # the recording is untouched
    cold_only = cli("pack", empty, "--labels", rooms_csv, "-o", tmp_path / "c.mcap")
    assert cold_only.exit_code == 2 and "--labels apply to a recording only" in one_line(cold_only)


@pytest.mark.parametrize("encoding", ["protobuf", "json"])
def test_a_foxglove_mcap_of_another_tool_packs_on_its_own_topic_names(
    tmp_path: Path, rooms_csv: Path, encoding: str
) -> None:
    import numpy as np
    from replaylab import room_jpeg
    from test_foxglove import JPEG_T, POSE_T, write_mcap

    from streamplace.bags.messages import CompressedPicture, PoseReading

    rng = np.random.default_rng(0)
    entries = []
    for i, room in enumerate(ROUTE):
        t = T0 + i * STEP_NS
        entries.append((POSE_T, t, PoseReading(t, 0.2 * i, 1.0, 0.0, "map")))
        entries.append((JPEG_T, t + 1, CompressedPicture(t, room_jpeg(room, i, rng), "jpeg")))
    source = write_mcap(tmp_path / "other-tool.mcap", entries, encoding=encoding)
    info = cli("info", source)
    assert info.exit_code == 0, info.stderr
    assert info.stdout.splitlines()[0] == f"recording: {source} (foxglove)"
    out = tmp_path / "log.mcap"
    result = cli("pack", source, "--labels", rooms_csv, "-o", out)
    assert result.exit_code == 0, result.stderr
    frames = list(iter_frames(out))
    assert [f.label.text if f.label else None for f in frames] == [ROOMS[r] for r in ROUTE]
    assert frames[5].pose.x == pytest.approx(1.0) and frames[5].log_time_ns == T0 + 5 * STEP_NS + 1
    assert frames[5].jpeg == entries[11][2].data


def test_rooms_out_writes_the_viterbi_rooms_that_pack_reads_back(
    tmp_path: Path, rooms_csv: Path
) -> None:
    """Labelling a new drive: replay --smooth --rooms-out gives ROOMS.csv intervals whose
    room at each frame is that frame's Viterbi room (from the results log), counted from
    the recording's first message, and pack --labels takes the file back."""
    from mcap.reader import make_reader

    from streamplace.bags.rooms import read_rooms, room_at

    bag = recording(tmp_path, "mcap")
    log, model = tmp_path / "drive.mcap", tmp_path / "m.safetensors"
    assert cli("pack", bag, "--labels", rooms_csv, "-o", log).exit_code == 0
    trained = cli(
        "train", log, "-o", model, "--epochs", "2,1", "--layers", "16,8", "--no-fine-tune"
    )
    assert trained.exit_code == 0, trained.stderr
    rooms, results = tmp_path / "guess.csv", tmp_path / "results.mcap"
    args = ["replay", log, "--model", model, "--smooth", "--rooms-out", rooms, "-o", results]
    replayed = cli(*args)
    assert replayed.exit_code == 0, replayed.stderr
    assert f"wrote {rooms}" in replayed.stderr
    with results.open("rb") as f:
        smoothed = [
            json.loads(m.data)
            for _, c, m in make_reader(f).iter_messages(topics=["/place/smoothed"])
        ]
    from streamplace.classifier.modelfile import load_model

    names = load_model(model).labels
    intervals = read_rooms(rooms)
    assert intervals[0].start_s == 0.0
    for i, doc in enumerate(smoothed):  # the drive is part A: so are its rooms
        assert room_at(intervals, i * STEP_NS / 1e9) == names[doc["viterbi"]] + "-A"
    again = tmp_path / "again.mcap"
    assert cli("pack", bag, "--labels", rooms, "-o", again).exit_code == 0
    assert [f.label.room for f in iter_frames(again)] == [names[d["viterbi"]] for d in smoothed]
    assert dict(read_metadata(again))["streamplace.sequence"]["part"] == "A"


def test_rooms_out_takes_one_drive_with_smooth(tmp_path: Path, rooms_csv: Path) -> None:
    bag = recording(tmp_path, "mcap", route=[0] * 10)
    log = tmp_path / "drive.mcap"
    assert cli("pack", bag, "-o", log).exit_code == 0
    model = tmp_path / "absent.safetensors"
    out = tmp_path / "r.csv"
    no_smooth = cli("replay", log, "--model", model, "--rooms-out", out)
    assert no_smooth.exit_code == 2 and "give --smooth too" in one_line(no_smooth)
    two = cli("replay", log, log, "--model", model, "--smooth", "--rooms-out", out)
    assert two.exit_code == 2 and "takes one log (one drive), not 2" in one_line(two)
    assert not out.exists()


def _rewritten(path: Path, messages: list[tuple[str, str, int, object]]) -> Path:
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    with Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns: dict[str, object] = {}
        for topic, msgtype, t_ns, msg in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(conns[topic], t_ns, ts.serialize_cdr(msg, msgtype))  # type: ignore[arg-type]
    return path


def test_a_pose_stored_after_its_image_at_the_same_log_time_is_the_frames(tmp_path: Path) -> None:
    """Readers give equal-time messages in file order: an image stored before its pose (and
    odometry, and label) of the same time still takes them, as "at or before its time"."""
    from bagmaker import drive_messages
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    messages = list(drive_messages(ts, False, route=[0] * 10 + [2] * 10))
    images_first = sorted(messages, key=lambda m: (m[2], m[0] != IMAGE))
    bag = _rewritten(tmp_path / "images-first", images_first)
    out = tmp_path / "out.mcap"
    result = cli("pack", bag, "--label-topic", ROOM, "-o", out)
    assert result.exit_code == 0, result.stderr
    assert "no pose" not in result.stderr
    frames = list(iter_frames(out))
    assert [round(f.pose.x, 6) for f in frames] == [round(0.1 * i, 6) for i in range(20)]
    assert [f.label.text if f.label else None for f in frames] == ["CR-A"] * 10 + ["KT-A"] * 10


def test_a_damaged_frame_outside_the_window_is_never_decoded(tmp_path: Path) -> None:
    from bagmaker import drive_messages
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    messages = list(drive_messages(ts, False, route=[0] * 10))
    first = next(i for i, m in enumerate(messages) if m[0] == IMAGE)
    topic, msgtype, t_ns, msg = messages[first]
    broken = ts.types[msgtype](
        header=msg.header, format="jpeg", data=np.frombuffer(b"junk", np.uint8)
    )
    messages[first] = (topic, msgtype, t_ns, broken)
    bag = _rewritten(tmp_path / "first-broken", messages)
    whole = cli("pack", bag, "-o", tmp_path / "whole.mcap")
    assert whole.exit_code == 1 and f"{IMAGE} message 0: not a JPEG or PNG" in one_line(whole)
    out = tmp_path / "cut.mcap"
    cut = cli("pack", bag, "--start", "0.1", "-o", out)
    assert cut.exit_code == 0, cut.stderr
    assert len(list(iter_frames(out))) == 9


def test_rooms_out_of_header_times_before_the_first_message(
    tmp_path: Path, rooms_csv: Path
) -> None:
    """Camera stamps 30 ms before the log time: the file is still written, counting from
    the first frame, no traceback."""
    from bagmaker import drive_messages
    from rosbags.typesys import Stores, get_typestore

    from streamplace.bags.rooms import read_rooms

    ts = get_typestore(Stores.ROS2_HUMBLE)
    messages = []
    for topic, msgtype, t_ns, msg in drive_messages(ts, False, route=[0] * 10 + [2] * 10):
        if topic == IMAGE:
            stamp = ts.types["builtin_interfaces/msg/Time"]
            early = t_ns - 30_000_000
            msg.header.stamp = stamp(sec=early // 10**9, nanosec=early % 10**9)
        messages.append((topic, msgtype, t_ns, msg))
    bag = _rewritten(tmp_path / "stamped", messages)
    log = tmp_path / "log.mcap"
    assert cli("pack", bag, "--label-topic", ROOM, "--time", "header", "-o", log).exit_code == 0
    model = tmp_path / "m.safetensors"
    args = ["--epochs", "2,1", "--layers", "16,8", "--no-fine-tune"]
    assert cli("train", log, "-o", model, *args).exit_code == 0
    rooms = tmp_path / "guess.csv"
    result = cli("replay", log, "--model", model, "--smooth", "--rooms-out", rooms)
    assert result.exit_code == 0 and "Traceback" not in result.stderr, result.stderr
    intervals = read_rooms(rooms)
    assert intervals[0].start_s == 0.0 and intervals[-1].end_s > 3.7
