"""Photometric and geometric variation of training tiny images, seeded and deterministic.

The thesis is about place recognition under changing illumination (COLD's cloudy, night and
sunny runs, Ullah et al. 2007; Hasasneh 2012 ch. 5), but trains on one condition. Training
on varied copies of its frames teaches the fine-tuned network (:mod:`streamplace.classifier.
finetune`) what does not change between conditions. Each part acts on a tiny image of 0..255
grey levels, before the normalization (thesis §3.3):

- ``occlude``: one rectangle of random place and size (each side up to ``occlude_fraction``
  of the image's) filled with one random grey level: a person standing in the room, a
  chair moved, a door shut on another day (COLD's runs differ so, Ullah et al. 2007);
- ``gamma``: ``255 (x / 255)^g`` with ``log g ~ N(0, gamma_sigma²)``, the camera's response
  and exposure changing between lighting conditions;
- ``gain`` and ``offset``: ``a x + c`` with ``log a ~ N(0, gain_sigma²)``, ``c ~ N(0,
  offset_sigma²)``. Local normalization (per-image mean and std) removes both exactly,
  so they matter only after a clip to 0..255 or with ZCA; kept because they are what a
  camera does;
- ``shade``: a smooth multiplicative illumination field ``exp(s · (u x + v y))`` over the
  image with random direction, strength ``s ~ N(0, shade_sigma²)``: sunlight through a
  window on one side, a lamp at night;
- ``noise``: additive Gaussian sensor noise of std ``noise_sigma`` grey levels;
- ``shift``: a translation by up to ``shift_pixels`` tiny-image pixels each way (edges
  replicated), the robot's heading varying between runs (one pixel is 2.2 degrees of
  COLD's 68.9-degree field of view);
- ``zoom``: a scaling about the centre by ``exp(N(0, zoom_sigma²))``, bilinear, the robot
  a little nearer to or farther from what it sees.

Every draw comes from a ``torch.Generator`` the caller seeds, so the same seed gives the same
copies. Functions are pure: the input is never modified.
"""

from __future__ import annotations

import torch
from torch import Tensor

from streamplace.classifier.configs import PARTS, AugmentConfig
from streamplace.classifier.features import TINY_HEIGHT, TINY_WIDTH
from streamplace.errors import ConfigError


def parse_parts(text: str) -> tuple[str, ...]:
    """``"none"`` → (), ``"all"`` → every part, else comma-separated parts in :data:`PARTS`
    order; ValueError naming the bad part."""
    word = text.strip().lower()
    if word == "none":
        return ()
    if word == "all":
        return PARTS
    given = [p.strip() for p in word.split(",") if p.strip()]
    unknown = [p for p in given if p not in PARTS]
    if not given or unknown:
        raise ConfigError(
            f"{{augment}} takes none, all or parts from {', '.join(PARTS)}; got {text!r}",
            "augment",
        )
    return tuple(p for p in PARTS if p in given)


