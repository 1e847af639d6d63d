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
from streamplace.classifier.dbn import DBN, Normalizer
from streamplace.classifier.model import PlaceModel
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


@dataclass(frozen=True, eq=False)
class LabelledImages:
    """Tiny images ``pixels`` (N, 768, 0..255) with the class index of each (``labels``, N)."""

    pixels: NDArray[np.float32]
    labels: NDArray[np.int64]

    def tensors(self) -> tuple[Tensor, Tensor]:
        """The pixels (float32) and labels (int64) as contiguous tensors."""
        return (
            torch.from_numpy(np.ascontiguousarray(self.pixels, dtype=np.float32)),
            torch.from_numpy(np.ascontiguousarray(self.labels, dtype=np.int64)),
        )


def fine_tune(
    start: PlaceModel,
    frames: LabelledImages,
    config: FineTuneConfig,
    augmentation: AugmentConfig,
    *,
    held: LabelledImages | None = None,
    epochs: int | None = None,
    progress: bool = False,
    on_epoch: Callable[[int, float | None], None] | None = None,
) -> FineTuned:
    """Fine-tune the DBN and softmax of ``start`` (the frozen-code model) on ``frames``,
    early-stopped on the ``held`` frames (never varied).

    With ``epochs`` given, it trains exactly that many epochs and keeps the last weights:
    the refit on all frames once the held-out frames have chosen the epoch count. With no
    held-out frames and no ``epochs``, the training frames (as they are, and one varied
    copy each drawn once, as the held-out frames would be) decide when to stop, an epoch
    counting as better only when it lowers their cross-entropy by more than
    :data:`MIN_IMPROVEMENT`; at least one epoch runs, and the best epoch's weights are
    kept. ``progress`` shows a bar (module docstring); ``on_epoch(epoch, value)`` is
    called after each epoch (0-based) with the criterion's value (None when fixed).
    """
    training = _Training.of(start, frames, config, augmentation)
    if epochs is not None:
        return _fixed(training, epochs, progress, on_epoch)
    judged = _judged(frames, held, augmentation, config.seed, start.dbn.normalizer)
    return _early_stopped(training, judged, progress, on_epoch)


@dataclass
class _Training:
    """The network, its optimizer and the one generator of every draw (shuffle, variation,
    dropout), with the frames and the class weights of the loss J (module docstring)."""

    dbn: DBN
    net: _Network
    optimizer: torch.optim.Optimizer
    generator: torch.Generator
    x: Tensor
    y: Tensor
    weight: Tensor | None  #: each class's weight in J (balanced), or None
    config: FineTuneConfig
    augmentation: AugmentConfig

    @classmethod
    def of(
        cls,
        start: PlaceModel,
        frames: LabelledImages,
        config: FineTuneConfig,
        augmentation: AugmentConfig,
    ) -> _Training:
        generator = torch.Generator().manual_seed(config.seed)
        net = _Network(start.dbn, start.softmax)
        optimizer = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
        x, y = frames.tensors()
        classes = int(start.softmax.n_classes)
        weight = None
        if config.balanced:
            counts = torch.bincount(y, minlength=classes).to(torch.float32)
            weight = torch.where(counts > 0, counts.sum() / (classes * counts.clamp(min=1)), 0.0)
        return cls(start.dbn, net, optimizer, generator, x, y, weight, config, augmentation)

    def epoch(self) -> None:
        """One pass over the frames in a fresh order, in Adam steps of a batch each."""
        config, net = self.config, self.net
        order = torch.randperm(self.x.shape[0], generator=self.generator)
        net.train()
        for start in range(0, self.x.shape[0], config.batch_size):
            rows = order[start : start + config.batch_size]
            x = self.x[rows]
            if self.augmentation.enabled:
                x = augment(x, self.augmentation, self.generator)
            normalized = torch.from_numpy(self.dbn.normalizer(x.numpy()))
            logits = net(normalized, self.generator, config.dropout, config.input_dropout)
            loss = torch.nn.functional.cross_entropy(logits, self.y[rows], weight=self.weight)
            loss = loss + 0.5 * config.weight_decay * net.penalty()
            self.optimizer.zero_grad()
            loss.backward()  # type: ignore[no-untyped-call]
            self.optimizer.step()


