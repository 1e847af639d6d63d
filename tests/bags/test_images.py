"""A recording's pictures as JPEG bytes (streamplace.bags.images): raw encodings, padding,
Bayer patterns, PNG, JPEG passthrough, and one-line refusals naming the message."""

from __future__ import annotations

import re
import zlib

import cv2
import numpy as np
import pytest
from builders import make_jpeg
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

from streamplace.bags.images import (
    ENCODINGS,
    JPEG_QUALITY,
    MAX_JPEG_SIDE,
    picture_jpeg,
)
from streamplace.bags.messages import CompressedPicture, RawPicture
from streamplace.classifier.features import tiny_image
from streamplace.errors import DatasetError
from streamplace.jpeg import check_frame_size, check_jpeg, jpeg_size

WHERE = "bag.mcap /camera/image message 12"

#: ROS's Bayer patterns: the colour of the 2x2 cell's pixels, row by row.
BAYER = {"rggb": "RGGB", "bggr": "BGGR", "gbrg": "GBRG", "grbg": "GRBG"}
_BGR_INDEX = {"B": 0, "G": 1, "R": 2}
_CELL = ((0, 0), (0, 1), (1, 0), (1, 1))


# ---------------------------------------------------------------------- builders


def smooth_bgr(seed: int, height: int = 48, width: int = 64) -> NDArray[np.uint8]:
    """A smooth random colour field (BGR), the kind of image JPEG keeps well."""
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, size=(3, 4, 3), dtype=np.uint8)
    return cv2.resize(small, (width, height), interpolation=cv2.INTER_LINEAR)


def mosaic(bgr: NDArray[np.uint8], pattern: str) -> NDArray[np.uint8]:
    """The Bayer mosaic of ``bgr`` in ROS's ``pattern`` (e.g. "RGGB": R G / G B)."""
    out = np.zeros(bgr.shape[:2], dtype=np.uint8)
    for colour, (dy, dx) in zip(pattern, _CELL, strict=True):
        out[dy::2, dx::2] = bgr[dy::2, dx::2, _BGR_INDEX[colour]]
    return out


def pixels_as(bgr: NDArray[np.uint8], encoding: str) -> NDArray[np.uint8]:
    """``bgr`` laid out as ``encoding``'s pixels, (H, W, bpp) or (H, W)."""
    if encoding == "rgb8":
        return np.ascontiguousarray(bgr[:, :, ::-1])
    if encoding == "bgr8":
        return bgr
    alpha = np.full((*bgr.shape[:2], 1), 200, dtype=np.uint8)
    if encoding == "rgba8":
        return np.concatenate([bgr[:, :, ::-1], alpha], axis=2)
    if encoding == "bgra8":
        return np.concatenate([bgr, alpha], axis=2)
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    if encoding == "mono8":
        return grey
    if encoding == "mono16":
        return mono16_bytes(grey.astype(np.uint16) * 257)  # 8-bit widened: back exactly
    return mosaic(bgr, BAYER[encoding.removeprefix("bayer_").removesuffix("8")])


def raw(
    pixels: NDArray[np.uint8],
    encoding: str,
    *,
    pad: int = 0,
    big_endian: bool = False,
    fill: int = 0xAB,
) -> RawPicture:
    """A RawPicture of ``pixels`` (H, W[, C] bytes a pixel), rows padded by ``pad`` bytes
    of ``fill``."""
    height = pixels.shape[0]
    rows = pixels.reshape(height, -1)
    width = rows.shape[1] // ENCODINGS[encoding]
    padded = np.full((height, rows.shape[1] + pad), fill, dtype=np.uint8)
    padded[:, : rows.shape[1]] = rows
    return RawPicture(None, width, height, encoding, padded.shape[1], big_endian, padded.tobytes())


def png(image: NDArray[np.uint8] | NDArray[np.uint16]) -> bytes:
    ok, buf = cv2.imencode(".png", image)
    assert ok
    return bytes(buf.tobytes())


def jpeg_of(image: NDArray[np.uint8]) -> bytes:
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    assert ok
    return bytes(buf.tobytes())


