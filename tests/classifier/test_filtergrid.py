"""Tests of streamplace.classifier.filtergrid: the filter-grid PNG of thesis figures
3.6-3.23 / 4.13-4.14."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from streamplace.classifier.filtergrid import filter_grid, grid_shape, grid_size, write_filter_grid
from streamplace.errors import UsageError


def test_grid_shape_and_size():
    assert grid_shape(64) == (8, 8)
    assert grid_shape(256) == (16, 16)
    assert grid_shape(10) == (3, 4)
    assert grid_shape(10, columns=5) == (2, 5)
    assert grid_size(64, (16, 16)) == (8 * 17 + 1, 8 * 17 + 1)
    assert grid_size(256, (24, 32), padding=2, scale=3) == ((16 * 26 + 2) * 3, (16 * 34 + 2) * 3)


def test_draw_writes_a_readable_png_of_the_right_size(tmp_path):
    weights = np.random.default_rng(0).normal(size=(16 * 16, 64)).astype(np.float32)
    path = tmp_path / "filters.png"
    size = write_filter_grid(filter_grid(weights, (16, 16), scale=2), path)
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert image is not None
    assert image.dtype == np.uint8
    assert image.shape == size == ((8 * 17 + 1) * 2, (8 * 17 + 1) * 2)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_each_tile_is_its_filter_scaled_to_0_255_in_place():
    ph, pw = 3, 4
    weights = np.zeros((ph * pw, 5))
    weights[:, 3] = np.arange(ph * pw, dtype=np.float64) * 0.01 - 0.05  # filter 3: a ramp
    weights[5, 0] = 1.0  # filter 0: one bright pixel
    grid = filter_grid(weights, (ph, pw), padding=1)
    assert grid.shape == (2 * (ph + 1) + 1, 3 * (pw + 1) + 1)
    # Filter 3 sits in row 1, column 0.
    top, left = 1 + (ph + 1), 1
    tile = grid[top : top + ph, left : left + pw].astype(int)
    assert tile[0, 0] == 0 and tile[-1, -1] == 255
    assert (np.diff(tile.ravel()) >= 0).all()  # row-major reshape of the column
    tile0 = grid[1 : 1 + ph, 1 : 1 + pw]
    assert tile0[1, 1] == 255 and tile0.sum() == 255  # pixel 5 = row 1, col 1
    # Padding stays black; the empty sixth cell too.
    assert (grid[0, :] == 0).all() and (grid[:, 0] == 0).all()
    assert (grid[top : top + ph, 1 + 2 * (pw + 1) : 1 + 2 * (pw + 1) + pw] == 0).all()


def test_global_scaling_shows_flat_filters_as_grey():
    weights = np.zeros((4, 2))
    weights[:, 1] = [-2.0, 2.0, 0.0, 0.0]
    grid = filter_grid(weights, (2, 2), normalize="global", padding=0)
    assert grid.shape == (2, 4)
    assert (grid[:, :2] == 128).all()  # filter 0 is all zeros -> mid grey
    assert grid[0, 2] == 0 and grid[0, 3] == 255


def test_errors(tmp_path):
    weights = np.zeros((256, 4), dtype=np.float32)
    with pytest.raises(UsageError, match="does not hold"):
        filter_grid(weights, (16, 15))
    with pytest.raises(UsageError, match=r"\(V, H\)"):
        filter_grid(np.zeros(256), (16, 16))
    with pytest.raises(UsageError, match="give a .png path"):
        write_filter_grid(filter_grid(weights, (16, 16)), tmp_path / "filters.jpg")
    with pytest.raises(UsageError, match="cannot write"):
        write_filter_grid(filter_grid(weights, (16, 16)), tmp_path / "missing" / "filters.png")
