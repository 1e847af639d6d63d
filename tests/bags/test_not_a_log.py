"""A robot's recording given where only a streamplace log is read (evaluate, info
--recover...): one line saying what it is and how to pack it, never "no frames"; replay and
train read it directly."""

from __future__ import annotations

from pathlib import Path

import pytest
from bagmaker import write_bag
from click.testing import CliRunner, Result
from test_foxglove import drive, write_mcap

from streamplace.cli import main


def cli(*args: object) -> Result:
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, str]]:
    root = tmp_path_factory.mktemp("recordings")
    rosbag2 = write_bag(root / "drive-mcap", "mcap", route=[0] * 20)
    sqlite = write_bag(root / "drive-sqlite3", "sqlite3", route=[0] * 20)
    return {
        "rosbag2 folder": (rosbag2, "a rosbag2 recording"),
        "rosbag2 mcap": (next(rosbag2.glob("*.mcap")), "an MCAP of another tool (profile ros2)"),
        "sqlite3": (next(sqlite.glob("*.db3")), "a rosbag2 sqlite3 recording"),
        "ros1": (write_bag(root / "drive.bag", "rosbag1", route=[0] * 20), "a ROS 1 bag"),
        "foxglove": (
            write_mcap(root / "other.mcap", drive()),
            "an MCAP of another tool (written by a recorder 1.0)",
        ),
    }


@pytest.mark.parametrize("kind", ["rosbag2 folder", "rosbag2 mcap", "sqlite3", "ros1", "foxglove"])
@pytest.mark.parametrize("command", ["evaluate"])
def test_a_recording_is_named_and_the_pack_command_given(
    recordings: dict[str, tuple[Path, str]], tmp_path: Path, kind: str, command: str
) -> None:
    path, what = recordings[kind]
    args: list[object] = {
        "evaluate": ["evaluate", path, path, "-o", tmp_path / "report"],
    }[command]
    result = cli(*args)
    assert result.exit_code == 1, result.output
    lines = result.stderr.strip().splitlines()
    assert lines[-1] == (
        f"streamplace: {path}: {what}, not a streamplace log: pack it first "
        f"(streamplace pack {path} [--labels ROOMS.csv] -o LOG.mcap)"
    ), result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize("kind", ["rosbag2 folder", "rosbag2 mcap", "sqlite3", "ros1", "foxglove"])
def test_replay_and_train_read_each_kind_directly(
    recordings: dict[str, tuple[Path, str]], tmp_path: Path, kind: str
) -> None:
    path, _ = recordings[kind]
    extra = ["--image-topic", "/front_cam/jpeg"] if kind == "foxglove" else []
    trained = cli("train", path, *extra, "-o", tmp_path / "m.safetensors", "--quiet")
    assert trained.exit_code == 1
    assert trained.stderr.strip().splitlines()[-1] == (
        f"streamplace: {path}: no labelled frames to train on"  # read, and unlabelled
    ), trained.stderr
    replayed = cli("replay", path, *extra, "--model", tmp_path / "absent.safetensors")
    assert replayed.exit_code != 0
    assert "pack it first" not in replayed.stderr and "absent.safetensors" in replayed.stderr


def test_control_the_packed_recording_is_read(
    recordings: dict[str, tuple[Path, str]], tmp_path: Path
) -> None:
    path, _ = recordings["ros1"]
    log = tmp_path / "drive.mcap"
    assert cli("pack", path, "-o", log).exit_code == 0
    info = cli("info", log)
    assert info.exit_code == 0 and "frames:    20" in info.stdout
