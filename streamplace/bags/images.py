"""A recording's picture as the JPEG bytes the rest of streamplace reads.

Every frame of a streamplace log is a JPEG (:func:`streamplace.classifier.features.tiny_image`
decodes JPEG). :func:`picture_jpeg` turns a :class:`~.messages.CompressedPicture` or a
:class:`~.messages.RawPicture` into one; anything it cannot turn into a camera frame is one
:class:`~streamplace.errors.DatasetError` line that starts with the ``where`` it is given
(e.g. ``bag.mcap /camera/image message 12``).

Compressed pictures. What the bytes are is told by their first bytes, never by the
message's ``format`` text (recorders fill it in loosely: ``jpeg``, ``bgr8; jpeg compressed
bgr8``, ``png``, or nothing):

- a JPEG (``FF D8 FF``) is returned as it is, byte for byte. Its frame header is read (no
  decode) and a frame smaller than the 32x24 tiny image is refused, as pack, train and
  replay refuse it (:func:`streamplace.jpeg.check_frame_size`). Damage inside it (a cut-off
  file, corrupt entropy-coded data) is *not* looked for here: that takes a decode, and the
  two callers want different things. A packer that must put only sound frames into a log
  calls :func:`streamplace.jpeg.check_jpeg` on the result, as ``streamplace pack`` does
  for COLD's files; a replay decodes strictly anyway and skips a damaged frame with a
  warning. A JPEG whose headers cannot be read at all is passed on the same way;
- a PNG (``89 50 4E 47 0D 0A 1A 0A``) has its chunks walked first (lengths, CRCs, the
  ``IHDR`` size, an ``IEND``), so that a cut-off or damaged file is one line naming
  ``where`` and what is wrong, and an undersized one is refused before any decode. It is then
  decoded by OpenCV and encoded as a JPEG: grey stays grey, palette and colour become
  colour, an alpha channel is dropped (not blended: a camera's alpha is opaque), and 16-bit
  samples are scaled as ``mono16`` is, below (PNG's 16-bit samples span 0..65535 by its
  specification);
- anything else is refused, naming its ``format`` and its first bytes. This includes
  ``compressed_depth_image_transport``'s ``16UC1; compressedDepth png``, whose PNG comes
  after a 12-byte header: a depth image is not a camera frame.

Raw pictures: ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8``, ``mono16``,
``bayer_rggb8``, ``bayer_bggr8``, ``bayer_gbrg8``, ``bayer_grbg8`` (:data:`ENCODINGS`;
ROS's names, also Foxglove's). Rows may be padded (``step`` larger than a row of pixels);
the padding is cut off. Bytes after the last row are ignored. Refused, each in one line:
another encoding (the line lists these), a zero size, a ``step`` shorter than a row of
pixels, fewer than ``step * height`` bytes, a frame smaller than 32x24 or larger than
JPEG's 65500 on a side.

- ``mono16`` pixels (in the byte order ``big_endian`` gives) are scaled by a fixed factor,
  ``v * 255 / 65535`` rounded: the whole 0..65535 range maps onto 0..255, the same for
  every frame of a drive, and an 8-bit value widened as ``v * 257`` comes back exactly.
  This is ``cv_bridge``'s ``mono16`` to ``mono8`` conversion, so a frame looks as the ROS
  tools show it. Scaling each frame by its own maximum was rejected: one hot pixel, or a
  lamp coming into view, would change the brightness of the whole frame from one frame to
  the next, and a dark scene would come out as amplified noise. A camera that writes 10- or
  12-bit samples into the low bits of ``mono16`` therefore gives a dark frame with only 4
  or 16 grey levels; its driver should shift them up, or publish ``mono8``;
- a Bayer mosaic is demosaiced by OpenCV's bilinear demosaicing into colour. ROS names the
  pattern by its first two pixels of the first two rows (``bayer_rggb8``: R G / G B);
  OpenCV's classic names are shifted by one pixel (its ``BayerBG`` is ROS's ``rggb``), so
  the table below maps ``rggb`` to ``COLOR_BayerBG2BGR`` and so on (``cv_bridge``'s
  mapping too), which the tests check with a pure red, green and blue scene per pattern;
- ``rgba8`` and ``bgra8`` drop their alpha channel; ``mono8`` and ``mono16`` give a
  single-channel (grey) JPEG.

Encoding. A picture that is not already a JPEG is encoded by ``cv2.imencode`` at the fixed
quality :data:`JPEG_QUALITY`, baseline, OpenCV's default 4:2:0 chroma subsampling: the same
picture gives the same bytes every time on one machine (another OpenCV build may bundle
another libjpeg and give other bytes, as for the twin's renders).
"""

