"""What ``replay`` accepts as input: time order, labels against the model's rooms, each log
once, log format versions, results logs, frames that decode and the image topic.

Logs that ``pack`` could not have written are built with the real MCAP writer
(:class:`mcap.writer.Writer`) and the log format's own encoders, as :mod:`streamplace.logs.writer`
writes them, with the frame numbers, times and metadata each case needs.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from builders import rewrite_log
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import register_schema
from replaylab import ROUTE, T0, as_command, drive, odometry

from streamplace.cli.replay import ReplayRequest
from streamplace.cold import PlaceLabel, Pose
from streamplace.logs import (
    FORMAT_VERSION,
    IMAGE_TOPIC,
    LABEL_SCHEMA,
    LABEL_SCHEMA_NAME,
    LABEL_TOPIC,
    LOG_METADATA,
    MAP_FRAME,
    POSE_TOPIC,
    SEQUENCE_METADATA,
    FrameRecord,
    SequenceMeta,
    create_log,
    encode_image,
    encode_label,
    encode_pose,
)
from streamplace.replay import ReplayConfig, run_replay
from streamplace.replay.frames import FrameResult, ReplayInfo
from streamplace.replay.summary import Summary

SEQUENCE = "saarbruecken/seq1_cloudy2"
CORRUPT_JPEG = b"\xff\xd8\xff\xe0garbage\xff\xd9"


def write_raw(
    path: Path,
    frames: list[tuple[int, FrameRecord]],
    *,
    log_meta: dict[str, str] | None = None,
) -> Path:
    """A log of ``frames`` (frame number, record), written in the order given, with the
    ``streamplace.log`` record ``log_meta`` (None: what pack writes, label set included)."""
    with path.open("wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD, enable_data_crcs=True)
        writer.start(profile="", library="test")
        image = writer.register_channel(
            IMAGE_TOPIC, "protobuf", register_schema(writer, CompressedImage)
        )
        pose = writer.register_channel(POSE_TOPIC, "protobuf", register_schema(writer, PoseInFrame))
        schema = writer.register_schema(
            name=LABEL_SCHEMA_NAME, encoding="jsonschema", data=json.dumps(LABEL_SCHEMA).encode()
        )
        label = writer.register_channel(LABEL_TOPIC, "json", schema)
        for i, rec in frames:
            t = rec.stamp_ns
            writer.add_message(image, t, encode_image(t, rec.jpeg), t, i)
            writer.add_message(pose, t, encode_pose(t, rec.pose, MAP_FRAME), t, i)
            if rec.label is not None:
                writer.add_message(
                    label, t, encode_label(rec.label, SEQUENCE, rec.image_name), t, i
                )
        labels = sorted({r.label.text for _, r in frames if r.label is not None})
        meta = {
            "format": "streamplace-log",
            "format_version": str(FORMAT_VERSION),
            "dataset": "COLD twin",
            "label_set": json.dumps(labels),
            "sequences": json.dumps([SEQUENCE]),
            "frames": str(len(frames)),
        }
        writer.add_metadata(LOG_METADATA, meta if log_meta is None else log_meta)
        times = [r.stamp_ns for _, r in frames]
        lab, name = SEQUENCE.split("/")
        writer.add_metadata(
            SEQUENCE_METADATA,
            {
                "dataset": "COLD twin",
                "lab": lab,
                "sequence": name,
                "condition": "cloudy",
                "part": "A",
                "source": "test",
                "frames": str(len(frames)),
                "start_ns": str(min(times)),
                "end_ns": str(max(times)),
            },
        )
        writer.finish()
    return path


def numbered(frames: list[FrameRecord]) -> list[tuple[int, FrameRecord]]:
    return list(enumerate(frames))


def write_log(path: Path, frames: list[FrameRecord]) -> Path:
    """A log as pack writes it (:func:`streamplace.logs.create_log`)."""
    with create_log(path) as writer:
        meta = SequenceMeta("COLD twin", "saarbruecken", "seq1_cloudy2", "cloudy", "A", "test")
        writer.add_sequence(meta, frames, odometry(T0, len(frames)))
    return path


def run(capsys: pytest.CaptureFixture[str], logs: list[Path], model: Path, **kw: object):
    request = ReplayRequest(tuple(logs), model, as_json=True, progress=False, **kw)  # type: ignore[arg-type]
    code = as_command(request)
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# ---------------------------------------------------------------------- time order


def test_frames_whose_times_run_backwards_are_refused(lab, tmp_path, capsys) -> None:
    _, model = lab
    frames = list(drive(2, T0))
    back = frames[19].stamp_ns - 50_000_000  # frame 20 is taken before frame 19
    frames[20] = frames[20]._replace(stamp_ns=back)
    log = write_log(tmp_path / "backwards.mcap", frames)  # the writer lets it through
    code, out, err = run(capsys, [log], model)
    assert code == 1
    assert one_line(err) == (
        f"streamplace: {log}: frame 20 (t={back} ns) is earlier than frame 19 "
        f"(t={frames[19].stamp_ns} ns), which comes before it: times run backwards"
    )
    assert out == ""


def test_equal_times_out_of_frame_order_are_refused(lab, tmp_path, capsys) -> None:
    _, model = lab
    frames = numbered(list(drive(2, T0))[:30])
    t = frames[8][1].stamp_ns
    frames[9] = (9, frames[9][1]._replace(stamp_ns=t))
    frames[8], frames[9] = frames[9], frames[8]  # frame 9 written before frame 8, same time
    log = write_raw(tmp_path / "ties.mcap", frames)
    code, _, err = run(capsys, [log], model)
    assert code == 1
    assert one_line(err) == (
        f"streamplace: {log}: frames 8 and 9 share the time {t} ns out of frame order "
        "(frame 9 is written first); the log's frames are out of order"
    )


def test_equal_times_in_frame_order_still_replay(lab, tmp_path, capsys) -> None:
    _, model = lab
    frames = numbered(list(drive(2, T0))[:30])
    frames[9] = (9, frames[9][1]._replace(stamp_ns=frames[8][1].stamp_ns))
    log = write_raw(tmp_path / "ties.mcap", frames)
    code, out, err = run(capsys, [log], model)
    assert code == 0, err
    assert json.loads(out)["frames"] == 30


# ---------------------------------------------------------------------- labels


def test_a_frame_room_the_model_does_not_know_is_said_and_counts_as_wrong(
    lab, tmp_path, capsys
) -> None:
    """The log's label set says nothing of the room (it states none): each frame's label is
    checked against the model's rooms."""
    _, model = lab
    frames = numbered(list(drive(2, T0))[:40])
    for k in range(30, 40):
        frames[k] = (k, frames[k][1]._replace(label=PlaceLabel.parse("LAB-A")))
    meta = {"format": "streamplace-log", "format_version": "1", "frames": "40"}
    log = write_raw(tmp_path / "unknown-room.mcap", frames, log_meta=meta)
    code, out, err = run(capsys, [log], model)
    assert code == 0, err
    assert one_line(err) == (
        f"streamplace: warning: {log}: frame 30: room 'LAB' is not among the model's rooms "
        "['1PO1', 'CR', 'KT']; its frames count as wrong"
    )
    figures = json.loads(out)
    assert figures["labelled"] == 40
    confusion = np.array(figures["confusion"]["per_frame"])
    assert confusion[-1].sum() == 10  # the row of rooms the model does not know
    assert figures["accuracy"]["per_frame"] <= 30 / 40


