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
``patience`` epochs without improvement). With no held-out frames (a training set too small
to hold any out) the training frames themselves decide, the same way, so that
``max_epochs`` is always a maximum, except that an epoch is better only when it lowers
their cross-entropy by more than :data:`MIN_IMPROVEMENT`: a training loss may keep creeping
down for as long as the net grows more confident in frames it already classifies. Only a
refit, told its epoch count, runs a fixed number. Every random draw (shuffle, variation)
comes from one ``torch.Generator`` seeded by the config, so the same seed and thread count
give the same bits.

``progress`` shows a tqdm bar, as the RBMs' training does: its total is the epoch by which
early stopping ends the run unless the criterion improves again (``patience`` epochs after
the best; never more than ``max_epochs``), so its time estimate is that of the least
remaining work, and the postfix shows the criterion, the best epoch and ``max_epochs``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor
from tqdm import tqdm

from streamplace.classifier.augment import augment
from streamplace.classifier.configs import AugmentConfig, FineTuneConfig
from streamplace.classifier.dbn import DBN
from streamplace.classifier.rbm import RBM
from streamplace.classifier.softmax import Softmax

#: What ended a fine-tuning run: early stopping on the held-out frames, early stopping on
#: the training frames (none held out), or a fixed epoch count (the refit).
StoppedBy = Literal["held-out", "training", "fixed"]

#: Early stopping on the training frames counts an epoch as better only when it lowers
#: their mean cross-entropy by more than this (nats): 1e-4 is a change of 0.01% in the true
#: room's (geometric mean) probability, no better a model. Measured on two 40-frame logs,
#: none held out (768-256-128, weight decay 1e-4, patience 10): strict improvement ended
#: the runs after 137 and 252 epochs, this margin after 58 and 175, the cross-entropy then
#: 0.0017 and 0.0019 (against 0.0010 and 0.0012). The held-out frames keep strict
#: improvement, as measured before: on the demo's drive patience ended each run within 16
#: to 31 epochs, and no margin up to 1e-3 changed that; on a synthetic 120-frame log whose
#: held-out frames look like the training ones it ran 700 to 2700 epochs, a loss still
#: falling on frames the fit has not seen.
MIN_IMPROVEMENT = 1e-4


@dataclass(frozen=True)
class FineTuneRun:
    """How one fine-tuning ran."""

    epochs_run: int  #: epochs trained
    kept: int  #: the epoch whose weights were kept (1-based; 0: the pretrained ones)
    stopped_by: StoppedBy  #: what decided the epoch count


@dataclass(frozen=True)
class FineTuned:
    """The fine-tuned stack and head, with the curve that chose the epoch."""

    dbn: DBN
    softmax: Softmax
    epochs: int  #: the epoch whose weights were kept (1-based; 0: none improved on the start)
    held_out_loss: tuple[float, ...] = field(default=())  #: mean cross-entropy after each epoch
    #: with no held-out frames: the training frames' mean cross-entropy after each epoch
    training_loss: tuple[float, ...] = field(default=())
    run: FineTuneRun = FineTuneRun(0, 0, "fixed")  #: how it ran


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
    on_epoch: Callable[[int, float | None], None] | None = None,
) -> FineTuned:
    """Fine-tune ``dbn`` + ``softmax`` on tiny images ``pixels`` (N, 768, 0..255) with class
    indices ``labels``, early-stopped on ``held_pixels``/``held_labels`` (never varied).

    With ``epochs`` given, it trains exactly that many epochs and keeps the last weights:
    the refit on all frames once the held-out frames have chosen the epoch count. With no
    held-out frames and no ``epochs``, the training frames (as they are, and one varied
    copy each drawn once, as the held-out frames would be) decide when to stop, an epoch
    counting as better only when it lowers their cross-entropy by more than
    :data:`MIN_IMPROVEMENT`; at least one epoch runs, and the best epoch's weights are
    kept. ``progress`` shows a bar (module docstring); ``on_epoch(epoch, value)`` is
    called after each epoch (0-based) with the criterion's value (None when fixed).
    """
    generator = torch.Generator().manual_seed(config.seed)
    net = _Network(dbn, softmax)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    x_all = torch.from_numpy(np.ascontiguousarray(pixels, dtype=np.float32))
    y_all = torch.from_numpy(np.ascontiguousarray(labels, dtype=np.int64))
    normalize = dbn.normalizer
    held_raw = torch.from_numpy(np.ascontiguousarray(held_pixels, dtype=np.float32))
    held_y = torch.from_numpy(np.ascontiguousarray(held_labels, dtype=np.int64))
    stopped_by: StoppedBy = "fixed" if epochs is not None else "held-out"
    if stopped_by == "held-out" and held_y.numel() == 0:
        stopped_by = "training"  # nothing held out: the training frames judge
        held_raw, held_y = x_all, y_all
    margin = MIN_IMPROVEMENT if stopped_by == "training" else 0.0
    if augmentation.enabled and held_y.numel() > 0:
        # the held-out frames as they are and as another condition might show them: one
        # varied copy each, drawn once, so every epoch is judged on the same frames
        varied = augment(held_raw, augmentation, torch.Generator().manual_seed(config.seed + 1))
        held_raw = torch.cat([held_raw, varied])
        held_y = torch.cat([held_y, held_y])
    held_x = torch.from_numpy(normalize(held_raw.numpy()))
    fixed = stopped_by == "fixed"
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

    # the held-out frames start from the pretrained weights' loss (epoch 0 may be kept);
    # the training frames from none, so that at least one epoch is trained and kept
    best = held_loss() if stopped_by == "held-out" else math.inf
    best_state = _state(net)
    best_epoch = 0
    curve: list[float] = []
    ran = 0
    bar = tqdm(
        total=total if fixed else min(total, config.patience),
        desc="fine-tuning",
        unit="epoch",
        disable=not progress,
        leave=False,
    )
    for epoch in range(total):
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
        ran = epoch + 1
        if fixed:
            bar.update(1)
            if on_epoch is not None:
                on_epoch(epoch, None)
            continue
        value = held_loss()
        curve.append(value)
        if value < best - margin:
            best, best_state, best_epoch = value, _state(net), epoch + 1
        # the epoch by which patience ends the run unless the criterion improves again
        bar.total = min(total, best_epoch + config.patience)
        shown = {stopped_by: f"{value:.4g}", "best": best_epoch, "max": str(total)}
        bar.set_postfix(shown, refresh=False)
        bar.update(1)
        if on_epoch is not None:
            on_epoch(epoch, value)
        if epoch + 1 - best_epoch >= config.patience:
            break
    bar.close()
    if fixed:
        best_state, best_epoch = _state(net), total
    run = FineTuneRun(epochs_run=ran, kept=best_epoch, stopped_by=stopped_by)
    return FineTuned(
        *_unpack(dbn, best_state),
        epochs=best_epoch,
        held_out_loss=tuple(curve) if stopped_by == "held-out" else (),
        training_loss=tuple(curve) if stopped_by == "training" else (),
        run=run,
    )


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
