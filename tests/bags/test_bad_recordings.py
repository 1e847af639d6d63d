"""Bad recordings, through the CLI: each is one ``streamplace:`` line naming the file (and
topic, message or line) and what is wrong, a non-zero exit, no traceback, no output file
(an existing one given with ``--force`` is left as it was) and the input untouched; each
beside a valid control that packs.

Decided here, per container: rosbags reads none past damage, so a cut-off ``.mcap`` (no
footer), ``.bag`` (no index) or ``.db3`` (malformed to sqlite3) is refused as it is opened,
naming the damaged file, inside a rosbag2 folder too; damage met while reading is refused
too. A ``ROOMS.csv`` none of whose intervals starts before the recording's end is refused
(Unix times for offsets); intervals past the end beside good ones are a note."""

from __future__ import annotations

import dataclasses
import hashlib
import re
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bagmaker import IMAGE, ODOM, POSE, RAW, STEP_NS, T0, Kind, drive_messages, write_bag
from click.testing import CliRunner, Result
from replaylab import ROUTE
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

from streamplace.cli import main
from streamplace.logs import iter_frames

#: ROOMS.csv of bagmaker's drive (ROUTE at 5 frames a second, 23.8 s); the last interval
#: ends past the recording's end, as a person writes it.
ROOMS_CSV = (
    "start_s,end_s,room\n0.0,6.0,CR-A\n6.0,11.0,1PO1-A\n11.0,15.0,CR-A\n"
    "15.0,20.0,KT-A\n20.0,30.0,CR-A\n"
)
#: The neither-COLD-nor-rosbag2 line, after the folder's name.
NEITHER = (
    ": neither a COLD sequence folder (named seq<N>_<cond><K>, holding "
    "localization/places.lst and std_cam/) nor a rosbag2 folder (metadata.yaml beside its "
    ".mcap or .db3 files)"
)
#: What an existing output holds before a refused ``pack --force`` over it.
KEPT = b"an earlier log, kept"

#: (topic, index on its topic, log time, message) -> (log time, message), or None: dropped.
Edit = Callable[[Any, str, int, int, Any], "tuple[int, Any] | None"]


def cli(*args: object) -> Result:
    return CliRunner().invoke(main, [str(a) for a in args])


def digest(path: Path) -> str:
    """The bytes of a file, or of every file under a folder (names too)."""
    h = hashlib.sha256()
    for p in sorted([path, *path.rglob("*")] if path.is_dir() else [path]):
        h.update(str(p.relative_to(path.parent)).encode())
        if p.is_file():
            h.update(p.read_bytes())
    return h.hexdigest()


def refused(tmp_path: Path, *args: object, code: int = 1, command: str = "pack") -> str:
    """Run ``command *args``: its one line (without ``streamplace: ``), after checking the
    exit code, that there is no traceback, that no output appeared and that the inputs
    (every path among ``args``) are untouched; ``pack`` is run a second time over an
    existing output with ``--force``, which must be left as it was and say the same."""
    inputs = [Path(str(a)) for a in args if Path(str(a)).exists()]
    before = [digest(p) for p in inputs]
    out = tmp_path / "refused.mcap"
    runs = [cli(command, *args)]
    if command == "pack":
        runs = [cli(command, *args, "-o", out)]
        assert not out.exists()
        out.write_bytes(KEPT)
        runs.append(cli(command, *args, "-o", out, "--force"))
        assert out.read_bytes() == KEPT
        out.unlink()
    lines = []
    for result in runs:
        assert result.exit_code == code, (result.exit_code, result.stdout, result.stderr)
        assert result.exception is None or isinstance(result.exception, SystemExit)
        assert "Traceback" not in result.stderr and result.stdout == ""
        said = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(said) == 1 and said[0].startswith("streamplace: "), result.stderr
        lines.append(said[0].removeprefix("streamplace: "))
    assert len(set(lines)) == 1, lines
    assert [digest(p) for p in inputs] == before
    assert not list(tmp_path.glob(".*.partial"))
    return lines[0]


def packs(tmp_path: Path, *args: object, frames: int = len(ROUTE)) -> Result:
    """The control: ``pack *args`` writes a log of ``frames`` frames."""
    out = tmp_path / "control.mcap"
    result = cli("pack", *args, "-o", out, "--force")
    assert result.exit_code == 0, result.stderr
    assert result.stdout.startswith(f"packed {frames} frames ("), result.stdout
    assert len(list(iter_frames(out))) == frames
    return result


