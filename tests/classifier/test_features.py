"""Tests of streamplace.classifier.features: grayscale, tiny images, reduced decoding,
normalization, ZCA."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import skimage.data
from builders import corrupt_entropy, make_jpeg
from hypothesis import given, settings
from hypothesis import strategies as st
from profiles import examples

from streamplace.classifier.features import (
    TINY_HEIGHT,
    TINY_WIDTH,
    ZCA,
    grayscale,
    jpeg_size,
    local_normalize,
    normalize,
    reduction_factor,
    tiny_from_gray,
    tiny_from_rgb,
    tiny_image,
)
from streamplace.errors import DatasetError, ModelError, UsageError


def _encode(rgb: np.ndarray, quality: int = 90) -> bytes:
    ok, buf = cv2.imencode(
        ".jpg", np.ascontiguousarray(rgb[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, quality]
    )
    assert ok
    return buf.tobytes()


def _natural(name: str) -> np.ndarray:
    """A scikit-image sample as 640x480 RGB, the COLD camera size."""
    image = getattr(skimage.data, name)()
    if image.ndim == 2:
        image = np.stack([image] * 3, axis=-1)
    return cv2.resize(image[:, :, :3], (640, 480), interpolation=cv2.INTER_AREA)


def test_grayscale_uses_bt601_luma_weights():
    rgb = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255], [10, 20, 30]]], dtype=np.uint8)
    y = grayscale(rgb)
    assert y.dtype == np.float32
    np.testing.assert_allclose(
        y[0],
        [0.299 * 255, 0.587 * 255, 0.114 * 255, 0.299 * 10 + 0.587 * 20 + 0.114 * 30],
        rtol=1e-6,
    )


def test_grayscale_rejects_non_rgb():
    with pytest.raises(ValueError, match="RGB"):
        grayscale(np.zeros((4, 4), dtype=np.uint8))


def test_tiny_from_rgb_is_an_area_average_of_20x20_blocks():
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, size=(480, 640, 3), dtype=np.uint8)
    tiny = tiny_from_rgb(rgb)
    assert tiny.shape == (TINY_HEIGHT, TINY_WIDTH) == (24, 32)
    assert tiny.dtype == np.float32
    gray = grayscale(rgb).astype(np.float64)
    blocks = gray.reshape(24, 20, 32, 20).mean(axis=(1, 3))
    np.testing.assert_allclose(tiny, blocks, atol=1e-3)


def test_jpeg_size_reads_the_sof_header():
    jpeg = _encode(np.zeros((37, 53, 3), dtype=np.uint8))
    assert jpeg_size(jpeg) == (53, 37)
    assert jpeg_size(b"not a jpeg at all") is None
    assert jpeg_size(jpeg[:2]) is None


def test_reduction_factor_keeps_four_pixels_per_tiny_pixel():
    assert reduction_factor(640, 480) == 4
    assert reduction_factor(1280, 960) == 8
    assert reduction_factor(256, 192) == 2
    assert reduction_factor(64, 48) == 1


@pytest.mark.parametrize("name", ["astronaut", "coffee", "chelsea", "rocket", "camera", "gravel"])
def test_reduced_decoding_matches_full_decoding(name):
    """Stated tolerance: mean |diff| < 0.5 and max |diff| < 2 grey levels on 0..255."""
    jpeg = _encode(_natural(name))
    fast = tiny_image(jpeg, reduced=True)
    full = tiny_image(jpeg, reduced=False)
    assert fast.shape == full.shape == (24, 32)
    diff = np.abs(fast - full)
    assert diff.mean() < 0.5, diff.mean()
    assert diff.max() < 2.0, diff.max()
    # And the full path is the grayscale tiny image of the decoded colour pixels.
    decoded = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
    np.testing.assert_allclose(full, tiny_from_rgb(np.ascontiguousarray(decoded)), atol=1e-4)


def test_small_jpeg_decodes_without_reduction():
    rgb = np.full((48, 64, 3), 200, dtype=np.uint8)
    tiny = tiny_image(_encode(rgb), reduced=True)
    assert tiny.shape == (24, 32)
    assert np.abs(tiny - 200).max() < 2.0


@pytest.mark.parametrize("reduced", [True, False])
def test_bad_jpegs_raise_dataset_error_naming_the_source(reduced):
    good = _encode(_natural("coffee"))
    for bad in (b"", b"\x00" * 100, b"GIF89a garbage", good[: len(good) // 3]):
        with pytest.raises(DatasetError, match=r"^frame-17\.jpeg: "):
            tiny_image(bad, source="frame-17.jpeg", reduced=reduced)


def test_local_normalize_gives_zero_mean_unit_std_rows():
    rng = np.random.default_rng(0)
    x = rng.normal(100.0, 30.0, size=(50, 768)).astype(np.float32)
    z = local_normalize(x)
    assert z.dtype == np.float32
    np.testing.assert_allclose(z.mean(axis=1), 0.0, atol=1e-5)
    np.testing.assert_allclose(z.std(axis=1), 1.0, atol=1e-5)


def test_local_normalize_guards_flat_images():
    x = np.full((2, 768), 42.0, dtype=np.float32)
    z = local_normalize(x)
    assert np.isfinite(z).all()
    assert (z == 0.0).all()


@settings(max_examples=examples(25), deadline=None)
@given(
    gain=st.floats(min_value=0.05, max_value=20.0),
    offset=st.floats(min_value=-100.0, max_value=100.0),
    seed=st.integers(0, 2**16),
)
def test_local_normalize_removes_brightness_and_contrast(gain, offset, seed):
    x = np.random.default_rng(seed).uniform(0, 255, size=(3, 768)).astype(np.float32)
    np.testing.assert_allclose(local_normalize(gain * x + offset), local_normalize(x), atol=2e-4)


def _correlated(n: int, d: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    mixing = rng.normal(size=(d, d)) * np.linspace(3.0, 0.5, d)
    return (rng.normal(size=(n, d)) @ mixing + 5.0).astype(np.float32)


def test_zca_whitens_training_data_to_identity_covariance():
    x = _correlated(5000, 16, 1)
    zca = ZCA.fit(x, epsilon=1e-6)
    w = zca.transform(x).astype(np.float64)
    np.testing.assert_allclose(w.mean(axis=0), 0.0, atol=1e-4)
    np.testing.assert_allclose(np.cov(w, rowvar=False, bias=True), np.eye(16), atol=1e-3)
    np.testing.assert_allclose(zca.matrix, zca.matrix.T, atol=1e-5)  # ZCA, not PCA, whitening


def test_zca_epsilon_shrinks_low_variance_directions():
    x = _correlated(4000, 16, 2)
    weak = np.cov(ZCA.fit(x, epsilon=1e-6).transform(x), rowvar=False).trace()
    strong = np.cov(ZCA.fit(x, epsilon=10.0).transform(x), rowvar=False).trace()
    assert strong < 0.7 * weak


@pytest.mark.slow
def test_zca_row_alone_equals_row_in_batch():
    x = _correlated(300, 768, 3)
    zca = ZCA.fit(x)
    batch = zca.transform(x[:40])
    for i in (0, 7, 39):
        assert np.array_equal(zca.transform(x[i : i + 1])[0], batch[i])


def test_zca_errors():
    x = _correlated(10, 4, 4)
    with pytest.raises(UsageError, match="at least 2"):
        ZCA.fit(x[:1])
    with pytest.raises(UsageError, match="positive"):
        ZCA.fit(x, epsilon=0.0)
    with pytest.raises(UsageError, match="4 columns"):
        ZCA.fit(x).transform(np.zeros((2, 5), dtype=np.float32))
    with pytest.raises(ModelError, match="do not fit"):
        ZCA(mean=np.zeros(4, np.float32), matrix=np.eye(3, dtype=np.float32), epsilon=0.1)
    with pytest.raises(ModelError, match="NaN"):
        ZCA(mean=np.full(2, np.nan, np.float32), matrix=np.eye(2, dtype=np.float32), epsilon=0.1)


def test_normalize_by_name():
    x = _correlated(100, 8, 5)
    np.testing.assert_array_equal(normalize(x, "local"), local_normalize(x))
    zca = ZCA.fit(x)
    np.testing.assert_array_equal(normalize(x, "zca", zca), zca.transform(x))
    with pytest.raises(UsageError, match="needs fitted ZCA"):
        normalize(x, "zca")
    with pytest.raises(UsageError, match="unknown normalization"):
        normalize(x, "pca")  # type: ignore[arg-type]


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