def test_a_skipped_frame_of_an_unknown_room_is_wrong() -> None:
    """No decision (a skipped frame) and a room the model does not know are not a match."""
    summary = Summary()
    summary.start(ReplayInfo(("x.mcap",), ("CR", "KT"), "", {}, None))
    belief = np.array([0.5, 0.5])
    for i, (decision, truth) in enumerate([(0, 0), (-1, -1)]):
        summary.frame(
            FrameResult(
                frame=i,
                log=0,
                log_index=i,
                log_time_ns=T0 + i,
                sequence="s",
                new_drive=i == 0,
                gap_s=0.0,
                jpeg=b"",
                tiny=None,
                pose=Pose(0.0, 0.0, 0.0),
                moved_m=None,
                posterior=None,
                accepted=decision == 0,
                decision=decision,
                accepted_decision=decision,
                belief=belief,
                filtered=0,
                truth=truth,
                truth_label="CR" if truth == 0 else "LAB",
                skipped=None if decision == 0 else "corrupt",
            )
        )
    figures = summary.figures()
    assert figures["accuracy"]["per_frame"] == 0.5  # type: ignore[index]
    assert figures["error_runs"]["per_frame"]["errors"] == 1  # type: ignore[index]


# ---------------------------------------------------------------------- which logs


def test_the_same_log_given_twice_is_refused(lab, tmp_path, capsys) -> None:
    log, model = lab
    link = tmp_path / "link.mcap"
    link.symlink_to(log)
    spelled = Path(os.path.relpath(log.parent, Path.cwd())) / "." / log.name
    for second in (log, link, spelled):
        code, out, err = run(capsys, [log, second], model)
        assert code == 2
        assert one_line(err) == (
            f"streamplace: {second}: the same log as {log}, given twice "
            "(a replay reads each log once)"
        )
        assert out == ""