from __future__ import annotations

import zlib
from typing import Any, assert_never

import cv2
import numpy as np
from numpy.typing import NDArray

from streamplace.bags.messages import CompressedPicture, RawPicture
from streamplace.errors import DatasetError
from streamplace.jpeg import MIN_FRAME_HEIGHT, MIN_FRAME_WIDTH, jpeg_size

#: The quality of the JPEGs made here. 95 keeps a frame close to what the camera gave: on the
#: twin's 640x480 frames the tiny image the classifier sees differs from the raw pixels' by
#: about 0.1 grey level on average, and the JPEG is about a sixth of the PNG's size. Fixed,
#: so one picture gives one set of bytes.
JPEG_QUALITY = 95

#: The largest side a JPEG can have (libjpeg's JPEG_MAX_DIMENSION).
MAX_JPEG_SIDE = 65500

#: The raw encodings read, with the bytes of one pixel.
ENCODINGS: dict[str, int] = {
    "rgb8": 3,
    "bgr8": 3,
    "rgba8": 4,
    "bgra8": 4,
    "mono8": 1,
    "mono16": 2,
    "bayer_rggb8": 1,
    "bayer_bggr8": 1,
    "bayer_gbrg8": 1,
    "bayer_grbg8": 1,
}

#: The OpenCV conversion to BGR (what ``cv2.imencode`` takes) of each encoding that needs
#: one. OpenCV's classic Bayer names are shifted by one pixel from ROS's (see the module's
#: notes): ROS ``rggb`` is OpenCV ``BayerBG``. These constants exist in OpenCV 4 and 5.
_TO_BGR: dict[str, int] = {
    "rgb8": cv2.COLOR_RGB2BGR,
    "rgba8": cv2.COLOR_RGBA2BGR,
    "bgra8": cv2.COLOR_BGRA2BGR,
    "bayer_rggb8": cv2.COLOR_BayerBG2BGR,
    "bayer_bggr8": cv2.COLOR_BayerRG2BGR,
    "bayer_gbrg8": cv2.COLOR_BayerGR2BGR,
    "bayer_grbg8": cv2.COLOR_BayerGB2BGR,
}

JPEG_MAGIC = b"\xff\xd8\xff"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

#: How many bytes of an unknown picture a refusal shows.
_SHOWN_BYTES = 8
#: How much of a ``format`` text a refusal shows.
_SHOWN_FORMAT = 60


def picture_jpeg(picture: CompressedPicture | RawPicture, where: str) -> bytes:
    """The JPEG bytes of ``picture``: a JPEG as it is, anything else encoded at
    :data:`JPEG_QUALITY` (see the module's notes). Raises :class:`DatasetError`, one line
    starting with ``where``, for what is not a camera frame streamplace can read."""
    if isinstance(picture, CompressedPicture):
        return _compressed_jpeg(picture, where)
    if isinstance(picture, RawPicture):
        return _encode(_raw_pixels(picture, where), where)
    assert_never(picture)


# ---------------------------------------------------------------------- compressed