def augment(pixels: Tensor, config: AugmentConfig, generator: torch.Generator) -> Tensor:
    """Varied copies of tiny images ``pixels`` (N, 768) float32 in 0..255, one per row.

    Draws, in :data:`PARTS` order, only for the parts in ``config.parts``; the result is
    clipped to 0..255 (a camera saturates). A new tensor; ``pixels`` is left as it is.
    """
    x = pixels.to(torch.float32).reshape(-1, TINY_HEIGHT, TINY_WIDTH)
    n = x.shape[0]
    parts = set(config.parts)

    def normal(*shape: int) -> Tensor:
        return torch.randn(*shape, generator=generator, dtype=torch.float32)

    if "shift" in parts and config.shift_pixels > 0:
        x = _shift(x, config.shift_pixels, generator)
    if "zoom" in parts and config.zoom_sigma > 0:
        x = _zoom(x, config.zoom_sigma, generator)
    if "occlude" in parts and config.occlude_fraction > 0:
        x = _occlude(x, config.occlude_fraction, generator)
    if "gamma" in parts:
        gamma = torch.exp(config.gamma_sigma * normal(n, 1, 1))
        x = 255.0 * (x.clamp(0.0, 255.0) / 255.0) ** gamma
    if "gain" in parts:
        x = x * torch.exp(config.gain_sigma * normal(n, 1, 1))
    if "offset" in parts:
        x = x + config.offset_sigma * normal(n, 1, 1)
    if "shade" in parts:
        angle = 2.0 * torch.pi * torch.rand(n, 1, 1, generator=generator)
        strength = config.shade_sigma * normal(n, 1, 1)
        ys = torch.linspace(-1.0, 1.0, TINY_HEIGHT).reshape(1, -1, 1) * (TINY_HEIGHT / TINY_WIDTH)
        xs = torch.linspace(-1.0, 1.0, TINY_WIDTH).reshape(1, 1, -1)
        x = x * torch.exp(strength * (torch.cos(angle) * xs + torch.sin(angle) * ys))
    if "noise" in parts:
        x = x + config.noise_sigma * normal(n, TINY_HEIGHT, TINY_WIDTH)
    return x.clamp(0.0, 255.0).reshape(n, TINY_HEIGHT * TINY_WIDTH).contiguous()


def _shift(x: Tensor, most: int, generator: torch.Generator) -> Tensor:
    """Each image moved by its own (dy, dx) in [-most, most]², edges replicated."""
    n = x.shape[0]
    padded = torch.nn.functional.pad(x.unsqueeze(1), (most, most, most, most), mode="replicate")
    offsets = torch.randint(0, 2 * most + 1, (n, 2), generator=generator)
    rows = torch.arange(TINY_HEIGHT).reshape(1, -1, 1) + offsets[:, 0].reshape(-1, 1, 1)
    cols = torch.arange(TINY_WIDTH).reshape(1, 1, -1) + offsets[:, 1].reshape(-1, 1, 1)
    images = torch.arange(n).reshape(-1, 1, 1)
    return padded[:, 0][images, rows, cols]


def _zoom(x: Tensor, sigma: float, generator: torch.Generator) -> Tensor:
    """Each image scaled about its centre by its own ``exp(N(0, sigma²))``, bilinear, edges
    replicated (a scale above 1 magnifies)."""
    n = x.shape[0]
    scale = torch.exp(sigma * torch.randn(n, generator=generator, dtype=torch.float32))
    theta = torch.zeros(n, 2, 3, dtype=torch.float32)
    theta[:, 0, 0] = 1.0 / scale
    theta[:, 1, 1] = 1.0 / scale
    grid = torch.nn.functional.affine_grid(
        theta, [n, 1, TINY_HEIGHT, TINY_WIDTH], align_corners=False
    )
    out = torch.nn.functional.grid_sample(
        x.unsqueeze(1), grid, mode="bilinear", padding_mode="border", align_corners=False
    )
    return out[:, 0]


def _occlude(x: Tensor, fraction: float, generator: torch.Generator) -> Tensor:
    """Each image with one rectangle (sides up to ``fraction`` of the image's, anywhere)
    set to one grey level drawn uniformly in 0..255."""
    n = x.shape[0]
    u = torch.rand(n, 5, generator=generator)
    h = (u[:, 0] * fraction * TINY_HEIGHT).round()
    w = (u[:, 1] * fraction * TINY_WIDTH).round()
    top = (u[:, 2] * (TINY_HEIGHT - h + 1)).floor()
    left = (u[:, 3] * (TINY_WIDTH - w + 1)).floor()
    rows = torch.arange(TINY_HEIGHT, dtype=torch.float32).reshape(1, -1, 1)
    cols = torch.arange(TINY_WIDTH, dtype=torch.float32).reshape(1, 1, -1)
    inside = (
        (rows >= top.reshape(-1, 1, 1))
        & (rows < (top + h).reshape(-1, 1, 1))
        & (cols >= left.reshape(-1, 1, 1))
        & (cols < (left + w).reshape(-1, 1, 1))
    )
    return torch.where(inside, 255.0 * u[:, 4].reshape(-1, 1, 1), x)