def decoded(jpeg: bytes) -> NDArray[np.uint8]:
    """The JPEG as OpenCV decodes it, channels as stored: (H, W) grey or (H, W, 3) BGR."""
    assert jpeg.startswith(b"\xff\xd8\xff")
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_UNCHANGED)
    assert image is not None
    return np.asarray(image, dtype=np.uint8)


def error(expected: NDArray[np.uint8], got: NDArray[np.uint8], border: int = 0) -> float:
    """Mean absolute difference, ``border`` pixels cut off each side."""
    assert expected.shape == got.shape
    diff = np.abs(expected.astype(np.int32) - got.astype(np.int32))
    if border:
        diff = diff[border:-border, border:-border]
    return float(diff.mean())


def refusal(picture: CompressedPicture | RawPicture, where: str = WHERE) -> str:
    """The one line ``picture_jpeg`` refuses ``picture`` with."""
    with pytest.raises(DatasetError) as info:
        picture_jpeg(picture, where)
    message = str(info.value)
    assert message.startswith(f"{where}: "), message
    assert "\n" not in message and "\r" not in message, message
    return message


def frame_size_message(width: int, height: int, where: str = WHERE) -> str:
    """What :func:`streamplace.jpeg.check_frame_size` says of a JPEG of that size."""
    with pytest.raises(DatasetError) as info:
        check_frame_size(jpeg_of(np.zeros((height, width), np.uint8)), where)
    return str(info.value)


#: The within-JPEG tolerance (mean absolute difference on 0..255) of each encoding's round
#: trip on smooth_bgr images: 95 quality with 4:2:0 chroma subsampling; demosaicing loses
#: more (measured about 1.3 for straight colour and 1.6 for Bayer at 64x48).
TOLERANCE = {e: 4.0 for e in ENCODINGS} | {f"bayer_{p}8": 6.0 for p in BAYER}


def expected_of(bgr: NDArray[np.uint8], encoding: str) -> NDArray[np.uint8]:
    """What a round trip of ``bgr`` sent as ``encoding`` should decode to."""
    if encoding in ("mono8", "mono16"):
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    return bgr


# ---------------------------------------------------------------------- raw round trips


@pytest.mark.parametrize("encoding", list(ENCODINGS))
@pytest.mark.parametrize("pad", [0, 5, 64])
def test_raw_round_trip(encoding: str, pad: int) -> None:
    bgr = smooth_bgr(3)
    jpeg = picture_jpeg(raw(pixels_as(bgr, encoding), encoding, pad=pad), WHERE)
    expected = expected_of(bgr, encoding)
    got = decoded(jpeg)
    assert got.shape == expected.shape  # grey stays single-channel, colour is colour
    border = 2 if encoding.startswith("bayer") else 0  # demosaicing guesses at the edge
    assert error(expected, got, border) < TOLERANCE[encoding]
    check_jpeg(jpeg, WHERE)  # a sound JPEG for the strict decoder
    assert jpeg_size(jpeg) == (64, 48)


@given(
    encoding=st.sampled_from(list(ENCODINGS)),
    width=st.integers(32, 90),
    height=st.integers(24, 60),
    pad=st.integers(1, 19),
    fill=st.integers(0, 255),
    seed=st.integers(0, 2**16),
)
def test_padding_never_shows(
    encoding: str, width: int, height: int, pad: int, fill: int, seed: int
) -> None:
    """Any size at least 32x24 (odd ones too), any padding of any bytes: the same JPEG as
    the unpadded picture, which decodes close to the original."""
    bgr = smooth_bgr(seed, height, width)
    pixels = pixels_as(bgr, encoding)
    plain = picture_jpeg(raw(pixels, encoding), WHERE)
    assert picture_jpeg(raw(pixels, encoding, pad=pad, fill=fill), WHERE) == plain
    assert jpeg_size(plain) == (width, height)
    border = 2 if encoding.startswith("bayer") else 0
    # small images have sharper colour edges for 4:2:0 chroma: twice the 64x48 tolerance
    assert error(expected_of(bgr, encoding), decoded(plain), border) < 2 * TOLERANCE[encoding]


def test_trailing_bytes_after_the_last_row_are_ignored() -> None:
    picture = raw(pixels_as(smooth_bgr(1), "bgr8"), "bgr8")
    longer = picture._replace(data=picture.data + b"\x00" * 100)
    assert picture_jpeg(longer, WHERE) == picture_jpeg(picture, WHERE)


