"""Procedural, tileable textures for the twin's walls, floors, ceilings and furniture.

Every texture is a ``(TEXTURE_SIZE, TEXTURE_SIZE, 3)`` float32 albedo in [0, 1], made from
an explicit :class:`numpy.random.Generator`, and tiles seamlessly (noise is synthesized in
the Fourier domain, so it is periodic by construction). One texture covers one metre of
surface, so a 64-texel texture has a texel every 1.6 cm.
"""

from __future__ import annotations

import colorsys
import hashlib
import itertools

import numpy as np
import numpy.typing as npt

#: Texels per side of every texture (one texture spans one metre).
TEXTURE_SIZE = 64

Texture = npt.NDArray[np.float32]
RGB = tuple[float, float, float]


def stable_seed(*parts: str | int) -> int:
    """A 63-bit seed from text parts via BLAKE2b: stable across runs, machines and Python
    versions (unlike :func:`hash`), so a (lab, room label) pair always gets the same look."""
    digest = hashlib.blake2b("\x1f".join(str(p) for p in parts).encode(), digest_size=8)
    return int.from_bytes(digest.digest(), "little") >> 1


def hsv(h: float, s: float, v: float) -> RGB:
    """An RGB triple from hue (turns), saturation and value, all in [0, 1]."""
    r, g, b = colorsys.hsv_to_rgb(h % 1.0, float(np.clip(s, 0, 1)), float(np.clip(v, 0, 1)))
    return (r, g, b)


def noise(rng: np.random.Generator, beta: float = 2.0, size: int = TEXTURE_SIZE) -> Texture:
    """Tileable 1/f^beta noise, zero mean and unit standard deviation, shape (size, size)."""
    fy = np.fft.fftfreq(size)[:, None]
    fx = np.fft.rfftfreq(size)[None, :]
    radius = np.sqrt(fx * fx + fy * fy)
    radius[0, 0] = 1.0
    amp = radius ** (-beta / 2.0)
    amp[0, 0] = 0.0
    spectrum = amp * (rng.standard_normal(amp.shape) + 1j * rng.standard_normal(amp.shape))
    field = np.fft.irfft2(spectrum, s=(size, size))
    std = float(field.std()) or 1.0
    out: Texture = ((field - field.mean()) / std).astype(np.float32)
    return out


def _colorize(base: RGB, shade: npt.NDArray[np.float32]) -> Texture:
    """Albedo = base colour scaled per texel by ``shade`` (around 1), clipped to [0, 1]."""
    out: Texture = np.clip(
        np.asarray(base, np.float32)[None, None, :] * shade[:, :, None], 0.0, 1.0
    ).astype(np.float32)
    return out


def paint(rng: np.random.Generator, base: RGB, roughness: float = 0.04) -> Texture:
    """Painted plaster: the base colour with faint low-frequency blotches."""
    return _colorize(base, 1.0 + roughness * noise(rng, 2.5))


def wallpaper(rng: np.random.Generator, base: RGB, stripes: int, contrast: float) -> Texture:
    """Vertical stripes (``stripes`` per metre) over light noise, as in office wallpaper."""
    u = np.arange(TEXTURE_SIZE, dtype=np.float32) / TEXTURE_SIZE
    band = np.where(np.sin(2 * np.pi * stripes * u) > 0, 1.0 + contrast, 1.0 - contrast)
    shade = band[None, :].astype(np.float32) + 0.03 * noise(rng, 2.0)
    return _colorize(base, shade.astype(np.float32))


def planks(rng: np.random.Generator, base: RGB, boards: int = 5) -> Texture:
    """Wooden boards along one axis, each a little lighter or darker, with grain."""
    n = TEXTURE_SIZE
    board_shade = 1.0 + 0.10 * rng.standard_normal(boards).astype(np.float32)
    rows = (np.arange(n) * boards) // n
    raw = noise(rng, 1.2)
    grain = 0.5 * (raw + np.roll(raw, 1, axis=1) + np.roll(raw, 2, axis=1)) / 1.5
    shade = board_shade[rows][:, None] + 0.06 * grain
    gaps = (np.arange(n) * boards) % n < boards
    shade[gaps, :] *= 0.65
    return _colorize(base, shade.astype(np.float32))


