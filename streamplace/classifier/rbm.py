"""Restricted Boltzmann machines trained by contrastive divergence, written for speed on a CPU.

Implements the RBMs of Hasasneh (2012), chapters 2-3 and §5.4:

* **Gaussian-Bernoulli** (first DBN layer): visible units are linear with unit-variance
  Gaussian noise on normalized data, p(v | h) = N(b + W h, 1) (thesis eq. 2.44 with sigma = 1),
  hidden units p(h_j = 1 | v) = sigmoid(c_j + Σ_i w_ij v_i) (eq. 2.42).
* **Bernoulli-Bernoulli** (upper layers): p(v_i = 1 | h) = sigmoid(b_i + Σ_j w_ij h_j) (eq. 2.43).

Training is CD-k (Hinton 2002; thesis Algorithm 2), k = 1 by default, with minibatches drawn
in a shuffled order each epoch, momentum μ on the weight increments (0.5 for the first epochs,
then 0.9; §3.4.5, eq. 3.7), L2 weight decay on the weights only (§3.4.6, eq. 3.8) and the
sparsity penalty of Lee et al. (2008) (§3.4.7, eq. 3.12-3.14; eq. 14-16 of the French
summary). Per minibatch of size m:

    winc ← μ·winc + η·[(⟨v⁰ h⁰⟩ - ⟨vⁿ hⁿ⟩)/m - λ_wd·W]            (eq. 3.8)
    W    ← W + winc + λ_sp · v̄⁰ ⊗ (p - q)                          (eq. 3.13)
    b    ← b + η·(⟨v⁰⟩ - ⟨vⁿ⟩)/m                                    (Alg. 2, line 17)
    c    ← c + η·(⟨h⁰⟩ - ⟨hⁿ⟩)/m + λ_sp · (p - q)                  (eq. 3.14)

with q_j = (1/m) Σ_l p(h_j = 1 | v⁰⁽ˡ⁾) the minibatch mean activation, p the sparsity target
and λ_sp the sparsity cost. The penalty term follows the thesis in sign convention (it pulls
q towards p) and in scale (λ_sp outside the learning rate). For the weights the thesis prints
the same per-unit term for every w_ij; we apply the gradient of the penalty through the
hidden unit's total input, dropping the sigmoid' factor as Hinton (2010, §11.3) does, which
multiplies that term by the minibatch mean input v̄⁰_i (on locally normalized data a term
constant over i would leave every hidden input unchanged).

Phases (thesis Algorithm 2): the positive statistics use the hidden *probabilities* h⁰; the
hidden states that drive the reconstruction are *sampled*; the negative visible state vⁿ is a
*sample* v̄¹ + N(0, 1) for Gaussian units (line 8) and the probabilities for Bernoulli units
(Hinton 2010, §3.2) unless ``RBMConfig.negative_visible`` says otherwise; the negative hidden
statistics use probabilities. The reconstruction error reported per epoch is the mean squared
difference between v⁰ and the mean reconstruction E[v¹ | h⁰ sampled], per visible unit.

No autograd: every update is an explicit in-place BLAS call (``addmm_``) on preallocated
buffers, random numbers come from one seeded ``torch.Generator``, and the error is accumulated
as a tensor (one host sync per epoch), so the same seed gives bitwise-identical weights.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import torch
from tqdm import tqdm

from streamplace.classifier.configs import RBMConfig
from streamplace.errors import ConfigError, ModelError

TENSOR_NAMES: tuple[str, ...] = ("weights", "visible_bias", "hidden_bias")


def _rows_stable(v: torch.Tensor) -> tuple[torch.Tensor, int]:
    """Pad a lone row to two: BLAS uses GEMV for one row, with rounding that differs from GEMM."""
    n = v.shape[0]
    return (torch.cat([v, v]) if n == 1 else v), n


class RBM:
    """A trained RBM: weights (V, H) and biases, float32 on the CPU."""

    config: RBMConfig
    weights: torch.Tensor
    visible_bias: torch.Tensor
    hidden_bias: torch.Tensor

    def __init__(
        self,
        config: RBMConfig,
        weights: torch.Tensor,
        visible_bias: torch.Tensor,
        hidden_bias: torch.Tensor,
    ) -> None:
        v, h = config.n_visible, config.n_hidden
        shapes = {"weights": (v, h), "visible_bias": (v,), "hidden_bias": (h,)}
        given = {"weights": weights, "visible_bias": visible_bias, "hidden_bias": hidden_bias}
        for name, tensor in given.items():
            if tuple(tensor.shape) != shapes[name]:
                raise ModelError(
                    f"RBM tensor {name} has shape {tuple(tensor.shape)}, "
                    f"the configuration needs {shapes[name]}."
                )
            if tensor.dtype != torch.float32:
                raise ModelError(f"RBM tensor {name} is {tensor.dtype}, expected torch.float32.")
            if not bool(torch.isfinite(tensor).all()):
                raise ModelError(f"RBM tensor {name} contains NaN or infinite values.")
        self.config = config
        self.weights = weights.contiguous()
        self.visible_bias = visible_bias.contiguous()
        self.hidden_bias = hidden_bias.contiguous()

    def _check_visible(self, v: torch.Tensor) -> torch.Tensor:
        if v.ndim != 2 or v.shape[1] != self.config.n_visible:
            raise ConfigError(
                f"RBM expects (N, {self.config.n_visible}) visible data, "
                f"got shape {tuple(v.shape)}."
            )
        return v.to(torch.float32)

    def hidden_probabilities(self, v: torch.Tensor) -> torch.Tensor:
        """p(h = 1 | v) = sigmoid(c + v W) of (N, V) rows (eq. 2.42); a row alone: same bits."""
        with torch.no_grad():
            rows, n = _rows_stable(self._check_visible(v))
            out = torch.addmm(self.hidden_bias, rows, self.weights).sigmoid_()
            return out[:n].clone() if out.shape[0] != n else out

    def visible_mean(self, h: torch.Tensor) -> torch.Tensor:
        """E[v | h]: b + h Wᵀ if Gaussian (eq. 2.44), sigmoid(b + h Wᵀ) if Bernoulli (eq. 2.43)."""
        if h.ndim != 2 or h.shape[1] != self.config.n_hidden:
            raise ConfigError(
                f"RBM expects (N, {self.config.n_hidden}) hidden data, got {tuple(h.shape)}."
            )
        with torch.no_grad():
            rows, n = _rows_stable(h.to(torch.float32))
            out = torch.addmm(self.visible_bias, rows, self.weights.T)
            if self.config.visible == "bernoulli":
                out.sigmoid_()
            return out[:n].clone() if out.shape[0] != n else out

    def reconstruct(self, v: torch.Tensor) -> torch.Tensor:
        """Mean-field reconstruction E[v | h = p(h | v)] of (N, V) rows."""
        return self.visible_mean(self.hidden_probabilities(v))

    def reconstruction_error(self, v: torch.Tensor) -> float:
        """Mean squared difference per visible unit between ``v`` and its reconstruction."""
        v32 = self._check_visible(v)
        return float(torch.mean((v32 - self.reconstruct(v32)) ** 2))

    def tensors(self) -> dict[str, torch.Tensor]:
        """The parameters by name, for a model file (``safetensors`` or ``weights_only``)."""
        return {
            "weights": self.weights,
            "visible_bias": self.visible_bias,
            "hidden_bias": self.hidden_bias,
        }

    @classmethod
    def from_tensors(cls, config: RBMConfig, tensors: Mapping[str, torch.Tensor]) -> RBM:
        """Rebuild from :meth:`tensors`; missing, extra or misshapen tensors raise ModelError."""
        missing = [name for name in TENSOR_NAMES if name not in tensors]
        extra = sorted(set(tensors) - set(TENSOR_NAMES))
        if missing or extra:
            raise ModelError(f"RBM tensors: missing {missing}, unexpected {extra}.")
        return cls(
            config,
            tensors["weights"].detach().to("cpu").clone(),
            tensors["visible_bias"].detach().to("cpu").clone(),
            tensors["hidden_bias"].detach().to("cpu").clone(),
        )


def momentum_at(config: RBMConfig, epoch: int) -> float:
    """μ for a 0-based epoch: μ_i before ``momentum_switch_epoch``, μ_f from it on (§3.4.5)."""
    return (
        config.initial_momentum if epoch < config.momentum_switch_epoch else config.final_momentum
    )


class _Trainer:
    """CD-k on preallocated buffers; one instance trains one RBM."""

    def __init__(self, data: torch.Tensor, config: RBMConfig) -> None:
        self.data = data
        self.config = config
        self.generator = torch.Generator().manual_seed(config.seed)
        v, h = config.n_visible, config.n_hidden
        b = min(config.batch_size, data.shape[0])
        g = self.generator
        self.weights = torch.randn(v, h, generator=g).mul_(config.weight_init_std)
        self.visible_bias = torch.zeros(v)
        self.hidden_bias = torch.full((h,), float(config.initial_hidden_bias), dtype=torch.float32)
        self.weights_t = self.weights.t()  # a view: stays current under in-place updates
        self.increment = torch.zeros(v, h)
        self.batch = torch.empty(b, v)  # the minibatch, gathered from ``data`` by the permutation
        self.h_pos = torch.empty(b, h)  # h⁰ probabilities
        self.h_neg = torch.empty(b, h)  # hⁿ probabilities
        self.h_state = torch.empty(b, h)  # sampled hidden states
        self.uniform = torch.empty(b, h)
        self.v_neg = torch.empty(b, v)  # mean reconstruction, then the negative visible state
        self.noise = torch.empty(b, v)
        self.diff = torch.empty(b, v)
        self.v_sum_pos = torch.empty(v)
        self.v_sum_neg = torch.empty(v)
        self.h_sum_pos = torch.empty(h)
        self.h_sum_neg = torch.empty(h)
        self.sparsity = torch.empty(h)
        self.error = torch.zeros((), dtype=torch.float64)

    def _sample_hidden(self, probabilities: torch.Tensor, m: int) -> torch.Tensor:
        uniform = self.uniform[:m].uniform_(generator=self.generator)
        return torch.gt(probabilities, uniform, out=self.h_state[:m])

    def _negative_visible(
        self, h_state: torch.Tensor, m: int, *, first: bool, v0: torch.Tensor
    ) -> torch.Tensor:
        cfg = self.config
        v_neg = torch.addmm(self.visible_bias, h_state, self.weights_t, out=self.v_neg[:m])
        if cfg.visible == "bernoulli":
            v_neg.sigmoid_()
        if first:
            diff = torch.sub(v0, v_neg, out=self.diff[:m]).view(-1)
            self.error.add_(torch.dot(diff, diff))
        if cfg.samples_visible:
            if cfg.visible == "gaussian":
                v_neg.add_(self.noise[:m].normal_(generator=self.generator))
            else:
                uniform = self.noise[:m].uniform_(generator=self.generator)
                torch.gt(v_neg, uniform, out=v_neg)
        return v_neg

    def step(self, v0: torch.Tensor, momentum: float) -> None:
        """One CD-k update on the minibatch ``v0`` (m, V)."""
        cfg = self.config
        m = v0.shape[0]
        w, c = self.weights, self.hidden_bias
        h_pos = torch.addmm(c, v0, w, out=self.h_pos[:m]).sigmoid_()
        probabilities = h_pos
        v_neg = v0
        h_neg = self.h_neg[:m]
        for gibbs in range(cfg.cd_k):
            h_state = self._sample_hidden(probabilities, m)
            v_neg = self._negative_visible(h_state, m, first=gibbs == 0, v0=v0)
            torch.addmm(c, v_neg, w, out=h_neg).sigmoid_()
            probabilities = h_neg
        lr = cfg.learning_rate
        scale = lr / m
        # Weights: momentum on the increment, decay on W (eq. 3.8).
        inc = self.increment
        inc.addmm_(v0.t(), h_pos, beta=momentum, alpha=scale).addmm_(v_neg.t(), h_neg, alpha=-scale)
        if cfg.weight_decay > 0.0:
            inc.add_(w, alpha=-lr * cfg.weight_decay)
        w.add_(inc)
        # Biases: plain CD gradient (Algorithm 2, lines 17 and 20).
        v_sum_pos = torch.sum(v0, dim=0, out=self.v_sum_pos)
        self.visible_bias.add_(v_sum_pos, alpha=scale).sub_(
            torch.sum(v_neg, dim=0, out=self.v_sum_neg), alpha=scale
        )
        h_sum_pos = torch.sum(h_pos, dim=0, out=self.h_sum_pos)
        c.add_(h_sum_pos, alpha=scale).sub_(
            torch.sum(h_neg, dim=0, out=self.h_sum_neg), alpha=scale
        )
        # Sparsity (eq. 3.13-3.14): λ_sp (p - q), q the minibatch mean of h⁰.
        if cfg.sparsity_cost > 0.0:
            sparsity = torch.mul(h_sum_pos, -cfg.sparsity_cost / m, out=self.sparsity)
            sparsity.add_(cfg.sparsity_cost * cfg.sparsity_target)
            c.add_(sparsity)
            w.addr_(v_sum_pos, sparsity, alpha=1.0 / m)

    def epoch(self, epoch: int) -> float:
        """One pass over a fresh permutation of the data; returns the reconstruction error."""
        n = self.data.shape[0]
        order = torch.randperm(n, generator=self.generator)
        momentum = momentum_at(self.config, epoch)
        size = self.batch.shape[0]
        self.error.zero_()
        for start in range(0, n, size):
            rows = order[start : start + size]
            self.step(
                torch.index_select(self.data, 0, rows, out=self.batch[: rows.shape[0]]), momentum
            )
        return float(self.error) / (n * self.config.n_visible)


def _check_data(data: torch.Tensor, config: RBMConfig) -> torch.Tensor:
    if data.ndim != 2 or data.shape[1] != config.n_visible or data.shape[0] < 1:
        raise ConfigError(
            f"RBM training data must be (N >= 1, {config.n_visible}), "
            f"got shape {tuple(data.shape)}."
        )
    data32 = data.detach().to(device="cpu", dtype=torch.float32).contiguous()
    if not bool(torch.isfinite(data32).all()):
        raise ConfigError("RBM training data contains NaN or infinite values.")
    if config.visible == "bernoulli" and (bool((data32 < 0).any()) or bool((data32 > 1).any())):
        raise ConfigError("Bernoulli RBM training data must lie in [0, 1].")
    return data32


def train_rbm(
    data: torch.Tensor,
    config: RBMConfig,
    *,
    progress: bool = False,
    on_epoch: Callable[[int, float], None] | None = None,
) -> tuple[RBM, list[float]]:
    """Train an RBM on the rows of ``data`` (N, V) by CD-k; see the module docstring.

    Returns the model and the reconstruction error of each epoch. ``progress`` shows a tqdm
    bar with the current error; ``on_epoch(epoch, error)`` is called after each epoch
    (0-based). Does not change torch's thread count.
    """
    data32 = _check_data(data, config)
    errors: list[float] = []
    with torch.no_grad():
        trainer = _Trainer(data32, config)
        bar = tqdm(
            range(config.epochs),
            desc=f"RBM {config.n_visible}-{config.n_hidden}",
            unit="epoch",
            disable=not progress,
            leave=False,
        )
        for epoch in bar:
            error = trainer.epoch(epoch)
            if not (math.isfinite(error) and bool(torch.isfinite(trainer.weights).all())):
                raise ConfigError(
                    f"RBM training diverged at epoch {epoch + 1} (non-finite error or weights); "
                    f"lower the learning rate {config.learning_rate}."
                )
            errors.append(error)
            bar.set_postfix(recon=f"{error:.4f}")
            if on_epoch is not None:
                on_epoch(epoch, error)
        bar.close()
        model = RBM(
            config,
            trainer.weights.clone(),
            trainer.visible_bias.clone(),
            trainer.hidden_bias.clone(),
        )
    return model, errors