def test_colour_order_rgb_and_bgr() -> None:
    red_bgr = np.zeros((24, 32, 3), np.uint8)
    red_bgr[:, :, 2] = 255
    red_rgb = red_bgr[:, :, ::-1].copy()
    for encoding, pixels in [
        ("bgr8", red_bgr),
        ("rgb8", red_rgb),
        ("bgra8", pixels_as(red_bgr, "bgra8")),
        ("rgba8", pixels_as(red_bgr, "rgba8")),
    ]:
        got = decoded(picture_jpeg(raw(pixels, encoding), WHERE))
        assert np.abs(got.astype(int) - [0, 0, 255]).max() <= 3, encoding
    # the same pixels, read the other way, are blue
    blue = decoded(picture_jpeg(raw(red_bgr, "rgb8"), WHERE))
    assert np.abs(blue.astype(int) - [255, 0, 0]).max() <= 3
    # one image as rgb8 and as bgr8 (channels swapped): the same bytes
    bgr = smooth_bgr(5)
    assert picture_jpeg(raw(bgr, "bgr8"), WHERE) == picture_jpeg(
        raw(bgr[:, :, ::-1], "rgb8"), WHERE
    )


def test_alpha_is_dropped() -> None:
    bgr = smooth_bgr(6)
    rng = np.random.default_rng(0)
    alpha = rng.integers(0, 256, size=(*bgr.shape[:2], 1), dtype=np.uint8)
    plain = picture_jpeg(raw(bgr, "bgr8"), WHERE)
    assert picture_jpeg(raw(np.concatenate([bgr, alpha], axis=2), "bgra8"), WHERE) == plain
    rgba = np.concatenate([bgr[:, :, ::-1], alpha], axis=2)
    assert picture_jpeg(raw(rgba, "rgba8"), WHERE) == plain


@pytest.mark.parametrize("pattern", list(BAYER))
@pytest.mark.parametrize("colour", ["B", "G", "R"])
def test_bayer_pure_colour_scene(pattern: str, colour: str) -> None:
    """A pure red (green, blue) scene seen through each ROS pattern comes out that colour:
    OpenCV's Bayer names are offset from ROS's, and a wrong table swaps red and blue or
    gives green."""
    scene = np.zeros((48, 64, 3), np.uint8)
    scene[:, :, _BGR_INDEX[colour]] = 255
    encoding = f"bayer_{pattern}8"
    got = decoded(picture_jpeg(raw(mosaic(scene, BAYER[pattern]), encoding), WHERE))
    inner = got[4:-4, 4:-4].reshape(-1, 3).astype(int)
    assert np.abs(inner - scene[0, 0].astype(int)).max() <= 8, (pattern, colour, inner.mean(0))


def test_bayer_patterns_are_not_interchangeable() -> None:
    """Read through the wrong pattern, a mosaic gives another image: the pattern matters,
    so the round-trip tolerance above is not met by chance."""
    bgr = smooth_bgr(8)
    for pattern, sites in BAYER.items():
        mosaic_bytes = mosaic(bgr, sites)
        for other in BAYER:
            got = decoded(picture_jpeg(raw(mosaic_bytes, f"bayer_{other}8"), WHERE))
            close = error(bgr, got, 2) < TOLERANCE[f"bayer_{other}8"]
            assert close == (other == pattern), (pattern, other)


def cv_bridge_8_bits(wide: NDArray[np.uint16]) -> NDArray[np.uint8]:
    """cv_bridge's mono16 to mono8: ``convertTo(CV_8U, 255. / 65535.)``, rounded."""
    return np.rint(wide.astype(np.float64) * (255.0 / 65535.0)).astype(np.uint8)


def mono16_bytes(wide: NDArray[np.uint16], *, big_endian: bool = False) -> NDArray[np.uint8]:
    order = ">u2" if big_endian else "<u2"
    return wide.astype(order).view(np.uint8).reshape(wide.shape[0], -1)


