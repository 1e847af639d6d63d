"""The MCAP log's integrity (summary CRC, recovery), and the small defects of
``info`` and ``pack`` input. Each test names the defect it covers."""

from __future__ import annotations

import json
import os
import threading
import warnings
from pathlib import Path

import pytest
from builders import synthetic_rows, write_sequence
from click.testing import CliRunner
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from processes import HANG

from streamplace.cli import InfoRequest, PackRequest, main, run_info, run_pack
from streamplace.cold import open_sequence, read_odometry
from streamplace.errors import (
    DatasetError,
    RecordingError,
    StreamplaceWarning,
    TruncatedLogError,
    UsageError,
)
from streamplace.logs import (
    IMAGE_TOPIC,
    LABEL_TOPIC,
    MCAP_MAGIC,
    Recovery,
    check_log,
    iter_frames,
    read_metadata,
)
from streamplace.logs.pack import SequenceClip, pack


def lines_of(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.strip()]


def one_line(err: str, *fragments: str) -> str:
    lines = lines_of(err)
    assert len(lines) == 1, err
    assert lines[0].startswith("streamplace: ") and "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


# ------------------------------------------------------------- summary section and CRC


def flip_in_summary(log: Path, out: Path) -> Path:
    """The 'm' of the last '/camera/image' (the summary's copy of the channel) made 'M'."""
    data = bytearray(log.read_bytes())
    at = data.rindex(b"/camera/image") + 3
    data[at] = ord("M")
    out.write_bytes(bytes(data))
    return out


