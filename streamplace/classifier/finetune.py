"""Discriminative fine-tuning of the pretrained DBN with its softmax, by backpropagation.

Thesis §2.4.6 (Hasasneh 2012, after Hinton et al. 2006): "this efficient, greedy learning can
be followed by, or combined with, other learning procedures that fine-tune all of the weights
to improve the discriminative performance of the whole network". The thesis's experiments
keep the codes frozen (§5.4); here the greedily pretrained stack becomes a sigmoid MLP,

    h_1 = sigmoid(W_1ᵀ n(x) + c_1),  h_2 = sigmoid(W_2ᵀ h_1 + c_2),  p(r | x) = softmax(θᵀ h_2 + b)

(``n`` the normalization of §3.3, the W and c of each RBM, eq. 2.42; θ and b the softmax head of
eq. 2.30 fitted on the frozen codes first), and every weight is trained on

    J = -1/m Σ_i log p(y_i | x̃_i) + λ/2 (Σ_l ||W_l||² + ||θ||²)

with Adam (Kingma & Ba 2015) on minibatches, ``x̃_i`` a varied copy of the training image
(:mod:`streamplace.classifier.augment`) drawn afresh each epoch, so memory stays that of the
training images. The held-out frames decide when to stop: after each epoch their mean
cross-entropy is measured, and the weights of the best epoch are kept (early stopping, with
``patience`` epochs without improvement). Every random draw (shuffle, variation) comes from
one ``torch.Generator`` seeded by the config, so the same seed and thread count give the same
bits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor
from tqdm import tqdm

from streamplace.classifier.augment import AugmentConfig, augment
from streamplace.classifier.configs import FineTuneConfig as FineTuneConfig
from streamplace.classifier.dbn import DBN
from streamplace.classifier.rbm import RBM
from streamplace.classifier.softmax import Softmax


@dataclass(frozen=True)
class FineTuned:
    """The fine-tuned stack and head, with the held-out curve that chose the epoch."""

    dbn: DBN
    softmax: Softmax
    epochs: int  #: the epoch whose weights were kept (1-based; 0: none improved on the start)
    held_out_loss: tuple[float, ...] = field(default=())  #: mean cross-entropy after each epoch


class _Network(torch.nn.Module):
    """The stack as a sigmoid MLP; parameters are float32 copies of the RBMs' and the head's."""

    def __init__(self, dbn: DBN, softmax: Softmax) -> None:
        super().__init__()
        self.weights = torch.nn.ParameterList(
            [torch.nn.Parameter(r.weights.detach().clone()) for r in dbn.rbms]
            + [torch.nn.Parameter(softmax.weights.detach().clone().to(torch.float32))]
        )
        self.biases = torch.nn.ParameterList(
            [torch.nn.Parameter(r.hidden_bias.detach().clone()) for r in dbn.rbms]
            + [torch.nn.Parameter(softmax.bias.detach().clone().to(torch.float32))]
        )

    def forward(
        self,
        x: Tensor,
        generator: torch.Generator | None = None,
        dropout: float = 0.0,
        input_dropout: float = 0.0,
    ) -> Tensor:
        """Logits of normalized images (N, 768); with a ``generator``, units are dropped
        (inverted dropout: the kept ones scaled by 1 / (1 - rate))."""
        layers = len(self.weights)
        if generator is not None and input_dropout > 0:
            x = _drop(x, input_dropout, generator)
        for i, (w, c) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.addmm(c, x, w)
            if i < layers - 1:
                x = torch.sigmoid(x)
                if generator is not None and dropout > 0:
                    x = _drop(x, dropout, generator)
        return x

    def penalty(self) -> Tensor:
        total = torch.zeros(())
        for w in self.weights:
            total = total + (w**2).sum()
        return total


def fine_tune(
    dbn: DBN,
    softmax: Softmax,
    pixels: NDArray[np.float32],
    labels: NDArray[np.int64],
    held_pixels: NDArray[np.float32],
    held_labels: NDArray[np.int64],
    config: FineTuneConfig,
    augmentation: AugmentConfig,
    *,
    progress: bool = False,
    epochs: int | None = None,
) -> FineTuned:
    """Fine-tune ``dbn`` + ``softmax`` on tiny images ``pixels`` (N, 768, 0..255) with class
    indices ``labels``, early-stopped on ``held_pixels``/``held_labels`` (never varied).

    With no held-out frames, or with ``epochs`` given, it trains exactly ``epochs`` (or
    ``config.max_epochs``) epochs and keeps the last weights: the refit on all frames once
    the held-out frames have chosen the epoch count.
    """
    generator = torch.Generator().manual_seed(config.seed)
    net = _Network(dbn, softmax)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    x_all = torch.from_numpy(np.ascontiguousarray(pixels, dtype=np.float32))
    y_all = torch.from_numpy(np.ascontiguousarray(labels, dtype=np.int64))
    normalize = dbn.normalizer
    held_raw = torch.from_numpy(np.ascontiguousarray(held_pixels, dtype=np.float32))
    held_y = torch.from_numpy(np.ascontiguousarray(held_labels, dtype=np.int64))
    if augmentation.enabled and held_y.numel() > 0:
        # the held-out frames as they are and as another condition might show them: one
        # varied copy each, drawn once, so every epoch is judged on the same frames
        varied = augment(held_raw, augmentation, torch.Generator().manual_seed(config.seed + 1))
        held_raw = torch.cat([held_raw, varied])
        held_y = torch.cat([held_y, held_y])
    held_x = torch.from_numpy(normalize(held_raw.numpy()))
    fixed = epochs is not None or held_y.numel() == 0
    total = epochs if epochs is not None else config.max_epochs
    n = x_all.shape[0]
    classes = int(softmax.n_classes)
    counts = torch.bincount(y_all, minlength=classes).to(torch.float32)
    weight = None
    if config.balanced:
        weight = torch.where(counts > 0, counts.sum() / (classes * counts.clamp(min=1)), 0.0)

    def held_loss() -> float:
        with torch.no_grad():
            return float(torch.nn.functional.cross_entropy(net(held_x), held_y))

    best = math.inf if fixed else held_loss()
    best_state = _state(net)
    best_epoch = 0
    curve: list[float] = []
    bar = tqdm(range(total), desc="fine-tuning", unit="epoch", disable=not progress, leave=False)
    for epoch in bar:
        order = torch.randperm(n, generator=generator)
        net.train()
        for start in range(0, n, config.batch_size):
            rows = order[start : start + config.batch_size]
            x = x_all[rows]
            if augmentation.enabled:
                x = augment(x, augmentation, generator)
            normalized = torch.from_numpy(normalize(x.numpy()))
            logits = net(normalized, generator, config.dropout, config.input_dropout)
            loss = torch.nn.functional.cross_entropy(logits, y_all[rows], weight=weight)
            loss = loss + 0.5 * config.weight_decay * net.penalty()
            optimizer.zero_grad()
            loss.backward()  # type: ignore[no-untyped-call]
            optimizer.step()
        if fixed:
            continue
        value = held_loss()
        curve.append(value)
        bar.set_postfix(held_out=f"{value:.3f}")
        if value < best:
            best, best_state, best_epoch = value, _state(net), epoch + 1
        elif epoch + 1 - best_epoch >= config.patience:
            break
    bar.close()
    if fixed:
        best_state, best_epoch = _state(net), total
    return FineTuned(*_unpack(dbn, best_state), epochs=best_epoch, held_out_loss=tuple(curve))


def _drop(x: Tensor, rate: float, generator: torch.Generator) -> Tensor:
    keep = torch.rand(x.shape, generator=generator) >= rate
    return x * keep / (1.0 - rate)


def _state(net: _Network) -> list[tuple[Tensor, Tensor]]:
    return [
        (w.detach().clone(), c.detach().clone())
        for w, c in zip(net.weights, net.biases, strict=True)
    ]


def _unpack(dbn: DBN, state: list[tuple[Tensor, Tensor]]) -> tuple[DBN, Softmax]:
    rbms = tuple(
        RBM(rbm.config, w.contiguous(), rbm.visible_bias.clone(), c.contiguous())
        for rbm, (w, c) in zip(dbn.rbms, state[:-1], strict=True)
    )
    head_w, head_b = state[-1]
    return (
        DBN(dbn.config, dbn.normalizer, rbms),
        Softmax(weights=head_w.contiguous(), bias=head_b.contiguous()),
    )