def test_mono16_scales_every_value_as_cv_bridge_does() -> None:
    """All 65536 values in one 256x256 frame: the JPEG is byte for byte the mono8 frame of
    cv_bridge's scaling (the encoder is deterministic, so equal bytes mean equal pixels)."""
    every = np.random.default_rng(0).permutation(65536).astype(np.uint16).reshape(256, 256)
    expected = picture_jpeg(raw(cv_bridge_8_bits(every), "mono8"), WHERE)
    assert picture_jpeg(raw(mono16_bytes(every), "mono16"), WHERE) == expected
    # the control: the high byte alone (v >> 8) is another frame
    assert picture_jpeg(raw((every >> 8).astype(np.uint8), "mono8"), WHERE) != expected


def test_mono16_respects_its_byte_order() -> None:
    grey = cv2.cvtColor(smooth_bgr(9), cv2.COLOR_BGR2GRAY)
    wide = grey.astype(np.uint16) * 257  # 8-bit widened: comes back exactly
    as_mono8 = picture_jpeg(raw(grey, "mono8"), WHERE)
    little = mono16_bytes(wide, big_endian=False)
    assert picture_jpeg(raw(little, "mono16", big_endian=False), WHERE) == as_mono8
    big = mono16_bytes(wide, big_endian=True)
    assert picture_jpeg(raw(big, "mono16", big_endian=True), WHERE) == as_mono8
    # one value's bytes read in the wrong order are another value
    flat = np.full((24, 32), 0x1234, np.uint16)
    swapped = np.full((24, 32), 0x3412, np.uint16)
    as_little = picture_jpeg(raw(mono16_bytes(flat), "mono16", big_endian=False), WHERE)
    as_big = picture_jpeg(raw(mono16_bytes(flat), "mono16", big_endian=True), WHERE)
    assert as_little == picture_jpeg(raw(cv_bridge_8_bits(flat), "mono8"), WHERE)
    assert as_big == picture_jpeg(raw(cv_bridge_8_bits(swapped), "mono8"), WHERE)
    assert as_little != as_big
    # the full range maps onto the full range, whatever the frame holds
    ends = np.zeros((24, 32), np.uint16)
    ends[:, 16:] = 0xFFFF
    got = decoded(picture_jpeg(raw(mono16_bytes(ends), "mono16"), WHERE))
    assert got[:, :8].max() <= 2 and got[:, 24:].min() >= 253


def test_grey_stays_a_single_channel_jpeg_and_the_classifier_reads_it() -> None:
    grey = cv2.cvtColor(smooth_bgr(10, 480, 640), cv2.COLOR_BGR2GRAY)
    for encoding, pixels in [
        ("mono8", grey),
        ("mono16", pixels_as(smooth_bgr(10, 480, 640), "mono16")),
    ]:
        jpeg = picture_jpeg(raw(pixels, encoding), WHERE)
        assert decoded(jpeg).ndim == 2
        assert cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR).shape == (480, 640, 3)
        reduced = tiny_image(jpeg, source=WHERE)
        full = tiny_image(jpeg, source=WHERE, reduced=False)
        assert reduced.shape == full.shape == (24, 32)
        assert np.abs(reduced - full).mean() < 0.5
    colour = picture_jpeg(raw(smooth_bgr(10, 480, 640), "bgr8"), WHERE)
    assert tiny_image(colour, source=WHERE).shape == (24, 32)


@pytest.mark.parametrize("encoding", list(ENCODINGS))
def test_same_picture_same_bytes(encoding: str) -> None:
    picture = raw(pixels_as(smooth_bgr(11), encoding), encoding, pad=3)
    again = picture._replace(data=bytes(bytearray(picture.data)))  # another object, same bytes
    assert picture_jpeg(picture, WHERE) == picture_jpeg(again, WHERE)


# ---------------------------------------------------------------------- compressed


def test_jpeg_passes_through_byte_for_byte() -> None:
    jpeg = make_jpeg(4, (48, 64))
    for fmt in ("jpeg", "png", "", "bgr8; jpeg compressed bgr8"):
        assert picture_jpeg(CompressedPicture(1, jpeg, fmt), WHERE) == jpeg


def test_damaged_jpeg_passes_through_for_the_caller_to_judge() -> None:
    """No decode here: a cut-off JPEG is returned as it is (the replay skips it with a
    warning; a packer calls check_jpeg, which refuses it)."""
    cut = make_jpeg(4, (48, 64))[:-40]
    assert picture_jpeg(CompressedPicture(1, cut, "jpeg"), WHERE) == cut
    with pytest.raises(DatasetError, match=r"truncated JPEG"):
        check_jpeg(cut, WHERE)


