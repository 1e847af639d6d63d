"""A robot's own recording read directly by ``replay``, ``train`` and ``view``
(streamplace.bags.direct): its frames are those of its packed log, so the model trained on
it is the packed log's byte for byte, its replay gives the same figures and the same Rerun
timeline, and the same drive as a COLD folder gives the same model and figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from bagmaker import IMAGE, ODOM, POSE, RAW, ROOM, drive_messages, rewrite_bag, write_bag
from builders import corrupt_entropy
from click.testing import CliRunner, Result
from mcap.reader import make_reader
from replaylab import room_jpeg
from rosbags.rosbag1 import Writer as Writer1
from rosbags.typesys import Stores, get_typestore
from rrdread import read
from test_foxglove import JPEG_T, MS, POSE_T, T0, write_mcap

from streamplace.bags.direct import RecordingLog
from streamplace.bags.export_checks import rooms_path
from streamplace.bags.importer import ImportConfig, import_recording
from streamplace.bags.kinds import recording_kind
from streamplace.bags.messages import CompressedPicture, PoseReading
from streamplace.cli import main
from streamplace.cli.twin import run_render
from streamplace.logs import iter_frames
from streamplace.twin import RenderRequest
from streamplace.viewer import paths as P  # noqa: N812

ROOMS_CSV = (
    "start_s,end_s,room\n0.0,6.0,CR-A\n6.0,11.0,1PO1-A\n11.0,15.0,CR-A\n"
    "15.0,20.0,KT-A\n20.0,30.0,CR-A\n"
)
#: A small model: the tests compare models and figures, not how good they are.
TRAIN = ("--epochs", "3,2", "--layers", "32,16", "--fine-tune-epochs", "3", "--quiet")


def cli(*args: object) -> Result:
    return CliRunner().invoke(main, [str(a) for a in args])


def ok(result: Result) -> Result:
    assert result.exit_code == 0, result.output
    return result


def one_line(result: Result, *fragments: str) -> str:
    assert result.exit_code != 0, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("streamplace: "), result.stderr
    assert "Traceback" not in result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def rooms_csv(tmp_path: Path) -> Path:
    path = tmp_path / "ROOMS.csv"
    path.write_text(ROOMS_CSV)
    return path


# ------------------------------------------------------------------ the frames themselves


@pytest.mark.parametrize(
    ("kind", "raw", "labels"),
    [
        ("mcap", False, "csv"),
        ("sqlite3", False, "topic"),
        ("rosbag1", False, "csv"),
        ("mcap", True, "topic"),
        ("mcap", False, "none"),
    ],
)
def test_a_recording_read_directly_gives_the_frames_of_its_packed_log(
    tmp_path: Path, rooms_csv: Path, kind: str, raw: bool, labels: str
) -> None:
    name = "drive.bag" if kind == "rosbag1" else f"drive-{kind}"
    bag = write_bag(tmp_path / name, kind, raw=raw)  # type: ignore[arg-type]
    config = ImportConfig(
        labels=rooms_csv if labels == "csv" else None,
        label_topic=ROOM if labels == "topic" else None,
    )
    import_recording([bag], tmp_path / "packed.mcap", config)
    packed = list(iter_frames(tmp_path / "packed.mcap"))
    direct = RecordingLog([bag], config, kind="ros")
    frames = list(direct.frames())
    assert len(frames) == len(packed) == 120
    assert frames == packed  # every field: index, time, JPEG bytes, pose, label, odometry
    assert direct.frames_stated == 120
    assert direct.topics.image == (RAW if raw else IMAGE)
    assert (direct.topics.pose, direct.topics.odom) == (POSE, ODOM)
    assert (labels == "none") == all(f.label is None for f in frames)


def test_a_foxglove_mcap_read_directly_gives_the_frames_of_its_packed_log(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    entries = []
    for k, room in enumerate([0] * 5 + [1] * 5):
        t = T0 + k * 200 * MS
        entries.append((JPEG_T, t, CompressedPicture(t, room_jpeg(room, k, rng), "jpeg")))
        entries.append((POSE_T, t + MS, PoseReading(t, 0.5 * k, -0.25 * k, 0.1 * k, "map")))
    for encoding in ("protobuf", "json"):
        mcap = write_mcap(tmp_path / f"other-{encoding}.mcap", entries, encoding=encoding)
        import_recording([mcap], tmp_path / f"{encoding}.mcap")
        packed = list(iter_frames(tmp_path / f"{encoding}.mcap"))
        assert len(packed) == 10
        assert list(RecordingLog([mcap], kind=recording_kind(mcap) or "").frames()) == packed


# ------------------------------------------------- the same drive as a COLD folder and a bag


@pytest.fixture(scope="module")
def twin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every 5th frame of twin3's seq1_cloudy1 (the real renderer), as a COLD folder."""
    root = tmp_path_factory.mktemp("twin")
    request = RenderRequest(root, procedural=3, condition="cloudy", every=5, progress=False)
    assert run_render(request) == 0
    return root / "twin3" / "seq1_cloudy1"


