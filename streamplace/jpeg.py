"""Strict JPEG checking and decoding, shared by pack's validation, training and replay.

libjpeg decodes a damaged file with only a warning on stderr ("Corrupt JPEG data: premature
end of data segment") that names no file, and returns an image with grey blocks in it.
Here every such warning is an error: decoding goes through ``simplejpeg`` with
``strict=True`` (libjpeg-turbo, which turns the warning into a ``ValueError``), and every
failure is one :class:`~streamplace.errors.DatasetError` line that names the source (a file,
or a log and frame).

- :func:`check_jpeg`: raise unless the bytes are a complete JPEG that decodes without a
  warning (at 1/8 scale: the entropy-coded data is still read in full, the inverse DCT is
  not);
- :func:`decode_gray`: the luma plane at 1/``scale`` (1, 2, 4 or 8), strictly;
- :func:`decode_rgb`: the full colour image, strictly;
- :func:`jpeg_size`: width and height from the frame header, without decoding;
- :func:`check_frame_size`: raise unless the image is big enough to be a camera frame.

Frame sizes. COLD's camera gives 640x480 (Ullah et al. 2007), but the classifier sees
only the 32x24 tiny image, the area average of the frame (thesis §5.2). So:

- a frame smaller than 32x24 on either side is refused: its tiny image would be made by
  enlarging it, pixels the camera never saw, and no COLD camera writes such a frame;
- any frame at least 32x24 is accepted without a word, whatever its size or shape: its
  tiny image is a true area average, a lower-resolution camera (or the 64x48 frames the
  tests build) gives a usable one, and a note on every such frame or sequence would say
  nothing a person can act on. The twin renders COLD's 640x480.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import simplejpeg
from numpy.typing import NDArray

from streamplace.errors import DatasetError

#: The smallest frame accepted: the classifier's tiny image (thesis §5.2, 32x24).
MIN_FRAME_WIDTH, MIN_FRAME_HEIGHT = 32, 24

#: The scale-downs libjpeg decodes in the DCT domain.
SCALES: tuple[int, ...] = (1, 2, 4, 8)

#: Start-of-frame markers (SOF0-SOF15 but DHT C4, JPG C8 and DAC CC, which share the range).
_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def jpeg_size(data: bytes) -> tuple[int, int] | None:
    """Width and height from a JPEG's frame header, or None when the headers are malformed,
    hold no frame header or give a zero size. Reads only the segments before the first scan."""
    headers = _walk_headers(data)
    return headers if isinstance(headers, tuple) and min(headers) > 0 else None


def check_jpeg(data: bytes, source: Path | str) -> None:
    """Raise :class:`DatasetError` naming ``source`` unless ``data`` is a complete JPEG
    that decodes without any warning.

    Cheapest checks first: the SOI and EOI markers, the marker segments up to the first scan
    (a frame header, each segment's length inside the file), then a strict decode at 1/8
    scale, which still reads every entropy-coded byte.
    """
    size = _checked_size(data, source)
    _decode(data, source, "GRAY", _reduced(size, 8))


def check_frame_size(data: bytes, source: Path | str) -> tuple[int, int]:
    """The (width, height) of the JPEG ``data``; :class:`DatasetError` naming ``source``
    when its headers are malformed or it is smaller than :data:`MIN_FRAME_WIDTH` x
    :data:`MIN_FRAME_HEIGHT` (see the module's notes on frame sizes)."""
    width, height = _checked_size(data, source)
    if width < MIN_FRAME_WIDTH or height < MIN_FRAME_HEIGHT:
        raise DatasetError(
            f"{_shown(source)}: image is {width}x{height}, smaller than the "
            f"{MIN_FRAME_WIDTH}x{MIN_FRAME_HEIGHT} tiny image: not a camera frame "
            "(COLD's are 640x480)"
        )
    return width, height


def decode_gray(data: bytes, source: Path | str, *, scale: int = 1) -> NDArray[np.uint8]:
    """The luma plane of a JPEG decoded at 1/``scale`` (1, 2, 4 or 8; libjpeg's scaled
    inverse DCT, sizes rounded up), shape (H, W), strictly: any decoder warning is a
    :class:`DatasetError` naming ``source``."""
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {SCALES}, got {scale}")
    size = _checked_size(data, source)
    image = _decode(data, source, "GRAY", _reduced(size, scale))
    return np.ascontiguousarray(image.reshape(image.shape[0], image.shape[1]))


def decode_rgb(data: bytes, source: Path | str) -> NDArray[np.uint8]:
    """The full-size (H, W, 3) RGB image of a JPEG, strictly (see :func:`decode_gray`)."""
    size = _checked_size(data, source)
    return _decode(data, source, "RGB", _reduced(size, 1))


# ---------------------------------------------------------------------- internals


def _checked_size(data: bytes, source: Path | str) -> tuple[int, int]:
    if len(data) == 0:
        raise DatasetError(f"{_shown(source)}: empty JPEG (0 bytes)")
    if not data.startswith(b"\xff\xd8"):
        raise DatasetError(f"{_shown(source)}: not a JPEG file (no SOI marker)")
    if not data.rstrip(b"\x00").endswith(b"\xff\xd9"):
        raise DatasetError(f"{_shown(source)}: truncated JPEG (no EOI marker)")
    headers = _walk_headers(data)
    if isinstance(headers, str):
        raise DatasetError(f"{_shown(source)}: corrupt JPEG ({headers})")
    if headers[0] == 0 or headers[1] == 0:
        raise DatasetError(
            f"{_shown(source)}: unreadable JPEG (its frame header gives a size of "
            f"{headers[0]}x{headers[1]})"
        )
    return headers


def _reduced(size: tuple[int, int], scale: int) -> tuple[int, int]:
    """The (min_height, min_width) that make libjpeg pick exactly 1/``scale``."""
    width, height = size
    return -(-height // scale), -(-width // scale)


def _decode(
    data: bytes, source: Path | str, colorspace: str, minimum: tuple[int, int]
) -> NDArray[np.uint8]:
    try:
        image = simplejpeg.decode_jpeg(
            data,
            colorspace=colorspace,
            min_height=minimum[0],
            min_width=minimum[1],
            strict=True,
        )
    except (ValueError, RuntimeError, OverflowError, MemoryError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise DatasetError(f"{_shown(source)}: corrupt JPEG ({reason})") from None
    out: NDArray[np.uint8] = np.asarray(image, dtype=np.uint8)
    return out


def _walk_headers(data: bytes) -> tuple[int, int] | str:
    """(width, height) of the frame header when the segments from SOI to the first scan
    are well formed, else what is wrong with them."""
    if len(data) < 4 or data[0] != 0xFF or data[1] != 0xD8:
        return "no SOI marker"
    at = 2
    size: tuple[int, int] | None = None
    while True:
        if at + 4 > len(data):
            return "the file ends inside its headers"
        if data[at] != 0xFF:
            return f"no marker at byte {at}"
        marker = data[at + 1]
        if marker == 0xFF:  # fill byte
            at += 1
            continue
        if 0xD0 <= marker <= 0xD7 or marker in (0x00, 0x01, 0xD8, 0xD9):
            return f"marker 0x{marker:02X} before the scan at byte {at}"
        length = int.from_bytes(data[at + 2 : at + 4], "big")
        if length < 2 or at + 2 + length > len(data):
            return f"segment 0x{marker:02X} at byte {at} has a bad length {length}"
        if marker in _SOF:
            if length < 8:
                return f"frame header at byte {at} is too short"
            height = int.from_bytes(data[at + 5 : at + 7], "big")
            width = int.from_bytes(data[at + 7 : at + 9], "big")
            size = (width, height)
        if marker == 0xDA:  # start of scan: the headers are complete
            return size if size is not None else "a scan with no frame header"
        at += 2 + length


def _shown(source: Path | str) -> str:
    """A source for a one-line message: any byte that is not UTF-8 as a surrogate escape,
    a line break as a space."""
    text = str(source)
    return " ".join(text.splitlines()) if "\n" in text or "\r" in text else text