def test_png_becomes_a_jpeg() -> None:
    bgr = smooth_bgr(12)
    jpeg = picture_jpeg(CompressedPicture(1, png(bgr), "png"), WHERE)
    assert decoded(jpeg).shape == bgr.shape
    assert error(bgr, decoded(jpeg)) < TOLERANCE["bgr8"]
    assert jpeg == picture_jpeg(raw(bgr, "bgr8"), WHERE)  # the same pixels, the same JPEG
    check_jpeg(jpeg, WHERE)


def test_png_that_says_jpeg_is_read_as_png() -> None:
    bgr = smooth_bgr(13)
    as_png = picture_jpeg(CompressedPicture(1, png(bgr), "png"), WHERE)
    assert picture_jpeg(CompressedPicture(1, png(bgr), "jpeg"), WHERE) == as_png
    assert (
        picture_jpeg(CompressedPicture(1, png(bgr), "rgb8; jpeg compressed bgr8"), WHERE) == as_png
    )


def test_png_layouts() -> None:
    bgr = smooth_bgr(14)
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    as_bgr8 = picture_jpeg(raw(bgr, "bgr8"), WHERE)
    as_mono8 = picture_jpeg(raw(grey, "mono8"), WHERE)

    def via_png(image: NDArray[np.uint8] | NDArray[np.uint16]) -> bytes:
        return picture_jpeg(CompressedPicture(None, png(image), "png"), WHERE)

    assert via_png(grey) == as_mono8
    assert decoded(via_png(grey)).ndim == 2
    assert via_png(grey.astype(np.uint16) * 257) == as_mono8  # 16-bit, scaled as mono16
    assert via_png(bgr.astype(np.uint16) * 257) == as_bgr8
    every = np.random.default_rng(1).permutation(65536).astype(np.uint16).reshape(256, 256)
    assert via_png(every) == picture_jpeg(raw(mono16_bytes(every), "mono16"), WHERE)
    alpha = np.full((*grey.shape, 1), 17, np.uint8)
    assert via_png(np.concatenate([bgr, alpha], axis=2)) == as_bgr8  # alpha dropped


def test_png_palette_grey_alpha_and_one_bit() -> None:
    image_module = pytest.importorskip("PIL.Image")
    import io

    def pil_png(image: object) -> bytes:
        out = io.BytesIO()
        image.save(out, "PNG")  # type: ignore[attr-defined]
        return out.getvalue()

    bgr = smooth_bgr(15)
    rgb = bgr[:, :, ::-1].copy()
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    palette = image_module.fromarray(rgb).convert("P")
    got = decoded(picture_jpeg(CompressedPicture(None, pil_png(palette), "png"), WHERE))
    expected = np.ascontiguousarray(np.asarray(palette.convert("RGB"))[:, :, ::-1])
    assert got.shape == bgr.shape  # the palette's colours, then the same JPEG as those pixels
    assert np.array_equal(got, decoded(picture_jpeg(raw(expected, "bgr8"), WHERE)))

    grey_alpha = image_module.fromarray(np.dstack([grey, np.full_like(grey, 99)]), "LA")
    got = decoded(picture_jpeg(CompressedPicture(None, pil_png(grey_alpha), "png"), WHERE))
    assert error(np.dstack([grey] * 3) if got.ndim == 3 else grey, got) < TOLERANCE["mono8"]

    one_bit = image_module.fromarray(grey > 128).convert("1")
    got = decoded(picture_jpeg(CompressedPicture(None, pil_png(one_bit), "png"), WHERE))
    black_white = np.where(grey > 128, 255, 0).astype(np.uint8)
    flat = got if got.ndim == 2 else cv2.cvtColor(got, cv2.COLOR_BGR2GRAY)
    assert error(black_white, flat) < 8.0


def test_same_png_same_bytes() -> None:
    data = png(smooth_bgr(16))
    first = picture_jpeg(CompressedPicture(None, data, "png"), WHERE)
    assert picture_jpeg(CompressedPicture(None, bytes(bytearray(data)), "png"), WHERE) == first