def _compressed_jpeg(picture: CompressedPicture, where: str) -> bytes:
    data = picture.data
    if data.startswith(JPEG_MAGIC):
        size = jpeg_size(data)
        if size is not None:
            _check_size(size[0], size[1], where)
        return data
    if data.startswith(PNG_MAGIC):
        return _encode(_png_pixels(data, where), where)
    fmt = picture.format
    shown = repr(fmt if len(fmt) <= _SHOWN_FORMAT else fmt[:_SHOWN_FORMAT] + "...")
    if not data:
        head = "it holds no bytes"
    else:
        head = f"first bytes {data[:_SHOWN_BYTES].hex(' ')}"
        if len(data) > _SHOWN_BYTES:
            head += f" of {len(data)}"
    raise DatasetError(f"{_shown(where)}: not a JPEG or PNG image (format says {shown}; {head})")


def _png_pixels(data: bytes, where: str) -> NDArray[np.uint8]:
    width, height = _png_size(data, where)
    _check_size(width, height, where)
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DatasetError(f"{_shown(where)}: corrupt PNG (OpenCV cannot decode its image data)")
    decoded: NDArray[Any] = np.asarray(image)
    pixels: NDArray[np.uint8]
    if decoded.dtype == np.uint16:
        pixels = _to_8_bits(decoded.astype(np.uint16, copy=False))
    elif decoded.dtype == np.uint8:
        pixels = decoded.astype(np.uint8, copy=False)
    else:  # OpenCV gives 8 or 16 bits for every PNG: not expected
        raise DatasetError(f"{_shown(where)}: PNG of {decoded.dtype} samples: not a camera frame")
    if pixels.ndim == 3 and pixels.shape[2] == 1:
        pixels = pixels[:, :, 0]
    if pixels.ndim == 3 and pixels.shape[2] == 4:
        pixels = np.asarray(cv2.cvtColor(pixels, cv2.COLOR_BGRA2BGR), dtype=np.uint8)  # no alpha
    if not (pixels.ndim == 2 or (pixels.ndim == 3 and pixels.shape[2] == 3)):
        raise DatasetError(
            f"{_shown(where)}: PNG decodes to an array of shape {pixels.shape}: "
            "not a grey or colour image"
        )
    out: NDArray[np.uint8] = np.ascontiguousarray(pixels)
    return out


def _png_size(data: bytes, where: str) -> tuple[int, int]:
    """(width, height) of a PNG's ``IHDR`` once every chunk up to ``IEND`` is whole and
    passes its CRC; else :class:`DatasetError` saying what is wrong."""
    view = memoryview(data)
    at = len(PNG_MAGIC)
    size: tuple[int, int] | None = None
    while True:
        if at == len(data):
            raise DatasetError(f"{_shown(where)}: truncated PNG (no IEND chunk)")
        if at + 12 > len(data):
            raise DatasetError(f"{_shown(where)}: truncated PNG (it ends inside a chunk header)")
        length = int.from_bytes(view[at : at + 4], "big")
        kind = bytes(view[at + 4 : at + 8])
        name = kind.decode("ascii") if kind.isalpha() else kind.hex(" ")
        end = at + 12 + length
        if end > len(data):
            raise DatasetError(
                f"{_shown(where)}: truncated PNG (it ends inside chunk {name} at byte {at})"
            )
        crc = int.from_bytes(view[end - 4 : end], "big")
        if zlib.crc32(view[at + 4 : end - 4]) != crc:
            raise DatasetError(
                f"{_shown(where)}: corrupt PNG (chunk {name} at byte {at} fails its CRC)"
            )
        if size is None:
            if kind != b"IHDR" or length != 13:
                raise DatasetError(f"{_shown(where)}: corrupt PNG (its first chunk is not IHDR)")
            size = (
                int.from_bytes(view[at + 8 : at + 12], "big"),
                int.from_bytes(view[at + 12 : at + 16], "big"),
            )
        if kind == b"IEND":
            return size
        at = end