@pytest.fixture
def rooms_csv(tmp_path: Path) -> Path:
    path = tmp_path / "ROOMS.csv"
    path.write_text(ROOMS_CSV)
    return path


def write_edited(path: Path, kind: Kind, edit: Edit, *, raw: bool = False) -> Path:
    """bagmaker's drive with each message passed through ``edit`` (a rosbag2 folder for
    ``mcap``/``sqlite3``, a ``.bag`` file for ``rosbag1``)."""
    ros1 = kind == "rosbag1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
    writer: Any = Writer1(path) if ros1 else Writer2(path, version=9, storage_plugin=plugin)
    serialize = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    with writer:
        conns: dict[str, Any] = {}
        counts: dict[str, int] = {}
        for topic, msgtype, t_ns, msg in drive_messages(ts, ros1, raw=raw):
            index = counts[topic] = counts.get(topic, -1) + 1
            edited = edit(ts, topic, index, t_ns, msg)
            if edited is None:
                continue
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(conns[topic], edited[0], serialize(edited[1], msgtype))
    return path


def on_frame(topic: str, number: int, change: Callable[[Any, int, Any], tuple[int, Any]]) -> Edit:
    """An edit of message ``number`` of ``topic`` only."""

    def edit(ts: Any, t: str, index: int, t_ns: int, msg: Any) -> tuple[int, Any]:
        return change(ts, t_ns, msg) if (t, index) == (topic, number) else (t_ns, msg)

    return edit