def tiles(rng: np.random.Generator, base: RGB, per_metre: int, grout: RGB) -> Texture:
    """Square tiles, ``per_metre`` to a side, with grout lines and slight per-tile tone."""
    n = TEXTURE_SIZE
    idx = (np.arange(n) * per_metre) // n
    tone = 1.0 + 0.05 * rng.standard_normal((per_metre, per_metre)).astype(np.float32)
    shade = tone[idx][:, idx] + 0.02 * noise(rng, 2.0)
    tex = _colorize(base, shade.astype(np.float32))
    line = (np.arange(n) * per_metre) % n < max(1, per_metre // 2)
    tex[line, :, :] = grout
    tex[:, line, :] = grout
    return tex


def carpet(rng: np.random.Generator, base: RGB, speckle: float = 0.12) -> Texture:
    """Carpet: the base colour with strong high-frequency speckle."""
    return _colorize(base, 1.0 + speckle * noise(rng, 0.3) + 0.05 * noise(rng, 2.0))


def concrete(rng: np.random.Generator, base: RGB) -> Texture:
    """Bare concrete or stone: mid-frequency mottling."""
    return _colorize(base, 1.0 + 0.10 * noise(rng, 1.8))


def ceiling_panels(rng: np.random.Generator, base: RGB, lamp: bool) -> Texture:
    """Suspended-ceiling panels (a grid of 0.5 m), with a lamp panel in the middle if asked."""
    n = TEXTURE_SIZE
    tex = np.minimum(_colorize(base, 1.0 + 0.03 * noise(rng, 1.0)), 0.97)
    line = np.arange(n) % (n // 2) < 1
    tex[line, :, :] *= 0.8
    tex[:, line, :] *= 0.8
    if lamp:
        lo, hi = n // 4, 3 * n // 4
        tex[lo:hi, lo + 4 : hi - 4, :] = 1.0
    return tex


def poster(wall: Texture, palette_seed: int) -> Texture:
    """Hang a poster or picture (random blocks of colour) on a copy of a wall texture.

    Posters are what tells one office from its look-alike neighbour, as in COLD."""
    prng = np.random.default_rng(palette_seed)
    out = wall.copy()
    n = TEXTURE_SIZE
    h0, w0 = int(prng.integers(n // 6, n // 3)), int(prng.integers(n // 8, n // 3))
    h1, w1 = h0 + int(prng.integers(n // 4, n // 2)), w0 + int(prng.integers(n // 4, n // 2))
    blocks = int(prng.integers(2, 5))
    cut = np.sort(prng.integers(h0 + 1, h1, size=blocks - 1))
    edges = [h0, *cut.tolist(), h1]
    for a, b in itertools.pairwise(edges):
        colour = hsv(
            float(prng.random()), 0.3 + 0.6 * float(prng.random()), 0.3 + 0.7 * float(prng.random())
        )
        out[a:b, w0:w1, :] = colour
    out[h0:h1, w0, :] *= 0.3
    out[h0:h1, w1 - 1, :] *= 0.3
    return out


def flat(base: RGB, rng: np.random.Generator, grain: float = 0.02) -> Texture:
    """A nearly uniform surface (plastic, metal, cloth) with a trace of noise."""
    return _colorize(base, 1.0 + grain * noise(rng, 1.5))


def screen(rng: np.random.Generator, tint: RGB) -> Texture:
    """A monitor: dark bezel around a lit, text-like screen."""
    n = TEXTURE_SIZE
    tex = np.full((n, n, 3), 0.08, np.float32)
    body = _colorize(tint, 1.0 + 0.15 * (noise(rng, 0.5) > 0.8).astype(np.float32))
    inner = (slice(n // 8, 7 * n // 8), slice(n // 10, 9 * n // 10))
    tex[inner] = body[inner]
    return tex


def books(rng: np.random.Generator) -> Texture:
    """A shelf full of books: narrow vertical spines of varied colour, in rows of 0.33 m."""
    n = TEXTURE_SIZE
    tex = np.empty((n, n, 3), np.float32)
    x = 0
    while x < n:
        w = int(rng.integers(2, 6))
        tex[:, x : x + w, :] = hsv(
            float(rng.random()), 0.2 + 0.6 * float(rng.random()), 0.25 + 0.6 * float(rng.random())
        )
        x += w
    shelf = (np.arange(n) % (n // 3)) < 2
    tex[shelf, :, :] = 0.35
    return tex


#: Wall designs; a wall texture spans the whole wall height (row 0 at the ceiling).
WALL_DESIGNS: tuple[str, ...] = ("plain", "dado", "rail", "stripes", "panels", "tiles")


def wall(
    rng: np.random.Generator, base: RGB, accent: RGB, design: str, height: float = 2.6
) -> Texture:
    """A wall from floor to ceiling, one metre wide: paint, wallpaper or tiles with a dado,
    a rail or panels in the accent colour, and a dark skirting board."""
    n = TEXTURE_SIZE
    h = (n - 1 - np.arange(n) + 0.5) / n * height  # height of each texture row, metres
    if design == "stripes":
        tex = wallpaper(rng, base, int(rng.integers(3, 8)), 0.08)
    elif design == "panels":
        tex = planks(rng, base, int(rng.integers(2, 4))).transpose(1, 0, 2).copy()
    elif design == "tiles":
        tex = paint(rng, base)
        tiled = tiles(rng, accent, 5, (0.85, 0.85, 0.85))
        low = h < 1.8
        tex[low] = np.tile(tiled, (2, 1, 1))[: int(low.sum())]
    else:
        tex = paint(rng, base)
    if design == "dado":
        tex[h < 0.9] = _colorize(accent, 1.0 + 0.03 * noise(rng, 2.0))[h < 0.9]
        tex[(h >= 0.9) & (h < 0.96)] = np.asarray(accent, np.float32) * 0.7
    elif design == "rail":
        tex[(h >= 0.95) & (h < 1.1)] = accent
    tex[h < 0.08] = np.asarray(base, np.float32) * 0.35
    return np.clip(tex, 0.0, 1.0).astype(np.float32)
