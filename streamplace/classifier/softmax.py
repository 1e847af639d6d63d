"""Softmax regression with weight decay: the head that turns DBN codes into a posterior.

Thesis §2.3.2.3 (Hasasneh 2012), eq. 2.27: minimize

    J(θ) = -1/m Σ_i Σ_j 1{y_i = j} log softmax(θ_j·x_i + b_j) + λ/2 Σ_ij θ_ij²

whose gradient is eq. 2.29, and read the posterior off eq. 2.30. The thesis steps plain
gradient descent (eq. 2.28); here the same convex cost is minimized with full-batch L-BFGS
in float64, which reaches the same optimum in a few hundred cheap steps and is
deterministic (no minibatches, no random draws; the start is all zeros). As in eq. 2.27,
whose sum runs from j = 0, the intercepts are decayed too: with λ > 0 the cost is strictly
convex, so the optimum is unique and finite even for a class with no training example.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from streamplace.classifier.configs import SoftmaxConfig


@dataclass(frozen=True, eq=False)
class Softmax:
    """A fitted softmax regression: ``P(y=j|x) = softmax(x @ weights + bias)_j`` (eq. 2.30)."""

    weights: Tensor  #: (D, R) float32
    bias: Tensor  #: (R,) float32

    @property
    def n_inputs(self) -> int:
        return int(self.weights.shape[0])

    @property
    def n_classes(self) -> int:
        return int(self.weights.shape[1])

    def posterior(self, codes: Tensor) -> Tensor:
        """The posterior over classes, (N, R) float64, for codes (N, D).

        Computed in float64 so that a row's result does not depend on the batch around it.
        """
        x = codes.to(torch.float64)
        logits = x @ self.weights.to(torch.float64) + self.bias.to(torch.float64)
        return torch.softmax(logits, dim=1)

    def tensors(self) -> dict[str, Tensor]:
        """The parameters by name, for the model file."""
        return {"weights": self.weights.contiguous(), "bias": self.bias.contiguous()}


def fit_softmax(
    codes: Tensor | NDArray[np.floating],
    labels: Tensor | NDArray[np.integer],
    n_classes: int,
    config: SoftmaxConfig | None = None,
) -> Softmax:
    """Fit eq. 2.27 on ``codes`` (N, D) with integer ``labels`` (N,) in ``[0, n_classes)``."""
    config = config or SoftmaxConfig()
    x = torch.as_tensor(codes).to(torch.float64)
    y = torch.as_tensor(labels).to(torch.int64)
    if x.ndim != 2:
        raise ValueError(f"codes must be (N, D), got shape {tuple(x.shape)}")
    if y.shape != (x.shape[0],):
        raise ValueError(f"labels must be ({x.shape[0]},), got shape {tuple(y.shape)}")
    if x.shape[0] == 0:
        raise ValueError("cannot fit a softmax on zero examples")
    if n_classes < 1 or int(y.min()) < 0 or int(y.max()) >= n_classes:
        raise ValueError(
            f"labels must lie in [0, {n_classes}), got [{int(y.min())}, {int(y.max())}]"
        )
    d = x.shape[1]
    weights = torch.zeros(d, n_classes, dtype=torch.float64, requires_grad=True)
    bias = torch.zeros(n_classes, dtype=torch.float64, requires_grad=True)
    decay = config.weight_decay
    optimizer = torch.optim.LBFGS(
        [weights, bias],
        lr=1.0,
        max_iter=config.max_iterations,
        tolerance_grad=config.tolerance,
        tolerance_change=1e-12,
        history_size=20,
        line_search_fn="strong_wolfe",
    )

    def closure() -> Tensor:
        optimizer.zero_grad()
        logits = x @ weights + bias
        penalty = (weights**2).sum() + (bias**2).sum()
        loss = torch.nn.functional.cross_entropy(logits, y) + 0.5 * decay * penalty
        loss.backward()  # type: ignore[no-untyped-call]
        return loss

    optimizer.step(closure)  # type: ignore[no-untyped-call]
    return Softmax(
        weights=weights.detach().to(torch.float32).contiguous(),
        bias=bias.detach().to(torch.float32).contiguous(),
    )