def test_a_newer_log_format_is_refused_naming_both_versions(lab, tmp_path, capsys) -> None:
    _, model = lab
    frames = numbered(list(drive(2, T0))[:10])
    meta = {"format": "streamplace-log", "format_version": "7", "frames": "10"}
    log = write_raw(tmp_path / "future.mcap", frames, log_meta=meta)
    code, _, err = run(capsys, [log], model)
    assert code == 1
    assert one_line(err) == (
        f"streamplace: {log}: log format version 7 is newer than this streamplace reads "
        f"(up to {FORMAT_VERSION}); upgrade streamplace"
    )


def test_a_results_log_given_as_the_recording_is_called_a_results_log(
    lab, tmp_path, capsys
) -> None:
    log, model = lab
    results = tmp_path / "results.mcap"
    run_replay([log], model, ReplayConfig(), out=results)
    code, _, err = run(capsys, [results], model)
    assert code == 1
    assert one_line(err) == (
        f"streamplace: {results}: a results log (replay -o), not a recording; "
        "replay and check read the logs that pack writes, view reads results logs"
    )


# ---------------------------------------------------------------------- frames that decode


def corrupt(frames: list[FrameRecord], keep: int) -> list[FrameRecord]:
    """``frames`` with every JPEG but the first ``keep`` cut to garbage."""
    return [f if i < keep else f._replace(jpeg=CORRUPT_JPEG) for i, f in enumerate(frames)]


def test_a_log_of_which_no_frame_decodes_is_refused(lab, tmp_path, capsys) -> None:
    _, model = lab
    frames = list(drive(2, T0))[:20]
    log = write_log(tmp_path / "corrupt.mcap", corrupt(frames, 0))
    code, out, err = run(capsys, [log], model)
    assert code == 1
    last = err.splitlines()[-1]
    assert last.startswith(
        f"streamplace: {log}: none of the 20 frames replayed decode (a replay needs 10%): "
        "corrupt JPEG payloads (first: frame 0: "
    )
    assert out == ""  # no figures ("filtered 40%") for a replay that saw nothing
    assert "Traceback" not in err


def test_a_log_of_which_almost_no_frame_decodes_is_refused(lab, tmp_path, capsys) -> None:
    _, model = lab
    frames = list(drive(2, T0))[:20]
    # the documented threshold is 10%: 1 frame in 20 is below it, 3 in 20 above
    log = write_log(tmp_path / "corrupt.mcap", corrupt(frames, 1))
    code, out, err = run(capsys, [log], model)
    assert code == 1 and out == ""
    assert err.splitlines()[-1].startswith(
        f"streamplace: {log}: only 1 of the 20 frames replayed decode (a replay needs 10%): "
        "corrupt JPEG payloads (first: frame 1: "
    )
    log = write_log(tmp_path / "some.mcap", corrupt(frames, 3))
    code, out, err = run(capsys, [log], model)
    assert code == 0, err
    assert json.loads(out)["skipped"] == 17


# ---------------------------------------------------------------------- the image topic


def test_an_absent_image_topic_is_named(lab, capsys) -> None:
    log, model = lab
    code, _, err = run(capsys, [log], model, image_topic="/camera/other")
    assert code == 1
    assert one_line(err) == f"streamplace: {log}: no messages on the image topic /camera/other"


@pytest.mark.parametrize(("topic", "what"), [("/place/label", "label"), ("/robot/pose", "pose")])
def test_an_image_topic_that_is_another_frame_topic_is_named(
    lab, capsys, topic: str, what: str
) -> None:
    """Defect: --image-topic /place/label decoded labels as images, and the message named
    /camera/image, not the topic given."""
    log, model = lab
    code, out, err = run(capsys, [log], model, image_topic=topic)
    assert code == 2 and out == ""
    assert one_line(err) == (
        f"streamplace: --image-topic {topic}: that is the log's {what} topic, not a camera's "
        "(the camera of a log pack wrote is /camera/image)"
    )


