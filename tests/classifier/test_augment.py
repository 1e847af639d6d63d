"""The variation of training tiny images: seeded, bounded, pure, and off when asked."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from streamplace.classifier.augment import augment, parse_parts
from streamplace.classifier.configs import PARTS, AugmentConfig


def images(n: int = 8, seed: int = 0) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    return torch.from_numpy(rng.uniform(0, 255, (n, 768)).astype(np.float32))


@given(
    parts=st.lists(st.sampled_from(PARTS), unique=True),
    seed=st.integers(0, 2**32 - 1),
)
@pytest.mark.slow
def test_every_combination_stays_a_tiny_image_and_leaves_its_input(parts, seed):
    x = images()
    before = x.clone()
    out = augment(x, AugmentConfig(parts=tuple(parts)), torch.Generator().manual_seed(seed))
    assert out.shape == x.shape and out.dtype == torch.float32
    assert torch.isfinite(out).all()
    assert out.min() >= 0 and out.max() <= 255
    assert torch.equal(x, before)


def test_same_seed_same_copies_other_seed_other_copies():
    config = AugmentConfig(parts=PARTS)
    a = augment(images(), config, torch.Generator().manual_seed(5))
    b = augment(images(), config, torch.Generator().manual_seed(5))
    c = augment(images(), config, torch.Generator().manual_seed(6))
    assert torch.equal(a, b)
    assert not torch.equal(a, c)


def test_no_parts_changes_nothing_and_draws_nothing():
    x = images()
    g = torch.Generator().manual_seed(1)
    state = g.get_state()
    out = augment(x, AugmentConfig(parts=()), g)
    assert torch.equal(out, x)
    assert torch.equal(g.get_state(), state)
    assert not AugmentConfig(parts=()).enabled


def test_each_part_changes_the_images():
    for part in PARTS:
        out = augment(images(), AugmentConfig(parts=(part,)), torch.Generator().manual_seed(2))
        assert not torch.equal(out, images()), part


def test_shift_moves_the_picture_by_whole_pixels():
    x = torch.arange(768, dtype=torch.float32).reshape(1, 768) % 255
    out = augment(x, AugmentConfig(parts=("shift",), shift_pixels=1), torch.Generator())
    grid, moved = x.reshape(24, 32), out.reshape(24, 32)
    # the inner part of the picture is the original, offset by at most one pixel each way
    assert any(
        torch.equal(moved[1:-1, 1:-1], grid[1 + dy : 23 + dy, 1 + dx : 31 + dx])
        for dy in (-1, 0, 1)
        for dx in (-1, 0, 1)
    )


@pytest.mark.parametrize(
    ("text", "parts"),
    [("none", ()), ("all", PARTS), ("noise,shift", ("shift", "noise")), (" Gamma ", ("gamma",))],
)
def test_parse_parts(text, parts):
    assert parse_parts(text) == parts


@pytest.mark.parametrize("text", ["", "blur", "shift,blur", ","])
def test_parse_parts_refuses_unknown_parts_naming_the_option(text):
    with pytest.raises(ValueError, match="augment takes none, all or parts"):
        parse_parts(text)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"parts": ("blur",)},
        {"parts": ("shift", "shift")},
        {"noise_sigma": -1.0},
        {"shift_pixels": 9},
        {"occlude_fraction": 1.5},
    ],
)
def test_bad_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        AugmentConfig(**kwargs)
