"""``train`` on logs that are not what ``pack`` writes, or that make a poor model: a label
set that contradicts the frames' labels, frames smaller than the tiny image, a room of
one frame. Through the command line: exit code, the one line, and an existing model left
byte for byte when train refuses."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from builders import make_jpeg, rewrite_log, synthetic_rows, write_sequence
from click.testing import CliRunner, Result

from streamplace.classifier.modelfile import load_model
from streamplace.cli import main
from streamplace.cold import PlaceLabel, Pose
from streamplace.logs import LOG_METADATA, FrameRecord, SequenceMeta, create_log
from streamplace.logs.pack import SequenceClip, pack

T0 = 1_150_000_123_456_789_000
TINY = ["--layers", "8", "--epochs", "1", "--fine-tune-epochs", "1", "--quiet"]
#: An earlier model, which a refused train must leave alone.
KEEP = b"an earlier model, to be kept\n"


def log_of(tmp_path: Path, labels: tuple[str, ...], n: int = 12) -> Path:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(n, labels=labels))
    out = tmp_path / "run.mcap"
    pack([seq], out, progress=False)
    return out


def with_label_set(log: Path, out: Path, label_set: str) -> Path:
    """A copy of ``log`` whose metadata states ``label_set`` (the record's text)."""

    def stated(name: str, doc: dict[str, str]) -> dict[str, str]:
        return {**doc, "label_set": label_set} if name == LOG_METADATA else doc

    return rewrite_log(log, out, metadata=stated)


def train(tmp_path: Path, log: Path, *more: str) -> tuple[Result, Path]:
    model = tmp_path / "m.safetensors"
    return CliRunner().invoke(main, ["train", str(log), "-o", str(model), *TINY, *more]), model


def refused(tmp_path: Path, log: Path, *fragments: str) -> str:
    model = tmp_path / "m.safetensors"
    model.write_bytes(KEEP)
    result, _ = train(tmp_path, log, "--force")
    assert result.exit_code == 1, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("streamplace: ") and "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    assert model.read_bytes() == KEEP
    return lines[0]


# ---------------------------------------------------------------------------- label set


def test_a_frame_labelled_outside_the_label_set_is_refused(tmp_path: Path) -> None:
    """Defect: train took the frames' labels and never looked at the log's label set."""
    log = with_label_set(
        log_of(tmp_path, ("CR-A", "PA-A", "TL-A")),
        tmp_path / "x.mcap",
        json.dumps(["CR-A", "TL-A"]),
    )
    refused(tmp_path, log, "x.mcap: frame 4 is labelled PA-A", "label set ['CR-A', 'TL-A']")


def test_a_label_of_the_set_that_no_frame_has_is_refused(tmp_path: Path) -> None:
    log = with_label_set(
        log_of(tmp_path, ("CR-A", "PA-A")),
        tmp_path / "x.mcap",
        json.dumps(["CR-A", "KT-A", "PA-A"]),
    )
    refused(tmp_path, log, "x.mcap: the log's label set holds KT-A, but no frame is labelled")


@pytest.mark.parametrize("text", ["not json", '{"CR-A": 1}', "[1, 2]"])
def test_a_malformed_label_set_is_refused(tmp_path: Path, text: str) -> None:
    log = with_label_set(log_of(tmp_path, ("CR-A", "PA-A")), tmp_path / "x.mcap", text)
    refused(tmp_path, log, "x.mcap: the log's label set is not a list of labels")


# ---------------------------------------------------------------------------- frame size


def test_frames_smaller_than_the_tiny_image_are_refused(tmp_path: Path) -> None:
    """Defect: train enlarged a 16x12 frame (a log made elsewhere: pack refuses it) into a
    32x24 tiny image."""
    log = tmp_path / "small.mcap"
    meta = SequenceMeta("COLD", "freiburg", "seq1_cloudy1", "cloudy", "A", "test")
    frames = [
        FrameRecord(
            T0 + k * 204_000_000,
            make_jpeg(k, (12, 16) if k == 5 else (48, 64)),
            Pose(0.1 * k, 0.0, 0.0),
            PlaceLabel.parse("CR-A" if k < 6 else "PA-A"),
            f"t{k}.jpeg",
        )
        for k in range(12)
    ]
    with create_log(log) as writer:
        writer.add_sequence(meta, frames, [])
    refused(tmp_path, log, "small.mcap frame 5: image is 16x12, smaller than the 32x24")


# ---------------------------------------------------------------------- a room, a frame


def test_a_room_of_one_frame_is_said_once(tmp_path: Path) -> None:
    """Defect: a room with a single labelled frame became a class without a word."""
    log = log_of(tmp_path, ("CR-A",) * 11 + ("PA-A",))
    result, model = train(tmp_path, log)
    assert result.exit_code == 0, result.output
    notes = [line for line in result.stderr.splitlines() if line.startswith("streamplace:")]
    assert notes == [
        f"streamplace: note: {log}: room PA has a single labelled frame; it becomes a class "
        "all the same, learnt from that one view"
    ]
    assert load_model(model).labels == ("CR", "PA")


def test_the_note_names_the_log_that_holds_the_frame(tmp_path: Path) -> None:
    first = write_sequence(
        tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(8, labels=("CR-A", "TL-A"))
    )
    rows = synthetic_rows(8, t0_ns=T0 + 10**12, labels=("CR-A",) * 7 + ("PA-A",))
    second = write_sequence(tmp_path / "freiburg" / "seq2_cloudy1", rows)
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    pack([first], a, progress=False)
    pack([second], b, progress=False)
    model = tmp_path / "m.safetensors"
    result = CliRunner().invoke(main, ["train", str(a), str(b), "-o", str(model), *TINY])
    assert result.exit_code == 0, result.output
    notes = [line for line in result.stderr.splitlines() if line.startswith("streamplace:")]
    assert notes == [
        f"streamplace: note: {b}: room PA has a single labelled frame; it becomes a class "
        "all the same, learnt from that one view"
    ]


def test_rooms_of_two_frames_and_more_are_not_noted(tmp_path: Path) -> None:
    log = log_of(tmp_path, ("CR-A",) * 10 + ("PA-A",) * 2)
    result, _ = train(tmp_path, log)
    assert result.exit_code == 0, result.output
    assert "note:" not in result.stderr


# ------------------------------------------------------------------- the hostile pass


def test_a_copy_of_a_log_is_refused(tmp_path: Path) -> None:
    """Defect: a copy of a log (another file, so not "the same log given twice") was
    trained on twice over, every frame weighing double, without a word."""
    log = log_of(tmp_path, ("CR-A", "PA-A"))
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(log.read_bytes())
    model = tmp_path / "m.safetensors"
    model.write_bytes(KEEP)
    args = ["train", str(log), str(copy), "-o", str(model), "--force", *TINY]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 1, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == [
        f"streamplace: {copy}: frame 0 (freiburg/seq1_cloudy1 at {T0} ns) was read already, "
        f"as frame 0 of {log} (is one log a copy of the other?); a frame trained on twice "
        "weighs double"
    ]
    assert model.read_bytes() == KEEP


def test_two_clips_of_one_sequence_train_together(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(12))
    first, second = tmp_path / "a.mcap", tmp_path / "b.mcap"
    pack([seq], first, clip=SequenceClip(end=2.0), progress=False)
    pack([seq], second, clip=SequenceClip(start=2.0), progress=False)
    model = tmp_path / "m.safetensors"
    result = CliRunner().invoke(main, ["train", str(first), str(second), "-o", str(model), *TINY])
    assert result.exit_code == 0, result.output
    assert "read 12 labelled frames" in result.output