# ---------------------------------------------------------------------- raw


def _raw_pixels(picture: RawPicture, where: str) -> NDArray[np.uint8]:
    """The picture as an (H, W) grey or (H, W, 3) BGR uint8 array, checked."""
    encoding, width, height, step = (
        picture.encoding,
        picture.width,
        picture.height,
        picture.step,
    )
    bpp = ENCODINGS.get(encoding)
    if bpp is None:
        raise DatasetError(
            f"{_shown(where)}: raw image encoding {encoding!r} is not read "
            f"(streamplace reads {', '.join(ENCODINGS)})"
        )
    if width <= 0 or height <= 0:
        raise DatasetError(f"{_shown(where)}: raw image is {width}x{height}: it has no pixels")
    row = width * bpp
    if step < row:
        raise DatasetError(
            f"{_shown(where)}: raw {encoding} image's step is {step} bytes, shorter than a "
            f"row of {width} pixels ({row} bytes)"
        )
    if len(picture.data) < step * height:
        raise DatasetError(
            f"{_shown(where)}: raw image holds {len(picture.data)} bytes, fewer than its "
            f"{height} rows of {step} bytes ({step * height})"
        )
    _check_size(width, height, where)
    rows = np.frombuffer(picture.data, dtype=np.uint8, count=step * height).reshape(height, step)
    pixels: NDArray[np.uint8] = rows[:, :row]  # the padding cut off
    if encoding == "mono16":
        wide = np.ascontiguousarray(pixels).view(">u2" if picture.big_endian else "<u2")
        pixels = _to_8_bits(wide)
    elif bpp > 1:
        pixels = pixels.reshape(height, width, bpp)
    pixels = np.ascontiguousarray(pixels)
    code = _TO_BGR.get(encoding)
    if code is not None:
        pixels = np.ascontiguousarray(cv2.cvtColor(pixels, code))
    return pixels


# ---------------------------------------------------------------------- common


def _to_8_bits(wide: NDArray[np.uint16]) -> NDArray[np.uint8]:
    """16-bit samples on 0..255: ``v * 255 / 65535`` rounded, i.e. ``round(v / 257)``,
    ``cv_bridge``'s ``mono16`` to ``mono8`` (never a tie: ``v / 257`` is never n + 1/2)."""
    scaled = (wide.astype(np.uint32) + 128) // 257
    return scaled.astype(np.uint8)


def _check_size(width: int, height: int, where: str) -> None:
    """Refuse a frame smaller than the tiny image, in the words of
    :func:`streamplace.jpeg.check_frame_size`, or larger than a JPEG can be."""
    if width < MIN_FRAME_WIDTH or height < MIN_FRAME_HEIGHT:
        raise DatasetError(
            f"{_shown(where)}: image is {width}x{height}, smaller than the "
            f"{MIN_FRAME_WIDTH}x{MIN_FRAME_HEIGHT} tiny image: not a camera frame "
            "(COLD's are 640x480)"
        )
    if width > MAX_JPEG_SIDE or height > MAX_JPEG_SIDE:
        raise DatasetError(
            f"{_shown(where)}: image is {width}x{height}, larger than a JPEG can be "
            f"({MAX_JPEG_SIDE} pixels on a side)"
        )


def _encode(pixels: NDArray[np.uint8], where: str) -> bytes:
    """JPEG bytes of an (H, W) grey or (H, W, 3) BGR image at :data:`JPEG_QUALITY`."""
    ok, buf = cv2.imencode(".jpg", pixels, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:  # sizes and layouts are checked before: not expected
        raise DatasetError(f"{_shown(where)}: OpenCV could not encode the image as JPEG")
    return bytes(buf.tobytes())


def _shown(where: str) -> str:
    """``where`` on one line (a line break as a space), as :mod:`streamplace.jpeg` shows a
    source."""
    return " ".join(where.splitlines()) if "\n" in where or "\r" in where else where