# ---------------------------------------------------------------------- refusals


@pytest.mark.parametrize(
    ("data", "shown"),
    [
        (b"GIF89a\x20\x00\x18\x00\x00\x00\x00", "first bytes 47 49 46 38 39 61 20 00 of 13"),
        (b"BM6", "first bytes 42 4d 36)"),
        (b"", "it holds no bytes"),
        (b"\xff\xd8", "first bytes ff d8)"),  # not even a whole JPEG marker
        (b"\x89PNG\r\n\x1a", "first bytes 89 50 4e 47 0d 0a 1a)"),
    ],
)
def test_not_jpeg_or_png_is_refused(data: bytes, shown: str) -> None:
    message = refusal(CompressedPicture(None, data, "jpeg"))
    assert message.startswith(f"{WHERE}: not a JPEG or PNG image (format says 'jpeg'; ")
    assert shown in message
    # the control: the same message with JPEG bytes is fine
    assert picture_jpeg(CompressedPicture(None, make_jpeg(1), "jpeg"), WHERE) == make_jpeg(1)


def test_compressed_depth_is_refused_naming_its_format() -> None:
    header = b"\x00\x00\x00\x00" + b"\x00" * 8  # compressed_depth_image_transport's header
    depth = header + png(np.zeros((48, 64), np.uint16))
    message = refusal(CompressedPicture(None, depth, "16UC1; compressedDepth png"))
    assert "format says '16UC1; compressedDepth png'" in message
    assert picture_jpeg(CompressedPicture(None, depth[len(header) :], "png"), WHERE)  # control


def test_a_long_or_multiline_format_stays_one_short_line() -> None:
    message = refusal(CompressedPicture(None, b"nope", "x\n" * 500))
    assert len(message) < 300