def write_split(folder: Path, kind: Kind, *, parts: int = 2) -> list[Path]:
    """bagmaker's drive as a split rosbag2 recording: ``parts`` numbered storage files, in
    time order, and one metadata.yaml listing them all (as ``ros2 bag record
    --max-bag-size`` leaves it; rosbags' writer does not split). Returns the files."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
    messages = list(drive_messages(ts, False))
    folder.mkdir()
    yaml = YAML(typ="safe")
    files: list[Path] = []
    metas: list[dict[str, Any]] = []
    for k in range(parts):
        part = folder.parent / f"{folder.name}.part{k}"
        with Writer2(part, version=9, storage_plugin=plugin) as writer:
            conns: dict[str, Any] = {}
            for topic, msgtype, t_ns, msg in messages[
                k * len(messages) // parts : (k + 1) * len(messages) // parts
            ]:
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
                writer.write(conns[topic], t_ns, ts.serialize_cdr(msg, msgtype))
        storage = next(p for p in part.iterdir() if p.name != "metadata.yaml")
        files.append(storage.rename(folder / f"{folder.name}_{k}{storage.suffix}"))
        metas.append(yaml.load((part / "metadata.yaml").read_text())["rosbag2_bagfile_information"])
        shutil.rmtree(part)
    merged = dict(metas[0])
    topics: dict[str, dict[str, Any]] = {}
    for meta in metas:
        for entry in meta["topics_with_message_count"]:
            name = entry["topic_metadata"]["name"]
            if name in topics:
                topics[name]["message_count"] += entry["message_count"]
            else:
                topics[name] = entry
    start = metas[0]["starting_time"]["nanoseconds_since_epoch"]
    end = max(
        m["starting_time"]["nanoseconds_since_epoch"] + m["duration"]["nanoseconds"] for m in metas
    )
    merged.update(
        relative_file_paths=[f.name for f in files],
        files=[{**m["files"][0], "path": f.name} for f, m in zip(files, metas, strict=True)],
        topics_with_message_count=list(topics.values()),
        message_count=sum(m["message_count"] for m in metas),
        duration={"nanoseconds": end - start},
    )
    with (folder / "metadata.yaml").open("w") as f:
        yaml.dump({"rosbag2_bagfile_information": merged}, f)
    return files


def storage_file(folder: Path) -> Path:
    return next(p for p in folder.iterdir() if p.suffix in (".mcap", ".db3"))


# --- 1. a folder that is no recording -----------------------------------------------------


@pytest.mark.parametrize("holds", ["nothing", "an mcap", "cold sequences", "other"])
def test_a_folder_neither_cold_nor_rosbag2_says_what_each_needs(tmp_path: Path, holds: str) -> None:
    """pack reads COLD sequence folders and rosbag2 folders: a folder that is neither says
    what each needs, and what it holds when that tells what was meant (a folder of ROS 1
    .bag files is one recording: tests/bags/test_direct.py)."""
    folder = tmp_path / "drive"
    folder.mkdir()
    hint = {
        "nothing": "; it is empty",
        "an mcap": (
            f"; it holds {folder / 'drive_0.mcap'} but no metadata.yaml: give that file, or "
            "recreate metadata.yaml with `ros2 bag reindex`"
        ),
        "cold sequences": (
            f"; it holds COLD sequence folders: give those (e.g. {folder / 'part_a/seq1_cloudy1'})"
        ),
        "other": "",
    }[holds]
    if holds == "an mcap":
        write_bag(tmp_path / "whole", "mcap")
        shutil.move(storage_file(tmp_path / "whole"), folder / "drive_0.mcap")
    elif holds == "cold sequences":
        (folder / "part_a" / "seq1_cloudy1").mkdir(parents=True)
    elif holds == "other":
        (folder / "notes.txt").write_text("a drive\n")
    expected = f"{folder}{NEITHER}{hint}"
    assert refused(tmp_path, folder) == expected
    rooms = tmp_path / "ROOMS.csv"
    rooms.write_text(ROOMS_CSV)
    assert refused(tmp_path, folder, "--labels", rooms) == expected
    # info reads no COLD folder: it says what a rosbag2 folder needs, and what it holds
    info_hint = "" if holds == "cold sequences" else hint
    assert refused(tmp_path, folder, command="info") == (
        f"{folder}: is a folder, not a rosbag2 recording (metadata.yaml beside its .mcap or "
        f".db3 files){info_hint}"
    )
    if holds == "an mcap":  # the control: the file itself packs
        packs(tmp_path, folder / "drive_0.mcap")


def test_a_folder_shaped_as_cold_keeps_colds_own_line(tmp_path: Path) -> None:
    cold = tmp_path / "seq1_cloudy1"
    cold.mkdir()
    assert refused(tmp_path, cold) == f"{cold}: no localization/places.lst in this sequence folder"
    flagged = refused(tmp_path, cold, "--labels", tmp_path / "R.csv", code=2)
    assert flagged == f"{cold}: a COLD folder; --labels apply to a recording only"
    packs(tmp_path, write_bag(tmp_path / "rosbag2", "mcap"))  # the control


# --- 2. a split recording -----------------------------------------------------------------


@pytest.mark.parametrize("kind", ["mcap", "sqlite3"])
def test_a_split_recording_packs_whole_and_is_refused_without_one_of_its_files(
    tmp_path: Path, rooms_csv: Path, kind: Kind
) -> None:
    folder = tmp_path / "split"
    files = write_split(folder, kind)
    assert len(files) == 2
    whole = write_bag(tmp_path / "whole", kind)
    packs(tmp_path, folder, "--labels", rooms_csv)
    split_frames = [
        (f.log_time_ns, f.jpeg, f.label) for f in iter_frames(tmp_path / "control.mcap")
    ]
    packs(tmp_path, whole, "--labels", rooms_csv)
    assert split_frames == [
        (f.log_time_ns, f.jpeg, f.label) for f in iter_frames(tmp_path / "control.mcap")
    ]
    for gone in files:
        kept = gone.with_name(gone.name + ".away")
        gone.rename(kept)
        assert refused(tmp_path, folder, "--labels", rooms_csv) == (
            f"{gone}: missing: {folder / 'metadata.yaml'} lists it among the recording's 2 "
            "files (a split recording is read only whole)"
        )
        assert refused(tmp_path, folder, command="info").startswith(f"{gone}: missing: ")
        kept.rename(gone)


def test_a_storage_file_its_metadata_does_not_list_is_said(tmp_path: Path) -> None:
    folder = write_bag(tmp_path / "drive", "mcap")
    stray = folder / "drive_1.mcap"
    shutil.copy(storage_file(folder), stray)
    result = packs(tmp_path, folder)
    assert result.stderr.splitlines() == [
        f"streamplace: note: {stray}: not listed in {folder / 'metadata.yaml'}: not read "
        "(`ros2 bag reindex` rewrites metadata.yaml from the files present)"
    ]


def test_split_files_listed_out_of_time_order_are_refused(tmp_path: Path) -> None:
    folder = tmp_path / "split"
    write_split(folder, "mcap")
    yaml = YAML(typ="safe")
    meta = yaml.load((folder / "metadata.yaml").read_text())
    packs(tmp_path, folder)  # the control: in order
    meta["rosbag2_bagfile_information"]["relative_file_paths"].reverse()
    with (folder / "metadata.yaml").open("w") as f:
        yaml.dump(meta, f)
    line = refused(tmp_path, folder)
    assert re.fullmatch(
        rf"{re.escape(str(folder))}: /\S+ message \d+: its log time runs backwards, "
        r"\d+\.\d{3} s before the message read before it: the folder's files, read one after "
        r"another in the order its metadata.yaml lists them, overlap in time or are listed "
        r"out of order",
        line,
    ), line


# --- 3. files cut short or damaged --------------------------------------------------------


def cut(path: Path, fraction: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])


MCAP_CUT = (
    ": cut short or damaged: the MCAP file has no valid footer and index, which rosbags needs "
    "(File end magic is invalid); `mcap recover` copies out what it holds"
)
DB3_DAMAGED = (
    ": damaged or cut short: sqlite3 cannot read the database (database disk image is "
    "malformed); sqlite3's `.recover` copies out what it holds"
)


@pytest.mark.parametrize("fraction", [0.5, 0.99])
def test_a_cut_mcap_is_refused_naming_the_file_in_its_folder_or_bare(
    tmp_path: Path, fraction: float
) -> None:
    folder = write_bag(tmp_path / "drive", "mcap")
    bare = tmp_path / "bare.mcap"
    shutil.copy(storage_file(folder), bare)
    packs(tmp_path, folder)
    packs(tmp_path, bare)
    inside = storage_file(folder)
    cut(inside, fraction)
    cut(bare, fraction)
    assert refused(tmp_path, folder) == f"{inside}{MCAP_CUT}"
    assert refused(tmp_path, bare) == f"{bare}{MCAP_CUT}"
    assert refused(tmp_path, folder, command="info") == f"{inside}{MCAP_CUT}"


@pytest.mark.parametrize("fraction", [0.5, 0.99])
def test_a_cut_bag_is_refused(tmp_path: Path, rooms_csv: Path, fraction: float) -> None:
    bag = write_bag(tmp_path / "drive.bag", "rosbag1")
    packs(tmp_path, bag, "--labels", rooms_csv)
    cut(bag, fraction)
    line = refused(tmp_path, bag, "--labels", rooms_csv)
    assert line.startswith(f"{bag}: cut short or damaged: the bag's index at its end cannot be ")
    assert line.endswith("; `rosbag reindex` rebuilds it")


def test_one_damaged_bag_of_several_is_named(tmp_path: Path) -> None:
    first = write_bag(tmp_path / "a.bag", "rosbag1")
    second = write_bag(tmp_path / "b.bag", "rosbag1", route=ROUTE[:10], seed=3)
    cut(second, 0.5)
    packs(tmp_path, first)
    assert refused(tmp_path, first, second).startswith(f"{second}: cut short or damaged: ")


@pytest.mark.parametrize("fraction", [0.5, 0.99])
def test_a_cut_db3_is_refused(tmp_path: Path, fraction: float) -> None:
    folder = write_bag(tmp_path / "drive", "sqlite3")
    bare = tmp_path / "bare.db3"
    shutil.copy(storage_file(folder), bare)
    packs(tmp_path, folder)
    packs(tmp_path, bare)
    inside = storage_file(folder)
    cut(inside, fraction)
    cut(bare, fraction)
    assert refused(tmp_path, folder) == f"{inside}{DB3_DAMAGED}"
    assert refused(tmp_path, bare) == f"{bare}{DB3_DAMAGED}"
    assert refused(tmp_path, folder, command="info") == f"{inside}{DB3_DAMAGED}"


@pytest.mark.parametrize("where", [0.1, 0.3, 0.5, 0.7, 0.9])
def test_a_db3_with_a_page_overwritten_is_refused(tmp_path: Path, where: float) -> None:
    """Where sqlite3 finds the damage depends on the page: a page of the table (as it is
    opened, or as it is read) or of a message's data (whose picture then does not decode);
    refused in one line each way."""
    folder = write_bag(tmp_path / "drive", "sqlite3")
    db3 = storage_file(folder)
    data = bytearray(db3.read_bytes())
    page = int(len(data) * where) // 4096 * 4096
    data[page : page + 4096] = b"\x55" * 4096
    db3.write_bytes(bytes(data))
    line = refused(tmp_path, folder)
    assert (
        line == f"{db3}{DB3_DAMAGED}"
        or re.fullmatch(rf"{re.escape(str(db3))}: damaged after \d+ readable messages .+", line)
        or re.fullmatch(rf"{re.escape(str(folder))}: {IMAGE} (message|frame) \d+.*: .+", line)
    ), line


def test_damage_met_while_reading_is_refused_naming_what_was_read(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "drive.bag", "rosbag1")
    data = bytearray(bag.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 4096] = b"\x55" * 4096  # a chunk in the middle; the index intact
    bag.write_bytes(bytes(data))
    line = refused(tmp_path, bag)
    assert re.fullmatch(
        rf"{re.escape(str(bag))}: damaged after \d+ readable messages \(.+\): rosbags reads "
        "no further",
        line,
    ), line


def test_empty_files_are_said_to_be_empty(tmp_path: Path) -> None:
    for name in ("drive.bag", "drive.db3"):
        empty = tmp_path / name
        empty.write_bytes(b"")
        assert refused(tmp_path, empty) == f"{empty}: an empty file, not a recording"


def test_only_rosbags_opening_reads_as_an_unreadable_recording(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A failure of streamplace's own code after rosbags opened the recording is not said
    to be a damaged recording, and the reader opened is closed."""
    from rosbags.highlevel import AnyReader

    from streamplace.bags.recording import Recording
    from streamplace.bags.recording_checks import open_recording

    bag = write_bag(tmp_path / "drive-mcap", "mcap")
    closed: list[bool] = []
    close = AnyReader.close

    def counted(self: Any) -> None:
        closed.append(True)
        close(self)

    def broken(self: Any) -> None:
        raise ZeroDivisionError("a bug of ours")

    monkeypatch.setattr(AnyReader, "close", counted)
    monkeypatch.setattr(Recording, "_topics", broken)
    with pytest.raises(ZeroDivisionError, match="a bug of ours"):
        open_recording([bag])
    assert closed == [True]


