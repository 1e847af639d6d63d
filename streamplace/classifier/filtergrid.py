"""Draw RBM filters as a grid of small images, as in Hasasneh (2012) figures 3.6-3.23 and 4.13-4.14.

Column j of a (V, H) weight matrix is the receptive field of hidden unit j; reshaped to the
patch (or tiny-image) shape it shows what the unit detects. Each filter is scaled to 0..255
on its own (``normalize="each"``, the usual display, where a flat filter shows as noise) or
by one scale for all (``"global"``, the thesis's "globally normalized" figures, where flat
filters show as uniform grey). Filters are laid out row by row, ``columns`` per row
(default ceil(sqrt(H))), separated and framed by ``padding`` pixels of black, then enlarged
by an integer ``scale`` with nearest-neighbour interpolation.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from streamplace.atomic import atomic_file
from streamplace.errors import UsageError

FilterScaling = Literal["each", "global"]


def grid_shape(n_filters: int, columns: int | None = None) -> tuple[int, int]:
    """(rows, columns) of the grid for ``n_filters`` filters."""
    cols = columns if columns is not None else math.ceil(math.sqrt(n_filters))
    if cols < 1 or n_filters < 1:
        raise UsageError(
            f"a filter grid needs at least one filter and one column, got {n_filters}, {cols}."
        )
    return math.ceil(n_filters / cols), cols


def grid_size(
    n_filters: int,
    patch_shape: tuple[int, int],
    *,
    columns: int | None = None,
    padding: int = 1,
    scale: int = 1,
) -> tuple[int, int]:
    """(height, width) in pixels of the grid :func:`filter_grid` lays out."""
    rows, cols = grid_shape(n_filters, columns)
    ph, pw = patch_shape
    return (
        (rows * (ph + padding) + padding) * scale,
        (cols * (pw + padding) + padding) * scale,
    )


def filter_grid(
    weights: NDArray[np.floating],
    patch_shape: tuple[int, int],
    *,
    columns: int | None = None,
    padding: int = 1,
    scale: int = 1,
    normalize: FilterScaling = "each",
) -> NDArray[np.uint8]:
    """Lay the columns of ``weights`` (V, H), V = patch height x width, out as a uint8 image."""
    if weights.ndim != 2:
        raise UsageError(f"filter weights must be a (V, H) matrix, got shape {weights.shape}.")
    ph, pw = patch_shape
    v, h = weights.shape
    if ph * pw != v:
        raise UsageError(
            f"patch shape {ph}x{pw} does not hold the {v} visible weights of each filter."
        )
    if padding < 0 or scale < 1:
        raise UsageError(
            f"filter grid padding must be >= 0 and scale >= 1, got {padding}, {scale}."
        )
    if normalize not in ("each", "global"):
        raise UsageError(f"filter scaling must be 'each' or 'global', got {normalize!r}.")
    filters = np.asarray(weights, dtype=np.float64).T.reshape(h, ph, pw)
    if normalize == "each":
        low = filters.min(axis=(1, 2), keepdims=True)
        high = filters.max(axis=(1, 2), keepdims=True)
    else:
        bound = float(np.abs(filters).max())
        low = np.full((h, 1, 1), -bound)
        high = np.full((h, 1, 1), bound)
    span = np.where(high - low > 0.0, high - low, 1.0)
    tiles = np.clip((filters - low) / span * 255.0 + 0.5, 0.0, 255.0).astype(np.uint8)
    _rows, cols = grid_shape(h, columns)
    height, width = grid_size(h, patch_shape, columns=cols, padding=padding)
    canvas = np.zeros((height, width), dtype=np.uint8)
    for j in range(h):
        r, c = divmod(j, cols)
        top = padding + r * (ph + padding)
        left = padding + c * (pw + padding)
        canvas[top : top + ph, left : left + pw] = tiles[j]
    if scale == 1:
        return canvas
    size = (width * scale, height * scale)
    enlarged = cv2.resize(canvas, size, interpolation=cv2.INTER_NEAREST)
    return np.asarray(enlarged, dtype=np.uint8)


def write_filter_grid(grid: NDArray[np.uint8], path: Path | str) -> tuple[int, int]:
    """Write a filter grid (as :func:`filter_grid` lays it out) to a PNG at ``path``;
    returns its (height, width).

    The PNG appears only when complete (:func:`streamplace.atomic.atomic_file`); a file
    that cannot be written is a one-line :class:`UsageError` or :class:`OutputError`.
    """
    target = Path(path)
    if target.suffix.lower() != ".png":
        raise UsageError(f"{target}: the filter grid is written as PNG; give a .png path.")
    try:
        ok, png = cv2.imencode(".png", grid)
    except cv2.error as exc:
        raise UsageError(f"{target}: cannot write the filter grid ({exc}).") from exc
    if not ok:
        raise UsageError(f"{target}: cannot encode the filter grid as PNG.")
    with atomic_file(target) as stream:  # a full disk leaves the target as it was
        stream.write(png.tobytes())
    return grid.shape[0], grid.shape[1]