@dataclass(frozen=True, eq=False)
class _Judged:
    """The frames whose mean cross-entropy decides when to stop (normalized), and by how
    much an epoch must lower it to count as better."""

    stopped_by: StoppedBy
    x: Tensor
    y: Tensor
    margin: float

    def loss(self, net: _Network) -> float:
        with torch.no_grad():
            return float(torch.nn.functional.cross_entropy(net(self.x), self.y))


def _judged(
    frames: LabelledImages,
    held: LabelledImages | None,
    augmentation: AugmentConfig,
    seed: int,
    normalize: Normalizer,
) -> _Judged:
    """The held-out frames, or the training frames when none are held out, each as it is
    and, with variation, as another condition might show it: one varied copy each, drawn
    once, so that every epoch is judged on the same frames."""
    stopped_by: StoppedBy = "held-out"
    if held is None or held.labels.size == 0:
        stopped_by, held = "training", frames  # nothing held out: the training frames judge
    raw, y = held.tensors()
    if augmentation.enabled and y.numel() > 0:
        varied = augment(raw, augmentation, torch.Generator().manual_seed(seed + 1))
        raw, y = torch.cat([raw, varied]), torch.cat([y, y])
    margin = MIN_IMPROVEMENT if stopped_by == "training" else 0.0
    return _Judged(stopped_by, torch.from_numpy(normalize(raw.numpy())), y, margin)


def _bar(total: int, progress: bool) -> tqdm[None]:
    return tqdm(total=total, desc="fine-tuning", unit="epoch", disable=not progress, leave=False)


def _fixed(
    training: _Training,
    epochs: int,
    progress: bool,
    on_epoch: Callable[[int, float | None], None] | None,
) -> FineTuned:
    """Exactly ``epochs`` epochs, the last weights kept (the refit)."""
    bar = _bar(epochs, progress)
    for epoch in range(epochs):
        training.epoch()
        bar.update(1)
        if on_epoch is not None:
            on_epoch(epoch, None)
    bar.close()
    run = FineTuneRun(epochs_run=epochs, kept=epochs, stopped_by="fixed")
    return FineTuned(*_unpack(training.dbn, _state(training.net)), epochs=epochs, run=run)


def _early_stopped(
    training: _Training,
    judged: _Judged,
    progress: bool,
    on_epoch: Callable[[int, float | None], None] | None,
) -> FineTuned:
    """At most ``max_epochs`` epochs, ended ``patience`` epochs after the best, whose
    weights are kept. The held-out frames start from the pretrained weights' loss (epoch 0
    may be kept); the training frames from none, so that at least one epoch is trained
    and kept."""
    config, net = training.config, training.net
    total = config.max_epochs
    best = judged.loss(net) if judged.stopped_by == "held-out" else math.inf
    best_state, best_epoch = _state(net), 0
    curve: list[float] = []
    bar = _bar(min(total, config.patience), progress)
    for epoch in range(total):
        training.epoch()
        value = judged.loss(net)
        curve.append(value)
        if value < best - judged.margin:
            best, best_state, best_epoch = value, _state(net), epoch + 1
        # the epoch by which patience ends the run unless the criterion improves again
        bar.total = min(total, best_epoch + config.patience)
        shown = {judged.stopped_by: f"{value:.4g}", "best": best_epoch, "max": str(total)}
        bar.set_postfix(shown, refresh=False)
        bar.update(1)
        if on_epoch is not None:
            on_epoch(epoch, value)
        if epoch + 1 - best_epoch >= config.patience:
            break
    bar.close()
    run = FineTuneRun(epochs_run=len(curve), kept=best_epoch, stopped_by=judged.stopped_by)
    return FineTuned(
        *_unpack(training.dbn, best_state),
        epochs=best_epoch,
        held_out_loss=tuple(curve) if judged.stopped_by == "held-out" else (),
        training_loss=tuple(curve) if judged.stopped_by == "training" else (),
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