def test_a_log_without_the_standard_image_topic_says_how_to_name_it(lab, tmp_path, capsys) -> None:
    _, model = lab
    src = write_log(tmp_path / "std.mcap", list(drive(2, T0))[:10])
    # the same frames on another camera topic: the standard one is then absent
    log = rewrite_log(
        src,
        tmp_path / "other-topic.mcap",
        topic=lambda t: "/camera/left" if t == IMAGE_TOPIC else t,
    )
    code, _, err = run(capsys, [log], model)
    assert code == 1
    assert one_line(err) == (
        f"streamplace: {log}: no messages on the image topic /camera/image; "
        "give its camera topic with --image-topic"
    )
    code, out, err = run(capsys, [log], model, image_topic="/camera/left")
    assert code == 0, err
    assert json.loads(out)["frames"] == 10
    assert len(ROUTE) > 10


# ---------------------------------------------------------------------- camera frames


def _jpeg(width: int, height: int) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".jpg", np.full((height, width, 3), 128, np.uint8))
    assert ok
    return buf.tobytes()


@pytest.mark.parametrize(("width", "height"), [(8, 8), (31, 24), (32, 23)])
def test_a_frame_smaller_than_the_tiny_image_is_refused_as_train_refuses_it(
    lab, tmp_path, capsys, width: int, height: int
) -> None:
    _, model = lab
    frames = list(drive(2, T0))[:20]
    frames[5] = frames[5]._replace(jpeg=_jpeg(width, height))
    log = write_log(tmp_path / "small.mcap", frames)
    code, out, err = run(capsys, [log], model)
    assert code != 0 and out == ""
    assert err.splitlines()[-1] == (
        f"streamplace: {log} frame 5: image is {width}x{height}, smaller than the 32x24 tiny "
        "image: not a camera frame (COLD's are 640x480)"
    )
    frames[5] = frames[5]._replace(jpeg=_jpeg(32, 24))  # the smallest camera frame is taken
    log = write_log(tmp_path / "smallest.mcap", frames)
    code, out, err = run(capsys, [log], model)
    assert code == 0, err
    assert json.loads(out)["frames"] == 20


# ---------------------------------------------------------------------- topics a frame needs


@pytest.mark.parametrize("kept", [{IMAGE_TOPIC}, {IMAGE_TOPIC, LABEL_TOPIC, "/robot/odom"}])
def test_a_log_without_poses_names_the_missing_topic(lab, tmp_path, capsys, kept) -> None:
    _, model = lab
    full = write_log(tmp_path / "full.mcap", list(drive(2, T0))[:20])
    log = rewrite_log(full, tmp_path / "some.mcap", keep=lambda topic: topic in kept)
    code, out, err = run(capsys, [log], model)
    assert code == 1 and out == ""
    assert one_line(err) == (
        f"streamplace: {log}: no messages on the pose topic {POSE_TOPIC}, so none of its 20 "
        f"images on {IMAGE_TOPIC} is a frame (a frame is an image and the map pose of its time)"
    )
    code, out, err = run(capsys, [full], model)  # the control: every topic
    assert code == 0 and json.loads(out)["frames"] == 20


def test_a_log_without_labels_replays_and_its_table_shows_no_truth(lab, tmp_path, capsys) -> None:
    """No ground truth: the table (not only --json) prints, with "-" where truth would be."""
    _, model = lab
    full = write_log(tmp_path / "full.mcap", list(drive(2, T0))[:20])
    log = rewrite_log(full, tmp_path / "unlabelled.mcap", keep=lambda t: t != LABEL_TOPIC)
    code = as_command(ReplayRequest((log,), model, progress=False))
    out, err = capsys.readouterr()
    assert code == 0 and "Traceback" not in err, err
    assert out.startswith("20 frames, 0 skipped")
    truth = [line.split() for line in out.splitlines() if line.strip().startswith("truth")]
    assert truth == [["truth", "-", "-"]]