def test_flipped_summary_bit_is_noticed_and_read_around(
    small_sequence: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Defect: a flipped bit in the summary gave 'frames: 0' and a topic '/caMera/image'."""
    log = tmp_path / "good.mcap"
    pack([small_sequence], log, progress=False)
    bad = flip_in_summary(log, tmp_path / "bad.mcap")
    assert run_info(InfoRequest(bad, as_json=True)) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["frames"] == 12
    assert {t["topic"] for t in doc["topics"]} >= {"/camera/image", "/place/label"}
    assert "/caMera/image" not in captured.out
    one_line(captured.err, "note:", "summary section does not match", "data section")
    # training reads the same frames (it said "no labelled frames" before)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StreamplaceWarning)
        frames = list(iter_frames(bad))
    assert [f.label.text for f in frames if f.label] == [
        f.label.text for f in open_sequence(small_sequence).frames()
    ]


def test_flipped_metadata_byte_is_refused(small_sequence: Path, tmp_path: Path) -> None:
    """Found by the fuzzer: a metadata record (outside chunks) changed silently."""
    log = tmp_path / "good.mcap"
    pack([small_sequence], log, progress=False)
    data = bytearray(log.read_bytes())
    data[data.index(b"streamplace.log")] = ord("r")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(Exception, match="corrupt MCAP log") as info:
        read_metadata(bad)
    assert str(bad) in str(info.value)


# ------------------------------------------------------------------- info --recover


def one_message_per_chunk(
    seq: Path, log: Path, monkeypatch: pytest.MonkeyPatch
) -> list[tuple[int, list[Message], dict[int, str]]]:
    """Pack with every message in its own chunk; return each chunk's offset and messages."""
    import streamplace.logs.writer as writer

    monkeypatch.setattr(writer, "_CHUNK_SIZE", 1)
    pack([seq], log, progress=False)
    out = []
    with log.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {cid: ch.topic for cid, ch in summary.channels.items()}
        for index in summary.chunk_indexes:
            f.seek(index.chunk_start_offset + 9)
            from mcap.data_stream import ReadDataStream

            chunk = Chunk.read(ReadDataStream(f))
            messages = [r for r in breakup_chunk(chunk) if isinstance(r, Message)]
            out.append((index.chunk_start_offset, messages, topics))
    return out


def test_recover_passes_a_bad_chunk_and_counts_only_whole_frames(
    small_sequence: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Defects: info --recover counted a half-recovered frame, and stopped at the first bad
    chunk although later chunks were intact."""
    log = tmp_path / "fine.mcap"
    chunks = one_message_per_chunk(small_sequence, log, monkeypatch)
    # the chunk holding frame 5's label
    at = next(
        offset
        for offset, msgs, topics in chunks
        if any(topics[m.channel_id] == LABEL_TOPIC and m.sequence == 5 for m in msgs)
    )
    data = bytearray(log.read_bytes())
    data[at + 60 : at + 70] = b"\xee" * 10  # inside its compressed records
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    assert run_info(InfoRequest(bad, recover=True, as_json=True)) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames"] == 11  # frame 5 lost its label: not counted, the rest all read
    assert sum(doc["labels"].values()) == 11
    assert doc["partial_frames"] == 1
    assert len(doc["skipped"]) == 1 and "chunk at byte" in doc["skipped"][0]
    assert doc["stopped"] is None
    assert run_info(InfoRequest(bad, recover=True)) == 0
    out = capsys.readouterr().out
    assert "skipped:   1 damaged part(s)" in out and "partial:   1 frame(s)" in out
    counts = {t["topic"]: t["messages"] for t in doc["topics"]}
    assert counts[IMAGE_TOPIC] == 12


def test_a_cut_log_raises_the_truncation_error_and_recovery_reads_on(
    small_sequence: Path, tmp_path: Path
) -> None:
    """A log cut short (no footer, or not even the whole header magic) is a
    TruncatedLogError, which Recovery reads on from; other damage is not."""
    log = tmp_path / "fine.mcap"
    pack([small_sequence], log, progress=False)
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) - 100])
    with pytest.raises(TruncatedLogError, match="no footer"):
        check_log(cut)
    recovery = Recovery(cut)
    assert len(list(recovery.messages())) > 0
    assert recovery.skipped == []  # only the summary and footer were cut off
    head = tmp_path / "head.mcap"
    head.write_bytes(MCAP_MAGIC[:3])
    with pytest.raises(TruncatedLogError, match="no header"):
        check_log(head)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap log at all")
    with pytest.raises(RecordingError, match="bad magic") as caught:
        check_log(junk)
    assert not isinstance(caught.value, TruncatedLogError)


def test_recovery_of_a_missing_log_says_so_whatever_its_path(tmp_path: Path) -> None:
    """Defect: Recovery read on from any error whose text held "truncated", such as a
    missing log under a folder of that name."""
    missing = tmp_path / "truncated" / "log.mcap"
    with pytest.raises(RecordingError, match="no such log file") as caught:
        list(Recovery(missing).messages())
    assert not isinstance(caught.value, TruncatedLogError)


# ------------------------------------------------------------------- FIFO, /dev/zero


def test_info_on_a_fifo_does_not_hang(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Defect: info on a FIFO with no writer hung."""
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    result: list[int] = []
    worker = threading.Thread(
        target=lambda: result.append(run_info(InfoRequest(fifo))), daemon=True
    )
    worker.start()
    worker.join(timeout=HANG)  # a hang guard: a correct info returns at once
    if worker.is_alive():  # unblock the reader so the test process can end
        with open(fifo, "wb"):
            pass
        worker.join()
        pytest.fail("info blocked on a FIFO")
    assert result == [1]
    one_line(capsys.readouterr().err, str(fifo), "not a regular file")


def test_info_on_dev_zero(capsys: pytest.CaptureFixture[str]) -> None:
    """Defect: /dev/zero was called an empty file."""
    assert run_info(InfoRequest(Path("/dev/zero"))) == 1
    line = one_line(capsys.readouterr().err, "/dev/zero", "not a regular file")
    assert "empty" not in line


# --------------------------------------------------------------- non-finite numbers


def test_pack_start_nan_is_an_option_error(small_sequence: Path, tmp_path: Path) -> None:
    """Defect: pack --start nan packed everything."""
    out = tmp_path / "o.mcap"
    for option in (["--start", "nan"], ["--end", "inf"], ["--start", "-1"]):
        result = CliRunner().invoke(main, ["pack", str(small_sequence), "-o", str(out), *option])
        assert result.exit_code == 2, result.output
        assert "Invalid value" in result.output and "Traceback" not in result.output
    assert not out.exists()
    with pytest.raises(UsageError, match="not a finite number"):
        SequenceClip(start=float("nan"))


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e999"])
def test_non_finite_odometry_is_refused(tmp_path: Path, value: str) -> None:
    """Defect: NaN or inf values in odom.tdf were written into the log."""
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(4))
    odom = seq / "odom_scans" / "odom.tdf"
    odom.parent.mkdir()
    fields = ["ODOMETRY", "0", "0", "1150000123", "0", "3", "0", "0", "1.0", "2.0", "0", "0.5"]
    good = " ".join(fields)
    fields[9] = value
    odom.write_text(good + "\n" + " ".join(fields) + "\n")
    with pytest.raises(DatasetError, match=r"odom\.tdf:2: odometry pose is not finite"):
        list(read_odometry(odom))
    with pytest.raises(DatasetError, match="not finite"):
        pack([seq], tmp_path / "o.mcap", progress=False)
    assert not (tmp_path / "o.mcap").exists()


def test_non_finite_image_name_is_refused(tmp_path: Path) -> None:
    """Non-finite numbers in image names: a coordinate of 400 digits is inf as a float."""
    rows = synthetic_rows(3)
    name, label = rows[1]
    huge = name.replace("_x", "_x" + "9" * 400, 1)
    rows[1] = (huge, label)
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", rows, images=False)
    with pytest.raises(DatasetError, match=r"places\.lst:2: .*image name is not finite"):
        list(open_sequence(seq).frames())


# ------------------------------------------------------------------------- parts


def official(tmp_path: Path, part_folder: str, labels: tuple[str, ...]) -> Path:
    return write_sequence(
        tmp_path / "cold-freiburg" / part_folder / "seq3_cloudy1",
        synthetic_rows(4, labels=labels),
    )


def test_part_in_folder_name_is_checked_against_labels(tmp_path: Path) -> None:
    """Defect: a part_b folder whose labels are all -A was recorded as part B."""
    seq = official(tmp_path, "part_b", ("CR-A", "PA-A"))
    with pytest.raises(DatasetError, match="part_b but places.lst labels say part A"):
        open_sequence(seq)
    assert open_sequence(official(tmp_path / "ok", "part_b", ("CR-B",))).info.part == "B"


def test_part_c_is_refused(tmp_path: Path) -> None:
    """Defect: a part_c folder was accepted."""
    seq = official(tmp_path, "part_c", ("CR-C",))
    with pytest.raises(DatasetError, match="COLD labs have parts A and B"):
        open_sequence(seq)


def test_a_label_of_another_part_later_in_the_file(tmp_path: Path) -> None:
    seq = write_sequence(
        tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(6, labels=("CR-A", "PA-B"))
    )
    with pytest.raises(DatasetError, match="labelled PA-B, but the sequence is part A"):
        list(open_sequence(seq).frames())


# --------------------------------------------------------------------- places.lst


def test_non_utf8_byte_is_reported_on_its_line(tmp_path: Path) -> None:
    """Defect: a non-UTF-8 byte on line 3 of places.lst was reported as line 1."""
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(5))
    places = seq / "localization" / "places.lst"
    lines = places.read_bytes().split(b"\n")
    lines[2] = lines[2].replace(b"CR-A", b"CR-\xe9")
    places.write_bytes(b"\n".join(lines))
    with pytest.raises(DatasetError, match=r"places\.lst:3: not UTF-8 text"):
        list(open_sequence(seq).frames())