def test_damaged_png_is_refused() -> None:
    good = png(smooth_bgr(17, 240, 320))
    assert picture_jpeg(CompressedPicture(None, good, "png"), WHERE)  # the control
    iend = good.rindex(b"IEND") - 4
    cases = {
        "truncated PNG (no IEND chunk)": good[:iend],
        "truncated PNG (it ends inside chunk IDAT": good[: len(good) // 2],
        "truncated PNG (it ends inside a chunk header)": good[: iend + 5],
    }
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0xFF
    cases["corrupt PNG (chunk IDAT at byte"] = bytes(flipped)
    # a chunk before IHDR
    bogus = b"\x00\x00\x00\x00teXt" + zlib.crc32(b"teXt").to_bytes(4, "big")
    cases["corrupt PNG (its first chunk is not IHDR)"] = good[:8] + bogus + good[8:]
    for expected, data in cases.items():
        message = refusal(CompressedPicture(None, data, "png"))
        assert message.startswith(f"{WHERE}: {expected}"), message


def test_png_whose_data_does_not_decode_is_refused() -> None:
    """Whole chunks with right CRCs around image data that is not zlib: OpenCV's decode
    fails, one line."""
    good = png(smooth_bgr(18))
    at = good.index(b"IDAT") - 4
    length = int.from_bytes(good[at : at + 4], "big")
    junk = bytes(length)
    chunk = (
        length.to_bytes(4, "big") + b"IDAT" + junk + zlib.crc32(b"IDAT" + junk).to_bytes(4, "big")
    )
    bad = good[:at] + chunk + good[at + 12 + length :]
    message = refusal(CompressedPicture(None, bad, "png"))
    assert message == f"{WHERE}: corrupt PNG (OpenCV cannot decode its image data)"


def test_unknown_encoding_is_refused_listing_the_known() -> None:
    pixels = pixels_as(smooth_bgr(19), "bgr8")
    for encoding in ("yuv422", "RGB8", "16UC1", "bayer_rggb16", ""):
        picture = raw(pixels, "bgr8")._replace(encoding=encoding)
        message = refusal(picture)
        assert message.startswith(f"{WHERE}: raw image encoding {encoding!r} is not read")
        assert message.endswith("(streamplace reads " + ", ".join(ENCODINGS) + ")")
    assert picture_jpeg(raw(pixels, "bgr8"), WHERE)  # the control


def test_zero_size_is_refused() -> None:
    good = raw(pixels_as(smooth_bgr(20), "mono8"), "mono8")
    assert picture_jpeg(good, WHERE)  # the control
    for width, height in [(0, 48), (64, 0), (0, 0), (-1, 48)]:
        message = refusal(good._replace(width=width, height=height))
        assert message == f"{WHERE}: raw image is {width}x{height}: it has no pixels"


def test_short_step_is_refused() -> None:
    good = raw(pixels_as(smooth_bgr(21), "rgb8"), "rgb8")
    assert good.step == 64 * 3 and picture_jpeg(good, WHERE)  # the control: step == a row
    message = refusal(good._replace(step=64 * 3 - 1))
    assert message == (
        f"{WHERE}: raw rgb8 image's step is 191 bytes, shorter than a row of 64 pixels (192 bytes)"
    )
    mono16 = raw(pixels_as(smooth_bgr(21), "mono16"), "mono16")
    assert picture_jpeg(mono16, WHERE)
    assert "step is 64 bytes, shorter than a row of 64 pixels (128 bytes)" in refusal(
        mono16._replace(step=64)
    )


def test_short_data_is_refused() -> None:
    good = raw(pixels_as(smooth_bgr(22), "bgr8"), "bgr8", pad=4)
    assert picture_jpeg(good, WHERE)  # the control: exactly step * height bytes
    message = refusal(good._replace(data=good.data[:-1]))
    assert message == (
        f"{WHERE}: raw image holds {48 * 196 - 1} bytes, fewer than its 48 rows of 196 bytes "
        f"({48 * 196})"
    )
    # the last row without its padding is still short
    assert "fewer than its" in refusal(good._replace(data=good.data[:-4]))


@pytest.mark.parametrize(("width", "height"), [(31, 24), (32, 23), (16, 12), (1, 1)])
def test_frames_smaller_than_the_tiny_image_are_refused(width: int, height: int) -> None:
    """Raw, PNG and JPEG pictures below 32x24: the words of streamplace.jpeg's rule."""
    expected = frame_size_message(width, height)
    assert expected.startswith(f"{WHERE}: image is {width}x{height}, smaller than the 32x24")
    grey = np.full((height, width), 128, np.uint8)
    assert refusal(raw(grey, "mono8")) == expected
    assert refusal(CompressedPicture(None, png(grey), "png")) == expected
    assert refusal(CompressedPicture(None, jpeg_of(grey), "jpeg")) == expected
    # the controls: 32x24 exactly, each way
    smallest = np.full((24, 32), 128, np.uint8)
    for picture in (
        raw(smallest, "mono8"),
        CompressedPicture(None, png(smallest), "png"),
        CompressedPicture(None, jpeg_of(smallest), "jpeg"),
    ):
        assert jpeg_size(picture_jpeg(picture, WHERE)) == (32, 24)


def test_small_bayer_frame_is_refused() -> None:
    small = mosaic(smooth_bgr(23, 23, 32), "RGGB")
    assert refusal(raw(small, "bayer_rggb8")) == frame_size_message(32, 23)
    assert picture_jpeg(raw(mosaic(smooth_bgr(23, 24, 32), "RGGB"), "bayer_rggb8"), WHERE)


def test_frames_wider_than_a_jpeg_are_refused() -> None:
    wide = np.zeros((24, MAX_JPEG_SIDE + 1), np.uint8)
    message = refusal(raw(wide, "mono8"))
    assert message == (
        f"{WHERE}: image is {MAX_JPEG_SIDE + 1}x24, larger than a JPEG can be "
        f"({MAX_JPEG_SIDE} pixels on a side)"
    )
    assert jpeg_size(picture_jpeg(raw(wide[:, :-1], "mono8"), WHERE)) == (MAX_JPEG_SIDE, 24)


def test_a_where_with_a_line_break_stays_one_line() -> None:
    where = "odd\nname.bag /cam message 1"
    message = refusal(CompressedPicture(None, b"", ""), where="odd name.bag /cam message 1")
    with pytest.raises(DatasetError) as info:
        picture_jpeg(CompressedPicture(None, b"", ""), where)
    assert str(info.value) == message
    assert re.fullmatch(r"odd name\.bag /cam message 1: not a JPEG or PNG image .*", message)
