"""Strict JPEG decoding: a decoder warning is an error naming the source,
in pack's validation and in training; the tiny image stays what it was."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from builders import make_jpeg, synthetic_rows, write_sequence

from streamplace.classifier.features import tiny_from_gray, tiny_image
from streamplace.cli import run_pack
from streamplace.errors import DatasetError
from streamplace.jpeg import check_jpeg, decode_gray, decode_rgb, jpeg_size


def corrupt_entropy(jpeg: bytes) -> bytes:
    """Half the entropy-coded data cut away, every marker intact (SOI ... SOS ... EOI):
    OpenCV decodes it, with only libjpeg's 'premature end of data segment' on stderr."""
    sos = jpeg.index(b"\xff\xda")
    body = sos + 2 + int.from_bytes(jpeg[sos + 2 : sos + 4], "big")
    return jpeg[: body + (len(jpeg) - body) // 2] + b"\xff\xd9"


def test_the_damage_is_silent_to_opencv() -> None:
    """The premise: OpenCV returns an image for the damaged bytes."""
    bad = corrupt_entropy(make_jpeg(7))
    assert cv2.imdecode(np.frombuffer(bad, np.uint8), cv2.IMREAD_REDUCED_GRAYSCALE_8) is not None


def test_check_jpeg_refuses_corrupt_entropy_data() -> None:
    with pytest.raises(DatasetError, match=r"^std_cam/x\.jpeg: corrupt JPEG \(.*premature end"):
        check_jpeg(corrupt_entropy(make_jpeg(7)), "std_cam/x.jpeg")
    check_jpeg(make_jpeg(7), "fine.jpeg")  # a good one passes


def test_pack_refuses_corrupt_entropy_data(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(6))
    victim = sorted((seq / "std_cam").iterdir())[3]
    victim.write_bytes(corrupt_entropy(victim.read_bytes()))
    out = tmp_path / "o.mcap"
    assert run_pack([seq], out, progress=False) == 1
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1
    assert lines[0].startswith(f"streamplace: {victim}: corrupt JPEG")
    assert not out.exists()


@pytest.mark.parametrize("reduced", [True, False])
def test_training_decode_refuses_corrupt_entropy_data(reduced: bool) -> None:
    bad = corrupt_entropy(make_jpeg(3, (480, 640)))
    with pytest.raises(DatasetError, match=r"^a\.mcap frame 9: corrupt JPEG"):
        tiny_image(bad, source="a.mcap frame 9", reduced=reduced)


def _detailed_jpeg(seed: int) -> bytes:
    rng = np.random.default_rng(seed)
    base = cv2.resize(
        rng.integers(0, 256, (30, 40, 3), dtype=np.uint8), (640, 480), interpolation=cv2.INTER_CUBIC
    )
    noise = rng.normal(0, 12, base.shape)
    img = np.clip(base + noise, 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 85])
    assert ok
    return bytes(buf.tobytes())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tiny_image_matches_the_opencv_reduced_path(seed: int) -> None:
    """Within 0.5 grey levels on average of what OpenCV's 1/4 decode gave."""
    for jpeg in (make_jpeg(seed, (480, 640)), _detailed_jpeg(seed)):
        before = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_REDUCED_GRAYSCALE_4)
        old = tiny_from_gray(before)
        new = tiny_image(jpeg)
        assert new.shape == (24, 32) and new.dtype == np.float32
        assert float(np.abs(new - old).mean()) < 0.5


def test_decode_api() -> None:
    jpeg = make_jpeg(1, (480, 640))
    assert jpeg_size(jpeg) == (640, 480)
    assert decode_gray(jpeg, "j", scale=4).shape == (120, 160)
    assert decode_gray(jpeg, "j", scale=8).shape == (60, 80)
    assert decode_gray(jpeg, "j").shape == (480, 640)
    assert decode_rgb(jpeg, "j").shape == (480, 640, 3)
    with pytest.raises(ValueError, match="scale"):
        decode_gray(jpeg, "j", scale=3)
    for bad, message in [
        (b"", "empty JPEG"),
        (b"GIF89a", "not a JPEG file"),
        (jpeg[:100], "truncated JPEG"),
        (b"\xff\xd8" + b"\x00" * 40 + b"\xff\xd9", "corrupt JPEG"),
    ]:
        with pytest.raises(DatasetError, match=f"^src: {message}"):
            decode_gray(bad, "src", scale=2)