# ------------------------------------------------------- output resolving to an input


def test_pack_output_that_is_an_input_is_refused(
    small_sequence: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Defect: pack SEQ -o SEQ/localization/places.lst --force destroyed the input."""
    places = small_sequence / "localization" / "places.lst"
    before = places.read_bytes()
    assert run_pack(PackRequest((small_sequence,), places, force=True, progress=False)) == 2
    one_line(capsys.readouterr().err, "the output is also an input")
    assert places.read_bytes() == before
    image = sorted((small_sequence / "std_cam").iterdir())[0]
    image_bytes = image.read_bytes()
    assert run_pack(PackRequest((small_sequence,), image, force=True, progress=False)) == 2
    one_line(capsys.readouterr().err, "among the input images")
    assert image.read_bytes() == image_bytes
    # through another name for the same file (a hard link)
    alias = small_sequence.parent / "alias.lst"
    os.link(places, alias)
    assert run_pack(PackRequest((small_sequence,), alias, force=True, progress=False)) == 2
    one_line(capsys.readouterr().err, "the output is also an input")
    assert places.read_bytes() == before


def test_unlabelled_frames_of_a_complete_log_are_counted(tmp_path: Path) -> None:
    from builders import make_jpeg

    from streamplace.cold import PlaceLabel, Pose
    from streamplace.logs import FrameRecord, SequenceMeta, create_log
    from streamplace.logs.info import summarize

    log = tmp_path / "mixed.mcap"
    meta = SequenceMeta("COLD", "freiburg", "seq1_cloudy1", "cloudy", "A", "here")
    records = [
        FrameRecord(
            1_000_000_000 * (k + 1),
            make_jpeg(k),
            Pose(0.0, 0.0, 0.0),
            PlaceLabel.parse("CR-A") if k % 2 else None,
            f"f{k}.jpeg",
        )
        for k in range(6)
    ]
    with create_log(log) as writer:
        writer.add_sequence(meta, records, ())
    summary = summarize(log)
    assert (summary.frames, summary.labels, summary.partial_frames) == (6, {"CR-A": 3}, 0)