def test_a_log_truncated_before_its_first_frame_says_so(lab, tmp_path, capsys) -> None:
    full, model = lab  # two drives: more than one chunk
    log = tmp_path / "cut.mcap"
    log.write_bytes(full.read_bytes()[:3000])  # inside the first chunk
    code, out, err = run(capsys, [log], model)
    assert code == 1 and out == ""
    line = one_line(err)
    assert line.startswith(f"streamplace: {log}: truncated log (") and line.endswith(
        "): no frame before the damage"
    )
    cut = tmp_path / "later.mcap"  # the control: damage after some frames replays them
    cut.write_bytes(full.read_bytes()[: full.stat().st_size * 2 // 3])
    code, out, err = run(capsys, [cut], model)
    assert code == 0 and 0 < json.loads(out)["frames"] < 2 * len(ROUTE), err


# ---------------------------------------------------------------------- labels against the metadata


def _train(log: Path, out: Path) -> tuple[int, str]:
    from click.testing import CliRunner

    from streamplace.cli import main

    args = ["train", str(log), "-o", str(out), "--epochs", "2,1", "--layers", "8,4"]
    result = CliRunner().invoke(main, [*args, "--no-fine-tune"])
    return result.exit_code, result.stderr


def _labelled(frames: list[FrameRecord], first: int, text: str) -> list[FrameRecord]:
    return [
        f._replace(label=PlaceLabel.parse(text)) if i < first else f for i, f in enumerate(frames)
    ]


def test_a_label_of_another_part_than_its_sequence_is_refused_by_replay_and_train(
    lab, tmp_path, capsys
) -> None:
    """pack refuses CR-B in a part A sequence of a COLD folder; a log holding it was edited."""
    _, model = lab
    frames = list(drive(2, T0))[:20]
    log = write_log(tmp_path / "parts.mcap", _labelled(frames, 3, "CR-B"))
    expected = f"{log}: frame 0 (t0.jpeg) is labelled CR-B, but its sequence {SEQUENCE} is part A"
    code, out, err = run(capsys, [log], model)
    assert code == 1 and out == "" and one_line(err) == f"streamplace: {expected}"
    code, err = _train(log, tmp_path / "model.safetensors")
    assert code == 1 and err.strip().splitlines()[-1].endswith(expected), err
    good = write_log(tmp_path / "good.mcap", frames)  # the control: labels of part A
    code, _, err = run(capsys, [good], model)
    assert code == 0, err


@pytest.mark.parametrize(
    ("stated", "frame", "label"),
    [(["PA-A", "TL-A"], 0, "CR-A"), (["1PO1-A", "CR-A"], 20, "KT-A")],
)
def test_a_label_set_its_frames_contradict_is_named_not_taken_for_another_lab(
    lab, tmp_path, capsys, stated: list[str], frame: int, label: str
) -> None:
    """Rooms none of the model's (refused before any frame, as "another lab?") or merely
    missing one: either way the label set is what was edited, and replay says so, as train
    does."""
    _, model = lab
    route = [0] * 10 + [1] * 10 + [2] * 5
    frames = list(drive(2, T0, route))
    full = write_log(tmp_path / "full.mcap", frames)

    def edited(name: str, doc: dict[str, str]) -> dict[str, str]:
        return {**doc, "label_set": json.dumps(stated)} if name == LOG_METADATA else doc

    log = rewrite_log(full, tmp_path / "edited.mcap", metadata=edited)
    expected = f"{log}: frame {frame} is labelled {label}, which the log's label set {stated}"
    expected += " does not hold"
    code, out, err = run(capsys, [log], model)
    assert code == 1 and out == "" and one_line(err) == f"streamplace: {expected}"
    code, err = _train(log, tmp_path / "model.safetensors")
    assert code == 1 and err.strip().splitlines()[-1].endswith(expected), err
    code, _, err = run(capsys, [full], model)  # the control: the label set pack wrote
    assert code == 0, err


def test_a_log_of_another_labs_rooms_is_still_asked_about(lab, tmp_path, capsys) -> None:
    """The control of the case above: a label set its frames agree with, of none of the
    model's rooms, is refused as a log of another lab."""
    _, model = lab
    frames = _labelled(list(drive(2, T0))[:20], 20, "TL-A")
    log = write_log(tmp_path / "other.mcap", frames)
    code, _, err = run(capsys, [log], model)
    assert code != 0 and one_line(err).endswith("was the model trained on another lab?")
