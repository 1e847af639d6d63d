"""The pack and info commands: output, exit codes and one-line errors for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from builders import (
    make_jpeg,
    synthetic_rows,
    write_sequence,
)
from click.testing import CliRunner

from streamplace.cli import InfoRequest, PackRequest, main, run_info, run_pack


def one_line_error(captured: str, *fragments: str) -> None:
    lines = [line for line in captured.splitlines() if line.strip()]
    assert len(lines) == 1, captured
    assert lines[0].startswith("streamplace: ")
    assert "Traceback" not in captured
    for fragment in fragments:
        assert fragment in lines[0]


@pytest.fixture
def packed(small_sequence: Path, tmp_path: Path) -> Path:
    log = tmp_path / "small.mcap"
    assert run_pack(PackRequest((small_sequence,), log, progress=False)) == 0
    return log


def test_pack_then_info(packed: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_info(InfoRequest(packed)) == 0
    out = capsys.readouterr().out
    assert "frames:    12" in out
    assert "/camera/image" in out
    assert "CR-A" in out
    assert "gaps:      1" in out


def test_info_json(packed: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_info(InfoRequest(packed, as_json=True)) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames"] == 12
    assert doc["labels"] == {"CR-A": 6, "PA-A": 6}
    assert doc["frame_rate_hz"] == pytest.approx(1 / 0.204013, rel=1e-4)
    assert len(doc["gaps"]) == 1
    assert doc["gaps"][0]["after_frame"] == 5
    assert doc["gaps"][0]["seconds"] == pytest.approx(60.204013, abs=1e-6)
    assert doc["duration_s"] == pytest.approx(11 * 0.204013 + 60, abs=1e-6)
    counts = {t["topic"]: t["messages"] for t in doc["topics"]}
    assert counts["/camera/image"] == 12
    assert {m["name"] for m in doc["metadata"]} == {"streamplace.log", "streamplace.sequence"}


def test_click_entry_point(small_sequence: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    log = tmp_path / "via-click.mcap"
    result = runner.invoke(main, ["pack", str(small_sequence), "-o", str(log), "--max-frames", "4"])
    assert result.exit_code == 0, result.output
    assert "packed 4 frames of 1 sequence(s)" in result.output
    result = runner.invoke(main, ["info", str(log), "--json"])
    assert result.exit_code == 0
    assert json.loads(result.output)["frames"] == 4


def test_missing_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "freiburg" / "seq9_cloudy1"
    assert run_pack(PackRequest((missing,), tmp_path / "o.mcap", progress=False)) == 1
    one_line_error(capsys.readouterr().err, str(missing), "no such sequence folder")


def test_bad_places_line(
    small_sequence: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    places = small_sequence / "localization" / "places.lst"
    lines = places.read_text().splitlines()
    lines[6] = lines[6].replace("_y", "_q")
    places.write_text("\n".join(lines) + "\n")
    assert run_pack(PackRequest((small_sequence,), tmp_path / "o.mcap", progress=False)) == 1
    one_line_error(capsys.readouterr().err, f"{places}:7:", "not a COLD image name")
    assert not (tmp_path / "o.mcap").exists()


def test_missing_image_and_skip(
    small_sequence: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    victim = sorted((small_sequence / "std_cam").iterdir())[2]
    victim.unlink()
    out = tmp_path / "o.mcap"
    assert run_pack(PackRequest((small_sequence,), out, progress=False)) == 1
    one_line_error(capsys.readouterr().err, str(victim), "missing")
    assert run_pack(PackRequest((small_sequence,), out, skip_missing=True, progress=False)) == 0
    captured = capsys.readouterr()
    assert "packed 11 frames" in captured.out
    assert "skipped 1 missing image(s)" in captured.err


def _zero_width(jpeg: bytes) -> bytes:
    at = jpeg.index(b"\xff\xc0")  # SOF0: FF C0, length, precision, height, width
    return jpeg[: at + 7] + b"\x00\x00" + jpeg[at + 9 :]


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda b: b[: len(b) // 2], "truncated JPEG (no EOI marker)"),
        (lambda b: b"GIF89a" + b[6:], "not a JPEG file"),
        (lambda b: b[:2] + b"\x00" * (len(b) - 4) + b[-2:], "corrupt JPEG (no marker at byte 2)"),
        (lambda b: b[:200] + b"\x00" * 200 + b[400:], "corrupt JPEG"),  # a damaged header
        (_zero_width, "unreadable JPEG"),  # well-formed segments, but a 0-pixel-wide frame
    ],
)
def test_unreadable_jpeg(
    small_sequence: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], damage, message: str
) -> None:
    victim = sorted((small_sequence / "std_cam").iterdir())[7]
    victim.write_bytes(damage(victim.read_bytes()))
    assert run_pack(PackRequest((small_sequence,), tmp_path / "o.mcap", progress=False)) == 1
    one_line_error(capsys.readouterr().err, str(victim), message)


def test_existing_output_refused_unless_force(
    packed: Path, small_sequence: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = packed.read_bytes()
    assert run_pack(PackRequest((small_sequence,), packed, progress=False)) == 2
    one_line_error(capsys.readouterr().err, str(packed), "output exists; pass --force")
    assert packed.read_bytes() == before
    assert (
        run_pack(PackRequest((small_sequence,), packed, max_frames=2, force=True, progress=False))
        == 0
    )
    assert packed.read_bytes() != before


def test_info_on_truncated_log(
    packed: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(packed.read_bytes()[: packed.stat().st_size * 2 // 3])
    assert run_info(InfoRequest(cut)) == 1
    one_line_error(capsys.readouterr().err, str(cut), "truncated MCAP log", "--recover")


def test_info_recover_reports_complete_chunks(
    small_sequence: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Enough frames of poorly compressible JPEGs for several 1 MiB chunks.
    rows = synthetic_rows(400)
    seq = write_sequence(tmp_path / "saarbruecken" / "seq1_cloudy1", rows, images=False)
    (seq / "std_cam").mkdir()
    for i, (name, _) in enumerate(rows):
        (seq / "std_cam" / name).write_bytes(make_jpeg(i, shape=(240, 320)))
    full = tmp_path / "full.mcap"
    assert run_pack(PackRequest((seq,), full, progress=False)) == 0
    capsys.readouterr()
    cut = tmp_path / "cut.mcap"
    data = full.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.8)])
    assert run_info(InfoRequest(cut, recover=True, as_json=True)) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["complete"] is False
    assert doc["stopped"]
    assert 0 < doc["frames"] < 400
    # A frame's image and label may straddle the cut chunk boundary: at most one differs.
    labelled = doc["labels"]["CR-A"] + doc["labels"].get("PA-A", 0)
    assert 0 <= doc["frames"] - labelled <= 1


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "empty file, not an MCAP log"),
        (b"\x89MCA", "truncated MCAP log"),
        (b"hello, this is not mcap at all", "not an MCAP log (bad magic)"),
    ],
)
def test_info_on_garbage(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes, message: str
) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    assert run_info(InfoRequest(bad)) == 1
    one_line_error(capsys.readouterr().err, str(bad), message)


def test_info_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_info(InfoRequest(tmp_path / "none.mcap")) == 1
    one_line_error(capsys.readouterr().err, "none.mcap", "no such log file")


def test_info_corrupt_chunk(
    packed: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = bytearray(packed.read_bytes())
    mid = len(data) // 3
    data[mid : mid + 64] = b"\x00" * 64  # inside the compressed chunk
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    assert run_info(InfoRequest(bad)) == 1
    one_line_error(capsys.readouterr().err, str(bad), "corrupt MCAP log")


def _corrupt_zstd_frame(log: Path, out: Path) -> Path:
    data = bytearray(log.read_bytes())
    at = data.index(b"\x28\xb5\x2f\xfd")  # the zstd frame magic of the first chunk
    data[at + 4 : at + 18] = b"\xff" * 14
    out.write_bytes(bytes(data))
    return out


def test_corrupt_compressed_chunk(packed: Path, tmp_path: Path, capsys) -> None:
    bad = _corrupt_zstd_frame(packed, tmp_path / "zstd.mcap")
    assert run_info(InfoRequest(bad)) == 1
    one_line_error(capsys.readouterr().err, str(bad), "corrupt MCAP log")
    assert run_info(InfoRequest(bad, recover=True, as_json=True)) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames"] == 0  # the only chunk is lost ...
    assert "ZstdError" in " ".join(doc["skipped"])  # ... and passed over, not the end
    assert doc["stopped"] is None


def test_recover_on_a_complete_log_is_a_full_summary(packed: Path, capsys) -> None:
    assert run_info(InfoRequest(packed, recover=True, as_json=True)) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["complete"] is True
    assert doc["frames"] == 12
    assert doc["metadata"]


def test_recover_refuses_what_is_not_a_log(tmp_path: Path, capsys) -> None:
    assert run_info(InfoRequest(tmp_path, recover=True)) == 1
    one_line_error(capsys.readouterr().err, str(tmp_path), "is a folder")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    assert run_info(InfoRequest(junk, recover=True)) == 1
    one_line_error(capsys.readouterr().err, str(junk), "not an MCAP log")


def test_unwritable_or_folder_output(small_sequence: Path, tmp_path: Path, capsys) -> None:
    target = tmp_path / "ro" / "out.mcap"
    target.parent.mkdir()
    target.parent.chmod(0o500)
    try:
        code = run_pack(PackRequest((small_sequence,), target, progress=False))
        if code == 0:  # root ignores permission bits; use a path that cannot hold files
            target.unlink()
            code = run_pack(
                PackRequest((small_sequence,), Path("/proc/streamplace.mcap"), progress=False)
            )
            one_line_error(capsys.readouterr().err, "/proc/streamplace.mcap", "cannot write")
        else:
            one_line_error(capsys.readouterr().err, str(target), "cannot write")
        assert code == 2
    finally:
        target.parent.chmod(0o700)
    folder = tmp_path / "adir"
    folder.mkdir()
    assert run_pack(PackRequest((small_sequence,), folder, force=True, progress=False)) == 2
    one_line_error(capsys.readouterr().err, str(folder), "is a folder")
