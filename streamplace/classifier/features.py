"""Image preprocessing for the place classifier: grayscale, tiny images, normalization.

Implements the preprocessing of Hasasneh (2012), chapter 3 (§3.3) and §5.2:

* grayscale with the luma weights Y = 0.299 R + 0.587 G + 0.114 B (ITU-R BT.601, the Y of
  JFIF's YCbCr, so a JPEG's own luma plane is the same quantity);
* a 32x24 "tiny image" by area interpolation (Torralba et al. 2008's tiny images);
* local normalization: each image minus its mean, divided by its standard deviation
  (§3.3.2, Coates et al. 2011);
* ZCA whitening fitted on the training set, x̃ = E (D + εI)^(-1/2) Eᵀ (x - μ) (§3.3.1,
  eq. 3.3-3.4, with the ε regularizer of Bell & Sejnowski 1997 / Coates et al. 2011).

Decoding can go straight to a reduced-scale luma image (libjpeg's DCT-domain scaling,
through :func:`streamplace.jpeg.decode_gray`, strict: a decoder warning is an error naming
the frame), which skips colour conversion and most of the inverse DCT. On 640x480 natural
and rendered images the resulting tiny image differs from the full-decode path by less
than 0.5 grey level on average and less than 2 at any pixel (on 0..255; tested in
``tests/classifier/test_features.py``), at about a quarter of the decoding time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from streamplace.errors import ConfigError, ModelError
from streamplace.jpeg import decode_gray, decode_rgb, jpeg_size

TINY_WIDTH, TINY_HEIGHT = 32, 24  # 768 pixels, thesis §5.2
TINY_PIXELS = TINY_WIDTH * TINY_HEIGHT

Normalization = Literal["local", "zca"]
NORMALIZATIONS: tuple[Normalization, ...] = ("local", "zca")

_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)
#: libjpeg's DCT-domain scale-downs, largest first.
_REDUCTIONS: tuple[int, ...] = (8, 4, 2)


def grayscale(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    """Luma Y = 0.299 R + 0.587 G + 0.114 B of an (H, W, 3) RGB image, as float32 0..255."""
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"grayscale expects an (H, W, 3) RGB array, got shape {rgb.shape}")
    out: NDArray[np.float32] = rgb.astype(np.float32) @ _LUMA
    return out


def tiny_from_gray(gray: NDArray[np.float32] | NDArray[np.uint8]) -> NDArray[np.float32]:
    """Area-interpolate a grayscale image to the (24, 32) tiny image, float32 0..255."""
    if gray.ndim != 2:
        raise ValueError(f"tiny_from_gray expects an (H, W) array, got shape {gray.shape}")
    src = gray.astype(np.float32, copy=False)
    tiny = cv2.resize(src, (TINY_WIDTH, TINY_HEIGHT), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(tiny, dtype=np.float32)


def tiny_from_rgb(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    """Grayscale then area-interpolate an RGB image to the (24, 32) tiny image (0..255)."""
    return tiny_from_gray(grayscale(rgb))


def reduction_factor(width: int, height: int) -> int:
    """The largest libjpeg scale-down (8, 4, 2 or 1) that keeps at least 4x the tiny size.

    Four reduced pixels per tiny pixel along each axis keep the error of libjpeg's scaled
    inverse DCT small. At 640x480 this picks 1/4 (160x120, then exact 5x5 areas): mean
    absolute difference to the full decode below 0.1 grey level and max below 1 on natural
    images, where 1/8 (80x60, then 2.5x2.5 areas over whole 8x8 blocks) gave a mean of
    1-2.2 and a max of 20 grey levels, for only 25% less decoding time.
    """
    for factor in _REDUCTIONS:
        if width // factor >= 4 * TINY_WIDTH and height // factor >= 4 * TINY_HEIGHT:
            return factor
    return 1


def tiny_image(jpeg: bytes, *, source: str = "<jpeg>", reduced: bool = True) -> NDArray[np.float32]:
    """Decode a JPEG into its (24, 32) float32 tiny image, values 0..255.

    With ``reduced`` the luma plane is decoded straight at 1/8, 1/4 or 1/2 scale (see
    :func:`reduction_factor`); otherwise the full colour image is decoded and converted with
    :func:`grayscale`. Raises :class:`DatasetError` naming ``source`` when the bytes are empty,
    corrupt or truncated.
    """
    if reduced:
        size = jpeg_size(jpeg)
        factor = reduction_factor(*size) if size is not None else 1
        return tiny_from_gray(decode_gray(jpeg, source, scale=factor))
    return tiny_from_rgb(decode_rgb(jpeg, source))


def _as_matrix(x: NDArray[np.float32], what: str) -> NDArray[np.float32]:
    if x.ndim != 2:
        raise ValueError(f"{what} expects an (N, D) matrix, got shape {x.shape}")
    return np.asarray(x, dtype=np.float32)


def local_normalize(x: NDArray[np.float32], *, min_std: float = 1e-6) -> NDArray[np.float32]:
    """Per-image mean 0 / std 1 of the rows of an (N, D) matrix (thesis §3.3.2).

    Rows whose standard deviation is below ``min_std`` (a flat image) are only centred,
    so they come out as zeros rather than NaN or amplified noise.
    """
    m = _as_matrix(x, "local_normalize").astype(np.float64)
    centred = m - m.mean(axis=1, keepdims=True)
    std = centred.std(axis=1, keepdims=True)
    std[std < min_std] = 1.0
    out: NDArray[np.float32] = (centred / std).astype(np.float32)
    return out


@dataclass(frozen=True, eq=False)
class ZCA:
    """ZCA whitening x̃ = (x - μ) E (D + εI)^(-1/2) Eᵀ, fitted on training rows (thesis eq. 3.3).

    ``epsilon`` is added to the covariance eigenvalues, in squared data units: the default
    0.1 suits data with about unit variance per pixel (e.g. locally normalized first, as in
    Coates et al. 2011); for raw 0..255 pixels it should be scaled by 255².
    """

    mean: NDArray[np.float32]  # (D,) training mean μ
    matrix: NDArray[np.float32]  # (D, D) symmetric whitening matrix E (D + εI)^(-1/2) Eᵀ
    epsilon: float  # eigenvalue regularizer ε

    def __post_init__(self) -> None:
        d = self.mean.shape
        if len(d) != 1 or self.matrix.shape != (d[0], d[0]):
            raise ModelError(
                f"ZCA parameters do not fit: mean {self.mean.shape}, matrix {self.matrix.shape}."
            )
        if not (np.isfinite(self.mean).all() and np.isfinite(self.matrix).all()):
            raise ModelError("ZCA parameters contain NaN or infinite values.")

    @classmethod
    def fit(cls, x: NDArray[np.float32], epsilon: float = 0.1) -> ZCA:
        """Fit on the rows of ``x`` (N, D) from the eigendecomposition of their covariance."""
        m = _as_matrix(x, "ZCA.fit").astype(np.float64)
        if m.shape[0] < 2:
            raise ConfigError(f"ZCA needs at least 2 training rows, got {m.shape[0]}.")
        if not epsilon > 0.0:
            raise ConfigError(f"ZCA epsilon must be positive, got {epsilon}.")
        mean = m.mean(axis=0)
        centred = m - mean
        cov = centred.T @ centred / m.shape[0]
        eigenvalues, eigenvectors = np.linalg.eigh(cov)
        eigenvalues = np.clip(eigenvalues, 0.0, None)
        scale = 1.0 / np.sqrt(eigenvalues + epsilon)
        matrix = (eigenvectors * scale) @ eigenvectors.T
        return cls(
            mean=mean.astype(np.float32),
            matrix=np.ascontiguousarray(matrix, dtype=np.float32),
            epsilon=float(epsilon),
        )

    def transform(self, x: NDArray[np.float32]) -> NDArray[np.float32]:
        """Whiten the rows of ``x`` (N, D); a row gives the same alone as inside a batch."""
        m = _as_matrix(x, "ZCA.transform")
        if m.shape[1] != self.mean.shape[0]:
            raise ConfigError(
                f"ZCA was fitted on {self.mean.shape[0]} columns, got data with {m.shape[1]}."
            )
        centred = m.astype(np.float64) - self.mean
        # BLAS takes a GEMV path for a single row whose rounding differs from GEMM's; pad a
        # lone row to two so a frame gives the same bits alone as inside a batch.
        padded = np.vstack([centred, centred]) if centred.shape[0] == 1 else centred
        whitened = padded @ self.matrix.astype(np.float64)
        out: NDArray[np.float32] = whitened[: centred.shape[0]].astype(np.float32)
        return out


def normalize(
    x: NDArray[np.float32], method: Normalization, zca: ZCA | None = None
) -> NDArray[np.float32]:
    """Apply the named normalization: ``"local"`` or ``"zca"`` (which needs the fitted ``zca``)."""
    if method == "local":
        return local_normalize(x)
    if method == "zca":
        if zca is None:
            raise ConfigError("normalization 'zca' needs fitted ZCA parameters.")
        return zca.transform(x)
    raise ConfigError(
        f"unknown normalization {method!r}; choose one of {', '.join(NORMALIZATIONS)}."
    )