@pytest.fixture(scope="module")
def cold(twin: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    """The COLD folder packed, the model trained on it, and its replay --json --smooth."""
    root = tmp_path_factory.mktemp("cold")
    log, model = root / "cold.mcap", root / "cold.safetensors"
    ok(cli("pack", twin, "-o", log))
    ok(cli("train", log, "-o", model, *TRAIN))
    replayed = ok(cli("replay", log, "--model", model, "--json", "--smooth", "--lag", "2"))
    return log, model, replayed.stdout


def exported(twin: Path, folder: Path, fmt: str) -> tuple[Path, Path]:
    out = folder / {"rosbag2": "drive", "rosbag2-sqlite3": "drive-db3", "rosbag1": "d.bag"}[fmt]
    ok(cli("export", twin, "-o", out, "--format", fmt))
    return out, rooms_path(out, fmt)


#: How the exported drive is named as the COLD folder's log names it.
AS_COLD = ("--lab", "twin3", "--sequence", "seq1_cloudy1")


@pytest.mark.parametrize("fmt", ["rosbag2", "rosbag2-sqlite3", "rosbag1"])
def test_the_drive_as_a_bag_trains_the_model_and_replays_the_figures_of_the_cold_folder(
    twin: Path, cold: tuple[Path, Path, str], tmp_path: Path, fmt: str
) -> None:
    """The thesis's train-and-replay on a robot's recording of the drive, read directly,
    is the one on COLD's folder of it: the same model bytes, the same --json."""
    _, cold_model, cold_json = cold
    bag, rooms = exported(twin, tmp_path, fmt)
    model = tmp_path / "bag.safetensors"
    ok(cli("train", bag, "--labels", rooms, *AS_COLD, "-o", model, *TRAIN))
    assert model.read_bytes() == cold_model.read_bytes()
    args = ("--json", "--smooth", "--lag", "2")
    replayed = ok(cli("replay", bag, "--labels", rooms, *AS_COLD, "--model", model, *args))
    assert json.loads(replayed.stdout) == json.loads(cold_json)
    doc = json.loads(replayed.stdout)
    assert doc["accuracy"]["per_frame"] > 0.3  # the model learnt
    # the recording's map poses made the model's map; its odometry localized the replay
    assert doc["localization"]["maps"] == ["twin3"]
    assert doc["localization"]["drives"] == ["twin3/seq1_cloudy1"]


def _bgr8_bag(jpeg_bag: Path, out: Path) -> Path:
    """``jpeg_bag`` (a rosbag2 export) rewritten by rosbags' writer with its images as raw
    ``bgr8`` (rows padded), every other message as it is."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    image_t = ts.types["sensor_msgs/msg/Image"]

    def raw_image(topic: str, msgtype: str, n: int, raw: bytes, reader: Any) -> tuple[str, bytes]:
        if msgtype != "sensor_msgs/msg/CompressedImage":
            return msgtype, raw
        msg = reader.deserialize(raw, msgtype)
        bgr = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_COLOR)
        h, w = bgr.shape[:2]
        rows = np.zeros((h, w * 3 + 4), np.uint8)
        rows[:, : w * 3] = bgr.reshape(h, w * 3)
        image = image_t(
            header=msg.header,
            height=h,
            width=w,
            encoding="bgr8",
            is_bigendian=0,
            step=w * 3 + 4,
            data=rows.reshape(-1),
        )
        return "sensor_msgs/msg/Image", bytes(ts.serialize_cdr(image, "sensor_msgs/msg/Image"))

    return rewrite_bag(jpeg_bag, out, raw_image)


def test_raw_bgr8_images_replay_within_one_point_of_the_jpegs(
    twin: Path, cold: tuple[Path, Path, str], tmp_path: Path
) -> None:
    _, model, _ = cold
    bag, rooms = exported(twin, tmp_path, "rosbag2")
    raw = _bgr8_bag(bag, tmp_path / "raw")
    figures = []
    for recording in (bag, raw):
        replayed = ok(cli("replay", recording, "--labels", rooms, "--model", model, "--json"))
        figures.append(json.loads(replayed.stdout))
    jpeg, bgr8 = figures
    assert jpeg["frames"] == bgr8["frames"] == len(list(iter_frames(cold[0])))
    for stream in ("per_frame", "filtered"):
        assert abs(jpeg["accuracy"][stream] - bgr8["accuracy"][stream]) <= 0.01, stream


# -------------------------------------------------------------- the timeline and its view


@pytest.fixture(scope="module")
def bag_and_log(
    twin: Path, cold: tuple[Path, Path, str], tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, Path, Path]:
    """(the drive exported as a rosbag2 folder, its ROOMS.csv, the log pack makes of it)."""
    root = tmp_path_factory.mktemp("exported")
    bag, rooms = exported(twin, root, "rosbag2")
    log = root / "drive.mcap"
    ok(cli("pack", bag, "--labels", rooms, "-o", log))
    return bag, rooms, log


def test_the_rerun_timeline_of_a_bag_is_that_of_its_packed_log(
    bag_and_log: tuple[Path, Path, Path], cold: tuple[Path, Path, str], tmp_path: Path
) -> None:
    bag, rooms, log = bag_and_log
    model = cold[1]
    a, b = tmp_path / "bag.rrd", tmp_path / "log.rrd"
    ok(cli("replay", bag, "--labels", rooms, "--model", model, "--smooth", "--rrd", a))
    ok(cli("replay", log, "--model", model, "--smooth", "--rrd", b))
    from_bag, from_log = read(a), read(b)
    assert set(from_bag.rows) == set(from_log.rows)
    for entity, rows in from_log.rows.items():
        assert from_bag.rows[entity] == rows, entity
    assert set(from_bag.static) == set(from_log.static)
    for entity, values in from_log.static.items():
        if entity not in ("/__properties", "/summary"):  # these name the input
            assert from_bag.static[entity] == values, entity


def test_view_draws_a_replayed_recording_again_from_the_results(
    bag_and_log: tuple[Path, Path, Path], cold: tuple[Path, Path, str], tmp_path: Path
) -> None:
    """The results name the recording and how it was read; view reads it again so."""
    bag, rooms, _ = bag_and_log
    model = cold[1]
    rrd, results, again = tmp_path / "r.rrd", tmp_path / "results.mcap", tmp_path / "v.rrd"
    ok(cli("replay", bag, "--labels", rooms, "--model", model, "--rrd", rrd, "-o", results))
    ok(cli("view", results, "--rrd", again))
    replayed, viewed = read(rrd), read(again)
    assert viewed.recording_ids == replayed.recording_ids
    for entity, rows in replayed.rows.items():
        assert viewed.rows[entity] == rows, entity
    assert viewed.rows[f"/{P.track('truth')}"] == replayed.rows[f"/{P.track('truth')}"]
    # unlabelled, the results hold no truth, and view reads the recording unlabelled again
    results2 = tmp_path / "results2.mcap"
    ok(cli("replay", bag, "--model", model, "-o", results2))
    with results2.open("rb") as f:
        truths = [
            json.loads(m.data)["truth"]
            for _, _, m in make_reader(f).iter_messages(topics=["/place/decision"])
        ]
    assert len(truths) == len(replayed.rows["/camera/image"]) and set(truths) == {None}
    ok(cli("view", results2, "--rrd", tmp_path / "u.rrd"))


def test_rooms_out_of_a_recording_read_directly_is_that_of_its_packed_log(
    bag_and_log: tuple[Path, Path, Path], cold: tuple[Path, Path, str], tmp_path: Path
) -> None:
    bag, rooms, log = bag_and_log
    model = cold[1]
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    ok(cli("replay", bag, "--labels", rooms, "--model", model, "--smooth", "--rooms-out", a))
    ok(cli("replay", log, "--model", model, "--smooth", "--rooms-out", b))
    assert a.read_text() == b.read_text()
    assert a.read_text().startswith("start_s,end_s,room\n0.0,")


# ------------------------------------------------------------------------------ bad input


def test_recording_options_for_logs_only_are_refused(
    bag_and_log: tuple[Path, Path, Path], cold: tuple[Path, Path, str], tmp_path: Path
) -> None:
    _, rooms, log = bag_and_log
    model = cold[1]
    for command in (
        ["replay", log, "--model", model, "--labels", rooms],
        ["train", log, "-o", tmp_path / "m.safetensors", "--label-topic", "/room"],
    ):
        one_line(cli(*command), f"{log}: a streamplace log;", "apply to a robot's own recording")


def test_one_rooms_file_for_two_recordings_is_refused(
    bag_and_log: tuple[Path, Path, Path], cold: tuple[Path, Path, str], tmp_path: Path
) -> None:
    bag, rooms, _ = bag_and_log
    other = write_bag(tmp_path / "other", "mcap", route=[0] * 10)
    for command in (
        ["replay", bag, other, "--model", cold[1], "--labels", rooms],
        ["train", bag, other, "-o", tmp_path / "m.safetensors", "--labels", rooms],
    ):
        one_line(cli(*command), "one drive's rooms, but 2 recordings are given")
    assert not (tmp_path / "m.safetensors").exists()


def test_a_rooms_file_is_never_an_output(
    bag_and_log: tuple[Path, Path, Path], cold: tuple[Path, Path, str], tmp_path: Path
) -> None:
    bag, _, _ = bag_and_log
    rooms = tmp_path / "ROOMS.csv"
    rooms.write_text(ROOMS_CSV.replace("30.0", "40.0"))
    before = rooms.read_bytes()
    args = ["--model", cold[1], "--labels", rooms, "--smooth", "--rooms-out", rooms, "--force"]
    result = cli("replay", bag, *args)
    assert result.exit_code != 0 and "Traceback" not in result.stderr
    assert rooms.read_bytes() == before


def test_an_image_topic_absent_from_the_recording_is_refused_naming_those_there(
    tmp_path: Path, cold: tuple[Path, Path, str]
) -> None:
    bag = write_bag(tmp_path / "drive", "mcap", route=[0] * 10)
    args = ["--model", cold[1], "--image-topic", "/front/image"]
    one_line(cli("replay", bag, *args), "/front/image", IMAGE)
    one_line(cli("train", bag, "-o", tmp_path / "m.safetensors", "--image-topic", "/nope"), IMAGE)


def test_a_bad_rooms_file_is_one_line_before_any_frame(
    tmp_path: Path, cold: tuple[Path, Path, str]
) -> None:
    bag = write_bag(tmp_path / "drive", "mcap", route=[0] * 10)
    bad = tmp_path / "ROOMS.csv"
    bad.write_text("start,end,room\n0,1,CR-A\n")
    one_line(cli("replay", bag, "--model", cold[1], "--labels", bad), str(bad), "header")


def test_a_window_that_holds_no_frame_is_said(
    bag_and_log: tuple[Path, Path, Path], cold: tuple[Path, Path, str]
) -> None:
    bag, _, _ = bag_and_log
    result = cli("replay", bag, "--model", cold[1], "--start", "5000")
    one_line(result, "no frames to replay in the --start/--end window")
    control = ok(cli("replay", bag, "--model", cold[1], "--start", "10", "--json"))
    assert 0 < json.loads(control.stdout)["frames"] < len(list(iter_frames(cold[0])))


def test_a_damaged_frame_is_skipped_by_replay_and_refused_by_train_as_in_a_log(
    tmp_path: Path, rooms_csv: Path, cold: tuple[Path, Path, str]
) -> None:
    """pack refuses a recording with a damaged JPEG; read directly, the frame is what it
    would be in a log: a warning and a skipped frame in a replay, a refusal in training."""
    ts = get_typestore(Stores.ROS2_HUMBLE)

    def damage(topic: str, msgtype: str, n: int, raw: bytes, reader: Any) -> tuple[str, bytes]:
        if topic != IMAGE or n != 7:
            return msgtype, raw
        msg = reader.deserialize(raw, msgtype)
        msg.data = np.frombuffer(corrupt_entropy(bytes(msg.data)), np.uint8)
        return msgtype, bytes(ts.serialize_cdr(msg, msgtype))

    damaged = rewrite_bag(write_bag(tmp_path / "drive", "mcap"), tmp_path / "damaged", damage)
    packed = cli("pack", damaged, "--labels", rooms_csv, "-o", tmp_path / "x.mcap")
    one_line(packed, "frame 7")
    replayed = cli("replay", damaged, "--labels", rooms_csv, "--model", cold[1], "--json")
    assert replayed.exit_code == 0, replayed.output
    assert json.loads(replayed.stdout)["skipped"] == 1
    assert "frame 7: skipped" in replayed.stderr
    model = tmp_path / "m.safetensors"
    trained = cli("train", damaged, "--labels", rooms_csv, "-o", model, "--quiet")
    one_line(trained, "frame 7")
    assert not (tmp_path / "m.safetensors").exists()


def test_a_log_and_recordings_replay_together_each_its_own_drive(
    tmp_path: Path, cold: tuple[Path, Path, str]
) -> None:
    """Inputs of both kinds in one replay: each is a drive (the belief resets), in the
    order given, and the label topic labels the recordings' frames."""
    a = write_bag(tmp_path / "a", "mcap", route=[0] * 10 + [1] * 10)
    b = write_bag(tmp_path / "b.bag", "rosbag1", route=[0] * 15)
    log = tmp_path / "b.mcap"
    ok(cli("pack", b, "--label-topic", ROOM, "-o", log))
    out = tmp_path / "results.mcap"
    args = ["--label-topic", ROOM, "--model", cold[1], "--json", "-o", out]
    figures = json.loads(ok(cli("replay", a, log, b, *args)).stdout)
    assert figures["frames"] == 20 + 15 + 15
    with out.open("rb") as f:
        posts = [
            json.loads(m.data) for _, _, m in make_reader(f).iter_messages(["/place/posterior"])
        ]
    posts.sort(key=lambda p: p["frame"])  # the drives share times: in replay order
    assert [p["log"] for p in posts] == [0] * 20 + [1] * 15 + [2] * 15
    assert {p["sequence"] for p in posts} == {"a/seq1_cloudy1", "b/seq1_cloudy1"}


def _split_drive(folder: Path) -> Path:
    """bagmaker's drive as ROS 1 writes a drive with ``rosbag record --split``: two .bag
    files in one folder, the second starting where the first stops."""
    ts = get_typestore(Stores.ROS1_NOETIC)
    messages = list(drive_messages(ts, True))
    half = len(messages) // 2
    folder.mkdir()
    for k, part in enumerate((messages[:half], messages[half:])):
        with Writer1(folder / f"drive_{k}.bag") as writer:
            conns: dict[str, object] = {}
            for topic, msgtype, t_ns, msg in part:
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
                writer.write(conns[topic], t_ns, ts.serialize_ros1(msg, msgtype))  # type: ignore[arg-type]
    return folder


def test_a_folder_of_ros1_bags_is_one_drive(tmp_path: Path, cold: tuple[Path, Path, str]) -> None:
    """A drive split into .bag files is one recording, as a folder: its frames are the
    whole drive's, for pack, info, replay and train alike; evaluate says to pack it."""
    split = _split_drive(tmp_path / "split")
    whole = write_bag(tmp_path / "whole.bag", "rosbag1")
    config = ImportConfig(label_topic=ROOM, lab="drive")
    import_recording([whole], tmp_path / "whole.mcap", config)
    import_recording([split], tmp_path / "split.mcap", config)
    expected = list(iter_frames(tmp_path / "whole.mcap"))
    assert list(iter_frames(tmp_path / "split.mcap")) == expected
    assert list(RecordingLog([split], config, kind="ros").frames()) == expected
    info = ok(cli("info", split)).stdout
    assert f"{IMAGE}" in info and "120 msgs" in info
    replayed = ok(cli("replay", split, "--label-topic", ROOM, "--model", cold[1], "--json"))
    assert json.loads(replayed.stdout)["frames"] == 120
    evaluated = cli("evaluate", split, split, "-o", tmp_path / "report")
    one_line(evaluated, "a ROS 1 recording (.bag files), not a streamplace log: pack it first")
