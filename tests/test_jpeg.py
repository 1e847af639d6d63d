"""Strict JPEG decoding (streamplace.jpeg): a decoder warning is an error naming the source."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from builders import (
    corrupt_entropy,
    make_jpeg,
)

from streamplace.errors import DatasetError
from streamplace.jpeg import check_jpeg, decode_gray, decode_rgb, jpeg_size


def test_the_damage_is_silent_to_opencv() -> None:
    """The premise: OpenCV returns an image for the damaged bytes."""
    bad = corrupt_entropy(make_jpeg(7))
    assert cv2.imdecode(np.frombuffer(bad, np.uint8), cv2.IMREAD_REDUCED_GRAYSCALE_8) is not None


def test_check_jpeg_refuses_corrupt_entropy_data() -> None:
    with pytest.raises(DatasetError, match=r"^std_cam/x\.jpeg: corrupt JPEG \(.*premature end"):
        check_jpeg(corrupt_entropy(make_jpeg(7)), "std_cam/x.jpeg")
    check_jpeg(make_jpeg(7), "fine.jpeg")  # a good one passes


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