# --- 4 and 5. images that are not read ----------------------------------------------------


def test_an_image_of_an_unknown_encoding_names_the_recording_topic_and_message(
    tmp_path: Path,
) -> None:
    packs(tmp_path, write_bag(tmp_path / "good", "mcap", raw=True))
    yuv = on_frame(RAW, 7, lambda ts, t, m: (t, dataclasses.replace(m, encoding="yuv422")))
    bag = write_edited(tmp_path / "yuv", "mcap", yuv, raw=True)
    line = refused(tmp_path, bag)
    assert line.startswith(f"{bag}: {RAW} message 7: raw image encoding 'yuv422' is not read ")
    assert "rgb8" in line and "bayer_rggb8" in line


def _data(data: bytes) -> Callable[[Any, int, Any], tuple[int, Any]]:
    return lambda ts, t, m: (t, dataclasses.replace(m, data=np.frombuffer(data, np.uint8)))


def _corrupt(jpeg: bytes) -> bytes:
    out = bytearray(jpeg)
    out[len(out) // 2 : len(out) // 2 + 64] = b"\x00" * 64
    return bytes(out)


@pytest.mark.parametrize("kind", ["mcap", "rosbag1"])
def test_an_image_that_does_not_decode_is_refused_naming_the_frame(
    tmp_path: Path, kind: Kind
) -> None:
    suffix = ".bag" if kind == "rosbag1" else ""

    def edited(name: str, change: Callable[[bytes], bytes]) -> Path:
        def edit(ts: Any, t_ns: int, msg: Any) -> tuple[int, Any]:
            return _data(change(bytes(msg.data)))(ts, t_ns, msg)

        return write_edited(tmp_path / f"{name}{suffix}", kind, on_frame(IMAGE, 7, edit))

    garbage = edited("garbage", lambda b: b"not a picture at all" * 8)
    assert refused(tmp_path, garbage) == (
        f"{garbage}: {IMAGE} message 7: not a JPEG or PNG image (format says 'jpeg'; first "
        "bytes 6e 6f 74 20 61 20 70 69 of 160)"
    )
    truncated = edited("truncated", lambda b: b[: len(b) // 2])
    assert refused(tmp_path, truncated) == (
        f"{truncated}: {IMAGE} frame 7 (at 1.400 s): truncated JPEG (no EOI marker)"
    )
    corrupt = edited("corrupt", _corrupt)
    assert refused(tmp_path, corrupt).startswith(
        f"{corrupt}: {IMAGE} frame 7 (at 1.400 s): corrupt JPEG ("
    )
    # the controls: a frame outside the window is not packed, so not checked
    packs(tmp_path, truncated, "--start", "1.5", frames=len(ROUTE) - 8)
    packs(tmp_path, corrupt, "--end", "1.3", frames=7)


# --- 6. times that run backwards ----------------------------------------------------------


def _stamp_back(ts: Any, t_ns: int, msg: Any) -> tuple[int, Any]:
    stamp = dataclasses.replace(msg.header.stamp, sec=msg.header.stamp.sec - 5)
    return t_ns, dataclasses.replace(msg, header=dataclasses.replace(msg.header, stamp=stamp))


@pytest.mark.parametrize("kind", ["mcap", "rosbag1"])
def test_header_stamps_that_run_backwards_are_refused_with_header_times(
    tmp_path: Path, kind: Kind
) -> None:
    path = tmp_path / ("back.bag" if kind == "rosbag1" else "back")
    bag = write_edited(path, kind, on_frame(IMAGE, 7, _stamp_back))
    packs(tmp_path, bag)  # the control: log times, which run forwards
    packs(tmp_path, write_bag(tmp_path / f"good{path.suffix}", kind), "--time", "header")
    back, previous = T0 + 7 * STEP_NS - 5 * 10**9, T0 + 6 * STEP_NS
    assert refused(tmp_path, bag, "--time", "header") == (
        f"{bag}: {IMAGE} message 7: frame 7 at {back} ns runs backwards from frame 6 at "
        f"{previous} ns (header times)"
    )


@pytest.mark.parametrize("kind", ["mcap", "rosbag1"])
def test_a_log_time_out_of_order_is_read_where_it_puts_the_message(
    tmp_path: Path, kind: Kind
) -> None:
    """rosbags reads one file's messages sorted by log time: a frame written with an early
    log time is read first, and the recording starts with it (times never run backwards)."""
    path = tmp_path / ("early.bag" if kind == "rosbag1" else "early")
    early = T0 + 7 * STEP_NS - 5 * 10**9
    bag = write_edited(path, kind, on_frame(IMAGE, 7, lambda ts, t, m: (early, m)))
    packs(tmp_path, bag)
    times = [f.log_time_ns for f in iter_frames(tmp_path / "control.mcap")]
    assert times == sorted(times) and times[0] == early and T0 + 7 * STEP_NS not in times


# --- 7. a window that holds no frame ------------------------------------------------------


@pytest.mark.parametrize("kind", ["mcap", "sqlite3", "rosbag1"])
def test_a_window_past_the_end_says_the_recordings_span(tmp_path: Path, kind: Kind) -> None:
    bag = write_bag(tmp_path / ("drive.bag" if kind == "rosbag1" else "drive"), kind)
    assert refused(tmp_path, bag, "--start", "1000", code=2) == (
        f"{bag}: the window --start 1000 s holds no frame: the recording spans 23.8 s "
        "(seconds from its first message)"
    )
    packs(tmp_path, bag, "--start", "23.8", frames=1)  # the control: the last frame


def test_a_window_that_holds_no_frame_says_where_the_frames_are(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "drive", "mcap")
    tail = "(seconds from the recording's first message; it spans 23.8 s)"
    assert refused(tmp_path, bag, "--start", "20.05", "--end", "20.1", code=2) == (
        f"{bag}: the window --start 20.05 s to --end 20.1 s holds no frame: the frames on "
        f"{IMAGE} nearest it are at 20.000 s and 20.200 s {tail}"
    )
    assert refused(tmp_path, bag, "--start", "1000", "--time", "header", code=2) == (
        f"{bag}: the window --start 1000 s holds no frame: its 120 frames on {IMAGE} are at "
        f"0.000 s to 23.800 s {tail}"
    )


def test_a_window_in_the_library_names_its_fields(tmp_path: Path) -> None:
    """Called as a library, the window's refusal names the fields (``start``, ``end``) the
    command line shows as flags."""
    from streamplace.bags.importer import ImportConfig, import_recording
    from streamplace.errors import UsageError

    bag = write_bag(tmp_path / "drive", "mcap")
    out = tmp_path / "out.mcap"
    with pytest.raises(UsageError) as past:
        import_recording([bag], out, ImportConfig(start=1000))
    assert past.value.fields == ("start",)
    assert str(past.value).startswith(f"{bag}: the window start 1000 s holds no frame: ")
    with pytest.raises(UsageError) as between:
        import_recording([bag], out, ImportConfig(start=20.05, end=20.1))
    assert between.value.fields == ("start", "end")
    assert str(between.value).startswith(
        f"{bag}: the window start 20.05 s to end 20.1 s holds no frame: "
    )
    assert not out.exists()


def test_a_window_counts_only_the_frames_it_packs(tmp_path: Path, rooms_csv: Path) -> None:
    bag = write_bag(tmp_path / "drive", "mcap")
    result = packs(tmp_path, bag, "--start", "20", "--end", "20.1", frames=1)
    assert result.stdout.startswith("packed 1 frames (0 labelled; ")
    result = packs(
        tmp_path, bag, "--labels", rooms_csv, "--start", "10", "--max-frames", "3", frames=3
    )
    assert result.stdout.startswith("packed 3 frames (3 labelled; ")

    def no_pose(ts: Any, topic: str, index: int, t_ns: int, msg: Any) -> tuple[int, Any] | None:
        """No pose and no odometry before 1.9 s: frames 0 to 9 have none."""
        return None if topic in (POSE, ODOM) and t_ns < T0 + 1_900_000_000 else (t_ns, msg)

    sparse = write_edited(tmp_path / "sparse", "mcap", no_pose)
    result = packs(tmp_path, sparse, "--start", "1", frames=len(ROUTE) - 5)
    assert "warning: 5 frames have no pose or odometry within 1 s" in result.stderr


# --- 8. label files -----------------------------------------------------------------------


def test_a_bad_rooms_file_is_one_line_naming_its_line(tmp_path: Path, rooms_csv: Path) -> None:
    bag = write_bag(tmp_path / "drive", "mcap")
    packs(tmp_path, bag, "--labels", rooms_csv)
    bad = tmp_path / "bad.csv"
    bad.write_text("start_s,end_s,room\n0,6,CR-A\n6,x,KT-A\n")
    assert refused(tmp_path, bag, "--labels", bad).startswith(f"{bad}:3: end_s 'x' is not a number")
    absent = tmp_path / "absent.csv"
    assert refused(tmp_path, bag, "--labels", absent) == (
        f"{absent}: cannot open rooms file: No such file or directory"
    )


def test_a_rooms_file_in_unix_times_is_refused_naming_the_recordings_span(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "drive", "mcap")
    unix = tmp_path / "unix.csv"
    unix.write_text(
        "# the drive\nstart_s,end_s,room\n\n1700000000,1700000006,CR-A\n"
        "1700000006,1700000030,KT-A\n"
    )
    assert refused(tmp_path, bag, "--labels", unix) == (
        f"{unix}:4: every interval starts after the end of {bag}, which spans 23.8 s: "
        "ROOMS.csv counts seconds from the recording's first message; these look like Unix "
        "times: its first message is at Unix time 1700000000.000"
    )
    other = tmp_path / "other.csv"
    other.write_text("start_s,end_s,room\n100,200,CR-A\n")
    assert refused(tmp_path, bag, "--labels", other) == (
        f"{other}:2: every interval starts after the end of {bag}, which spans 23.8 s: "
        "ROOMS.csv counts seconds from the recording's first message"
    )


def test_intervals_past_the_end_beside_good_ones_are_a_note(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "drive", "mcap")
    late = tmp_path / "late.csv"
    late.write_text("start_s,end_s,room\n0,6,CR-A\n6,20,KT-A\n30,40,CR-A\n50,60,KT-A\n")
    result = packs(tmp_path, bag, "--labels", late)
    assert result.stdout.startswith("packed 120 frames (100 labelled; ")
    assert result.stderr.splitlines() == [
        f"streamplace: note: {late}:4: 2 interval(s) from here on start after the end of "
        f"{bag} (23.8 s from its first message): they label no frame"
    ]
