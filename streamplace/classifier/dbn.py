"""A deep belief network trained greedily, layer by layer, on normalized tiny images.

Thesis (Hasasneh 2012) §5.4: the tiny images (32x24 = 768 pixels) are either locally
normalized (per image, §3.3.2) or ZCA-whitened (fitted on the training set, §3.3.1,
eq. 3.3); a Gaussian-Bernoulli RBM (sigma = 1) maps the 768 pixels to 256 hidden units, a
Bernoulli-Bernoulli RBM is then trained on the first layer's hidden *probabilities* and maps
them to 128 units, and the code of an image is the top layer's real-valued probabilities
(not samples). The network is 768-256-128 in the thesis (§5.2.2) with 300 and 100 epochs.

The RBMs themselves live in :mod:`streamplace.classifier.rbm`; the tiny images and normalizations in
:mod:`streamplace.classifier.features`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from streamplace.classifier.configs import N_PIXELS, DBNConfig
from streamplace.classifier.features import (
    TINY_HEIGHT,
    TINY_WIDTH,
    ZCA,
    Normalization,
    local_normalize,
)
from streamplace.classifier.rbm import RBM, train_rbm


@dataclass(frozen=True, eq=False)
class Normalizer:
    """Local normalization, optionally followed by ZCA whitening with its fitted parameters.

    Whitening comes after local normalization (Coates et al. 2011) so that ε has the same
    meaning whatever the lighting of the training run, and both variants see images of
    zero mean and unit variance.
    """

    kind: Normalization
    zca: ZCA | None = None

    def __post_init__(self) -> None:
        if (self.kind == "zca") != (self.zca is not None):
            raise ValueError("a ZCA normalizer needs its ZCA parameters, and only it")

    @classmethod
    def fit(cls, pixels: NDArray[np.float32], kind: Normalization, epsilon: float) -> Normalizer:
        """Fit on the training pixels (N, 768); local normalization has nothing to fit.

        The first RBM has Gaussian visible units with sigma = 1, which assumes data of unit
        variance. ZCA with ε leaves each direction with variance λ/(λ + ε) < 1 (about 0.26
        per pixel on twin logs with ε = 0.1), and on such data the first layer's weights
        hardly grow and its hidden probabilities hardly vary between frames (std 0.01
        after 20 epochs, against 0.27 once rescaled). So the whitening matrix is scaled
        to give the training images a mean per-pixel variance of 1.
        """
        if kind == "zca":
            normalized = local_normalize(pixels)
            zca = ZCA.fit(normalized, epsilon=epsilon)
            variance = float(zca.transform(normalized).astype(np.float64).var(axis=0).mean())
            scale = 1.0 / np.sqrt(variance) if variance > 0 else 1.0
            matrix = np.ascontiguousarray(zca.matrix * np.float32(scale), dtype=np.float32)
            return cls(kind, ZCA(mean=zca.mean, matrix=matrix, epsilon=zca.epsilon))
        return cls(kind)

    def __call__(self, pixels: NDArray[np.float32]) -> NDArray[np.float32]:
        """Normalize tiny images given as (N, 768) rows, each image on its own."""
        normalized = local_normalize(pixels)
        if self.zca is not None:
            return self.zca.transform(normalized)
        return normalized


@dataclass(frozen=True, eq=False)
class DBN:
    """A trained stack: the normalization and the RBMs, bottom up."""

    config: DBNConfig
    normalizer: Normalizer
    rbms: tuple[RBM, ...] = field(default_factory=tuple)

    @property
    def code_size(self) -> int:
        return self.config.layers[-1]

    def code(self, pixels: NDArray[np.float32]) -> Tensor:
        """The code of each tiny image (N, 768): the top layer's probabilities, float64.

        Propagates mean-field probabilities p(h=1|v) = sigmoid(vW + c) up the stack (§5.4), in
        float64 so that a frame's code does not depend on the batch it comes in.
        """
        v = torch.from_numpy(np.ascontiguousarray(self.normalizer(pixels), dtype=np.float64))
        for rbm in self.rbms:
            w = rbm.weights.to(torch.float64)
            c = rbm.hidden_bias.to(torch.float64)
            v = torch.sigmoid(v @ w + c)
        return v


EpochHook = Callable[[int, int, float], None]


def train_dbn(
    pixels: NDArray[np.float32],
    config: DBNConfig,
    *,
    progress: bool = False,
    on_epoch: EpochHook | None = None,
) -> tuple[DBN, list[list[float]]]:
    """Train the stack greedily on tiny images (N, 768) float32 in 0..255.

    Layer 1 sees the normalized pixels; layer i+1 sees layer i's hidden probabilities
    (thesis §5.4). Returns the DBN and the reconstruction error per epoch of each layer.
    ``on_epoch(layer, epoch, error)`` is called after every epoch.
    """
    if pixels.ndim != 2 or pixels.shape[1] != N_PIXELS:
        raise ValueError(f"pixels must be (N, {N_PIXELS}), got shape {pixels.shape}")
    if pixels.shape[0] == 0:
        raise ValueError("cannot train a DBN on zero images")
    normalizer = Normalizer.fit(pixels, config.normalization, config.zca_epsilon)
    data = torch.from_numpy(np.ascontiguousarray(normalizer(pixels), dtype=np.float32))
    rbms: list[RBM] = []
    errors: list[list[float]] = []
    for layer, rbm_config in enumerate(config.rbm_configs()):
        hook = _layer_hook(on_epoch, layer)
        rbm, curve = train_rbm(data, rbm_config, progress=progress, on_epoch=hook)
        rbms.append(rbm)
        errors.append(list(curve))
        with torch.no_grad():
            data = rbm.hidden_probabilities(data).contiguous()
    return DBN(config, normalizer, tuple(rbms)), errors


def _layer_hook(on_epoch: EpochHook | None, layer: int) -> Callable[[int, float], None] | None:
    if on_epoch is None:
        return None

    def hook(epoch: int, error: float) -> None:
        on_epoch(layer, epoch, error)

    return hook


def as_pixels(images: NDArray[np.floating] | Sequence[NDArray[np.floating]]) -> NDArray[np.float32]:
    """Tiny images as (N, 768) float32 rows, from (N, 24, 32), (24, 32), (N, 768) or (768,)."""
    array = np.asarray(images, dtype=np.float32)
    if array.shape in ((TINY_HEIGHT, TINY_WIDTH), (N_PIXELS,)):
        array = array.reshape(1, N_PIXELS)
    elif array.ndim == 3 and array.shape[1:] == (TINY_HEIGHT, TINY_WIDTH):
        array = array.reshape(array.shape[0], N_PIXELS)
    elif not (array.ndim == 2 and array.shape[1] == N_PIXELS):
        raise ValueError(
            f"tiny images must be (N, {TINY_HEIGHT}, {TINY_WIDTH}) or (N, {N_PIXELS}), "
            f"got shape {array.shape}"
        )
    return np.ascontiguousarray(array)
