"""``streamplace train`` and ``streamplace filters`` on a small MCAP log built here."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from streamplace.classifier.modelfile import load_model
from streamplace.classifier.trainingset import expand_logs, read_training_set
from streamplace.cli import TrainRequest, run_filters, run_train
from streamplace.cli.classifier import FiltersRequest, filters_command, train_command
from streamplace.cold import PlaceLabel, Pose
from streamplace.logs import (
    FrameRecord,
    SequenceMeta,
    create_log,
)

ROOMS = ("CR-A", "1PO1-A", "KT-A")
T0 = 1_150_000_123_456_789_000
FAST = {"layers": (16, 8), "epochs": (2, 2), "fine_tune_epochs": 5}


def room_jpeg(room: int, i: int, rng: np.random.Generator) -> bytes:
    """A 160x120 JPEG whose layout depends on the room (stripes), plus noise."""
    yy, xx = np.mgrid[0:120, 0:160]
    base = 128 + 90 * np.sin((xx * (room + 1) + yy * (2 - room)) / 12.0)
    img = np.clip(base + rng.normal(0, 20, base.shape) + 5 * (i % 3), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", np.dstack([img] * 3), [cv2.IMWRITE_JPEG_QUALITY, 85])
    assert ok
    return bytes(buf.tobytes())


def records(n: int, seed: int, t0: int):
    rng = np.random.default_rng(seed)
    for i in range(n):
        room = (3 * i) // n
        t = t0 + i * 204_000_000
        yield FrameRecord(
            t,
            room_jpeg(room, i, rng),
            Pose(0.1 * i, 0.0, 0.0),
            PlaceLabel.parse(ROOMS[room]),
            f"t{i}.jpeg",
        )


def make_log(path: Path, n: int = 60, seed: int = 0, unlabelled: int = 0) -> Path:
    meta = SequenceMeta("COLD twin", "saarbruecken", "seq1_cloudy1", "cloudy", "A", "test")
    with create_log(path) as writer:
        writer.add_sequence(meta, records(n, seed, T0), [])
        # Frames with an image and a pose but no /place/label (e.g. a log from elsewhere).
        start = T0 + (n + 10) * 204_000_000
        bare = SequenceMeta("COLD twin", "saarbruecken", "seq2_cloudy1", "cloudy", "A", "test")
        writer.add_sequence(
            bare,
            [
                FrameRecord(
                    start + k * 204_000_000,
                    room_jpeg(0, k, np.random.default_rng(k)),
                    Pose(0, 0, 0),
                    None,
                    f"u{k}.jpeg",
                )
                for k in range(unlabelled)
            ],
            [],
        )
    return path


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    return make_log(tmp_path_factory.mktemp("logs") / "run.mcap", unlabelled=3)


def test_reads_tiny_images_of_labelled_frames_and_counts_the_rest(log):
    data = read_training_set([log])
    assert data.pixels.shape == (60, 768)
    assert data.pixels.dtype == np.float32
    assert data.skipped == 3
    assert set(data.rooms) == {"CR", "1PO1", "KT"}
    assert data.sequences[0] == "saarbruecken/seq1_cloudy1"
    assert data.pixels.min() >= 0 and data.pixels.max() <= 255


@pytest.mark.slow
def test_train_writes_a_model_that_loads_and_classifies(tmp_path, log, capsys):
    out = tmp_path / "model.safetensors"
    assert run_train(TrainRequest((log,), out, seed=3, progress=False, **FAST)) == 0
    err = capsys.readouterr().err
    assert "60 labelled frames of 3 rooms" in err and "skipped 3" in err
    model = load_model(out, expected_labels=["1PO1", "CR", "KT"])
    assert model.dbn.config.layers == (16, 8)
    assert model.dbn.config.epochs == (2, 2)
    assert model.dbn.config.seed == 3
    data = read_training_set([log])
    p = model.posterior(data.pixels)
    assert p.shape == (60, 3)
    assert not [p for p in tmp_path.iterdir() if p.name != "model.safetensors"]


@pytest.mark.slow
def test_same_seed_same_model_bytes(tmp_path, log):
    a, b = tmp_path / "a.safetensors", tmp_path / "b.safetensors"
    assert run_train(TrainRequest((log,), a, normalization="zca", progress=False, **FAST)) == 0
    assert run_train(TrainRequest((log,), b, normalization="zca", progress=False, **FAST)) == 0
    assert a.read_bytes() == b.read_bytes()
    assert load_model(a).dbn.config.normalization == "zca"


def test_refuses_existing_output_unless_forced(tmp_path, log, capsys):
    out = tmp_path / "model.safetensors"
    out.write_bytes(b"keep me")
    assert run_train(TrainRequest((log,), out, progress=False, **FAST)) == 2
    assert f"streamplace: {out}: output exists" in capsys.readouterr().err
    assert out.read_bytes() == b"keep me"
    assert run_train(TrainRequest((log,), out, force=True, progress=False, **FAST)) == 0
    load_model(out)


@pytest.mark.slow
def test_cli_trains_and_draws_filters(tmp_path, log):
    out = tmp_path / "m.safetensors"
    runner = CliRunner()
    result = runner.invoke(
        train_command,
        [str(log), "-o", str(out), "--layers", "16,8", "--epochs", "2,2", "--seed", "1", "--quiet"],
    )
    assert result.exit_code == 0, result.output
    png = tmp_path / "filters.png"
    result = runner.invoke(filters_command, [str(out), "-o", str(png), "--scale", "1"])
    assert result.exit_code == 0, result.output
    image = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
    assert image is not None
    # 16 filters of 24x32 in a grid: at least one tile, at most the 16 tiles plus padding
    assert image.shape[0] >= 24 and image.shape[1] >= 32
    assert image.shape[0] * image.shape[1] >= 16 * 24 * 32
    assert image.std() > 0


@pytest.mark.parametrize(
    ("args", "code", "fragment"),
    [
        (["--epochs", "2"], 2, "--epochs gives 1 count(s) for 2 layer(s)"),
        (["--layers", "16,x"], 2, "--layers"),
    ],
)
def test_bad_options_exit_non_zero_without_traceback(tmp_path, log, args, code, fragment):
    out = tmp_path / "m.safetensors"
    result = CliRunner().invoke(train_command, [str(log), "-o", str(out), "--quiet", *args])
    assert result.exit_code == code
    assert fragment in result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def test_missing_or_bad_log_names_the_file(tmp_path):
    missing = tmp_path / "absent.mcap"
    result = CliRunner().invoke(train_command, [str(missing), "-o", str(tmp_path / "m"), "--quiet"])
    assert result.exit_code != 0
    assert str(missing) in result.output and "Traceback" not in result.output
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    result = CliRunner().invoke(train_command, [str(junk), "-o", str(tmp_path / "m"), "--quiet"])
    assert result.exit_code != 0
    assert str(junk) in result.output and "Traceback" not in result.output


def test_single_room_log_is_refused(tmp_path, capsys):
    meta = SequenceMeta("COLD twin", "lab", "seq1_cloudy1", "cloudy", "A", "test")
    path = tmp_path / "one.mcap"
    with create_log(path) as writer:
        rng = np.random.default_rng(0)
        writer.add_sequence(
            meta,
            (
                FrameRecord(
                    T0 + i * 10**8,
                    room_jpeg(0, i, rng),
                    Pose(0, 0, 0),
                    PlaceLabel.parse("CR-A"),
                    "x",
                )
                for i in range(5)
            ),
            [],
        )
    assert run_train(TrainRequest((path,), tmp_path / "m", progress=False, **FAST)) != 0
    assert "need at least two rooms" in capsys.readouterr().err


def test_folders_expand_to_their_logs(tmp_path):
    make_log(tmp_path / "b.mcap", n=6)
    make_log(tmp_path / "a.mcap", n=6, seed=1)
    assert [p.name for p in expand_logs([tmp_path])] == ["a.mcap", "b.mcap"]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(Exception, match="holds no .mcap logs"):
        expand_logs([empty])


def test_filters_on_bad_model_files_exit_non_zero_naming_the_file(tmp_path):
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(np.random.default_rng(1).bytes(1000))
    cut = tmp_path / "cut.safetensors"
    cut.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{")
    for bad in (junk, cut, tmp_path / "absent.safetensors"):
        result = CliRunner().invoke(filters_command, [str(bad), "-o", str(tmp_path / "f.png")])
        assert result.exit_code == 1
        assert f"streamplace: {bad}:" in result.output
        assert "Traceback" not in result.output
        assert run_filters(FiltersRequest(bad, tmp_path / "f2.png")) == 1
