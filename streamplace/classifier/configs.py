"""The classifier's settings, one frozen dataclass each, in a module without torch.

Every config ``train``, ``evaluate`` and the model file check against, with its ranges
(``__post_init__``), apart from the torch code that uses it, so that the command line can
read their defaults (``--help`` included) without importing torch:

- :class:`RBMConfig`: one RBM (Hasasneh 2012 §3.4, §5.4; used by :mod:`.rbm`);
- :class:`DBNConfig`: the stack and its greedy pretraining (§5.2.2, §5.4; :mod:`.dbn`);
- :class:`SoftmaxConfig`: the softmax head (eq. 2.27; :mod:`.softmax`);
- :class:`FineTuneConfig`: fine-tuning the whole stack (§2.4.6; :mod:`.finetune`);
- :class:`AugmentConfig` and :data:`PARTS`: the variation of training copies
  (:mod:`.augment`);
- :class:`TrainConfig`: everything ``streamplace train`` decides (:mod:`.fitting`).

Import each from here: the modules that use one do not re-export it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from streamplace.classifier import MAX_EPOCHS, MAX_SEED, MAX_WEIGHTS
from streamplace.classifier.features import NORMALIZATIONS, TINY_PIXELS, Normalization
from streamplace.errors import ConfigError
from streamplace.temporal.observation import DEFAULT_OBSERVATION, MODELS

#: The visible layer of the DBN: one tiny image's pixels (§5.2).
N_PIXELS = TINY_PIXELS

#: The most fine-tuning epochs ``train`` accepts (``--fine-tune-epochs``).
MAX_FINE_TUNE_EPOCHS = 100_000

#: Fewer labelled frames than this hold none out: all train the classifier, and the filter
#: keeps T = 1 and b = 1 (:mod:`.calibrate`; ``train --help`` says it).
MIN_HELD_FRAMES = 100

#: The most units of one hidden layer the command line takes (``train``'s and
#: ``evaluate``'s ``--layers``): beyond it a size is a typo. :func:`check_stack` bounds the
#: whole stack, for every caller.
MAX_LAYER_UNITS = 16_384


def check_stack(layers: tuple[int, ...]) -> None:
    """A :class:`ConfigError` naming ``layers`` when a stack of hidden ``layers`` over the
    tiny image's pixels has more than :data:`~streamplace.classifier.MAX_WEIGHTS` weights."""
    weights = sum(a * b for a, b in zip((N_PIXELS, *layers), layers, strict=False))
    if weights > MAX_WEIGHTS:
        raise ConfigError(
            f"{{layers}} {_listed(layers)}: {weights:,} weights, more than the {MAX_WEIGHTS:,} a "
            "stack may have (1 GiB of float32; training holds several times that); the "
            "thesis's 256,128 has 229,376",
            "layers",
        )


def _listed(values: tuple[object, ...]) -> str:
    """Values as the command line writes them: ``(3, 2)`` -> ``3,2``."""
    return ",".join(map(str, values))


def _check_seed(seed: int) -> None:
    """The range of every training seed (numpy's, 0..MAX_SEED; a bool is no seed)."""
    if isinstance(seed, bool) or not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"{{seed}} must be an integer in 0..{MAX_SEED}, got {seed}", "seed")


VisibleKind = Literal["gaussian", "bernoulli"]
NegativeVisible = Literal["auto", "sample", "mean"]


@dataclass(frozen=True)
class RBMConfig:
    """Hyper-parameters of one RBM; defaults are the thesis protocol for the first layer (§5.4)."""

    n_visible: int = 768  # a 32x24 tiny image (§5.2)
    n_hidden: int = 256  # first DBN layer of 768-256-128 (§5.4)
    visible: VisibleKind = "gaussian"  # Gaussian-Bernoulli with sigma = 1 on normalized data
    epochs: int = 300  # the thesis trains 300 (layer 1) and 100 (layer 2) epochs
    batch_size: int = 100  # minibatch size gamma (§3.4.3)
    learning_rate: float = 0.002  # η for COLD tiny images (§5.4; 0.02 for patches, §3.4.2)
    initial_momentum: float = 0.5  # μ_i for the first epochs (§3.4.5)
    final_momentum: float = 0.9  # μ_f afterwards (§3.4.5)
    momentum_switch_epoch: int = 5  # epochs run at μ_i before switching to μ_f (§3.4.5)
    weight_decay: float = 0.0002  # L2 cost λ_wd on the weights only, not the biases (§3.4.6)
    sparsity_target: float = 0.02  # p, the desired mean hidden activation (§3.4.7)
    sparsity_cost: float = 0.02  # λ_sp of Lee et al. 2008 (eq. 3.12-3.14); 0 disables
    cd_k: int = 1  # Gibbs steps of contrastive divergence (CD-1, Algorithm 2)
    seed: int = 0  # seeds the torch.Generator for init, shuffling and sampling
    weight_init_std: float = 0.01  # w_ij ~ N(0, 0.01²) (§3.4.4, eq. 3.6)
    initial_hidden_bias: float = (
        0.0  # zero (§3.4.4); about -4 gives sparser, more local filters (§3.4.9)
    )
    negative_visible: NegativeVisible = (
        "auto"  # auto: sample if Gaussian (Alg. 2 l.8), mean if Bernoulli
    )

    def __post_init__(self) -> None:
        positive_ints = {
            "n_visible": self.n_visible,
            "n_hidden": self.n_hidden,
            "epochs": self.epochs,
            "batch_size": self.batch_size,
            "cd_k": self.cd_k,
        }
        for name, value in positive_ints.items():
            if value < 1:
                raise ConfigError(f"RBM setting {name} must be at least 1, got {value}.")
        if self.visible not in ("gaussian", "bernoulli"):
            raise ConfigError(
                f"RBM visible units must be 'gaussian' or 'bernoulli', got {self.visible!r}."
            )
        if self.negative_visible not in ("auto", "sample", "mean"):
            raise ConfigError(
                "RBM negative_visible must be 'auto', 'sample' or 'mean', "
                f"got {self.negative_visible!r}."
            )
        if not self.learning_rate > 0.0:
            raise ConfigError(f"RBM learning rate must be positive, got {self.learning_rate}.")
        for name, momentum in (
            ("initial_momentum", self.initial_momentum),
            ("final_momentum", self.final_momentum),
        ):
            if not 0.0 <= momentum < 1.0:
                raise ConfigError(f"RBM {name} must be in [0, 1), got {momentum}.")
        if self.momentum_switch_epoch < 0:
            raise ConfigError(
                f"RBM momentum_switch_epoch must be >= 0, got {self.momentum_switch_epoch}."
            )
        if self.weight_decay < 0.0 or self.sparsity_cost < 0.0 or self.weight_init_std < 0.0:
            raise ConfigError("RBM weight_decay, sparsity_cost and weight_init_std must be >= 0.")
        if not 0.0 < self.sparsity_target < 1.0:
            raise ConfigError(f"RBM sparsity target must be in (0, 1), got {self.sparsity_target}.")

    @property
    def samples_visible(self) -> bool:
        """Whether the negative phase uses a visible sample rather than the mean."""
        if self.negative_visible == "auto":
            return self.visible == "gaussian"
        return self.negative_visible == "sample"


@dataclass(frozen=True)
class DBNConfig:
    """The network and its training protocol (thesis §5.2.2 and §5.4)."""

    #: hidden layer sizes, bottom up; the visible layer is the 768 pixels (§5.2.2: 768-256-128).
    layers: tuple[int, ...] = (256, 128)
    #: CD epochs per layer (the thesis trained 300 and 100).
    epochs: tuple[int, ...] = (300, 100)
    #: "local": per-image mean and std (§3.3.2); "zca": the same, then ZCA whitening fitted
    #: on the training set (§3.3.1; the order of Coates et al. 2011).
    normalization: Normalization = "local"
    #: ε added to the covariance eigenvalues of ZCA (eq. 3.3), in the units of locally
    #: normalized pixels (variance 1): 0.1 as in Coates et al. 2011.
    zca_epsilon: float = 0.1
    #: minibatch size (thesis: 100).
    batch_size: int = 100
    #: learning rate of CD for the Gaussian first layer (thesis §4.4 and §5.4: 0.002).
    learning_rate: float = 0.002
    #: learning rate of the Bernoulli layers above. The thesis gives no rate for them and
    #: lowers 0.002 because Gaussian visible units need a much smaller rate (Salakhutdinov &
    #: Hinton 2009); binary layers use 0.1 in Hinton & Salakhutdinov 2006. Measured on twin
    #: logs (6.7k frames, 50 epochs): at 0.002 layer 2 barely leaves its initialization
    #: (code std over frames 0.02, softmax training accuracy 44%); at 0.1, std 0.25, 99%.
    upper_learning_rate: float = 0.1
    #: L2 weight decay on the weights (thesis: 0.0002).
    weight_decay: float = 0.0002
    #: sparsity target p of Lee et al. 2008 (thesis eq. 14-16: 0.02).
    sparsity_target: float = 0.02
    #: sparsity cost λ (thesis: 0.02).
    sparsity_cost: float = 0.02
    #: Gibbs steps of CD-k (thesis: 1).
    cd_k: int = 1
    #: momentum for the first epochs (thesis: 0.5) ...
    initial_momentum: float = 0.5
    #: ... and after them (thesis: 0.9).
    final_momentum: float = 0.9
    #: the first epoch (from 0) that uses the final momentum (Hinton 2010 guide: 5).
    momentum_switch_epoch: int = 5
    #: seed of the whole stack (0..MAX_SEED); layer i is trained with seed ``seed + i``.
    seed: int = 0

    def __post_init__(self) -> None:
        """The one home of the stack's rules (``train``, ``evaluate`` and a model file's
        config all build a DBNConfig): positive sizes, one epoch count per layer, each from
        1 to :data:`~streamplace.classifier.MAX_EPOCHS`, at most
        :data:`~streamplace.classifier.MAX_WEIGHTS` weights (:func:`check_stack`)."""
        if not self.layers or any(h < 1 for h in self.layers):
            raise ConfigError(
                f"{{layers}} must be positive sizes, got {_listed(self.layers)}", "layers"
            )
        if len(self.epochs) != len(self.layers):
            raise ConfigError(
                f"{{epochs}} gives {len(self.epochs)} count(s) for {len(self.layers)} layer(s); "
                "give one epoch count per layer",
                "epochs",
            )
        if any(not 1 <= e <= MAX_EPOCHS for e in self.epochs):
            raise ConfigError(
                f"{{epochs}}: each count must be from 1 to {MAX_EPOCHS}, got "
                f"{_listed(self.epochs)}",
                "epochs",
            )
        check_stack(self.layers)
        if self.normalization not in NORMALIZATIONS:
            raise ConfigError(
                f"{{normalization}} must be one of {NORMALIZATIONS}, got {self.normalization!r}",
                "normalization",
            )
        if self.zca_epsilon <= 0:
            raise ConfigError(f"{{zca_epsilon}} must be > 0, got {self.zca_epsilon}", "zca_epsilon")
        _check_seed(self.seed)

    def rbm_configs(self) -> list[RBMConfig]:
        """One RBM configuration per layer: Gaussian at the bottom, Bernoulli above."""
        sizes = (N_PIXELS, *self.layers)
        return [
            RBMConfig(
                n_visible=sizes[i],
                n_hidden=sizes[i + 1],
                visible="gaussian" if i == 0 else "bernoulli",
                epochs=self.epochs[i],
                batch_size=self.batch_size,
                learning_rate=self.learning_rate if i == 0 else self.upper_learning_rate,
                weight_decay=self.weight_decay,
                sparsity_target=self.sparsity_target,
                sparsity_cost=self.sparsity_cost,
                cd_k=self.cd_k,
                initial_momentum=self.initial_momentum,
                final_momentum=self.final_momentum,
                momentum_switch_epoch=self.momentum_switch_epoch,
                seed=self.seed + i,
            )
            for i in range(len(self.layers))
        ]

    def to_json(self) -> dict[str, object]:
        """Plain JSON values (tuples become lists)."""
        return {
            "layers": list(self.layers),
            "epochs": list(self.epochs),
            "normalization": self.normalization,
            "zca_epsilon": self.zca_epsilon,
            "batch_size": self.batch_size,
            "learning_rate": self.learning_rate,
            "upper_learning_rate": self.upper_learning_rate,
            "weight_decay": self.weight_decay,
            "sparsity_target": self.sparsity_target,
            "sparsity_cost": self.sparsity_cost,
            "cd_k": self.cd_k,
            "initial_momentum": self.initial_momentum,
            "final_momentum": self.final_momentum,
            "momentum_switch_epoch": self.momentum_switch_epoch,
            "seed": self.seed,
        }


@dataclass(frozen=True)
class SoftmaxConfig:
    """How the softmax head is fitted."""

    #: λ of eq. 2.27 (weights and intercepts). 1e-4 keeps the weights of 128
    #: codes in [0, 1] bounded without underfitting; the thesis's classifier stage does
    #: not state its λ (the 0.0002 of figure 5.2 is the RBM's).
    weight_decay: float = 1e-4
    #: L-BFGS iterations at most; ~10k x 128 codes converge well within 500.
    max_iterations: int = 500
    #: stop when the gradient's largest entry falls below this.
    tolerance: float = 1e-7

    def __post_init__(self) -> None:
        if self.weight_decay < 0:
            raise ConfigError(
                f"{{weight_decay}} must be >= 0, got {self.weight_decay}", "weight_decay"
            )
        if self.max_iterations < 1:
            raise ConfigError(
                f"{{max_iterations}} must be >= 1, got {self.max_iterations}", "max_iterations"
            )


@dataclass(frozen=True)
class FineTuneConfig:
    """How the stack is fine-tuned (beyond the thesis's experiments; its §2.4.6)."""

    #: epochs at most; early stopping on the held-out frames (on the training frames when
    #: none are held out) usually ends sooner.
    max_epochs: int = 60
    #: stop after this many epochs without a better held-out cross-entropy (or training
    #: cross-entropy, lower by more than finetune.MIN_IMPROVEMENT, when none are held out).
    patience: int = 10
    #: frames per Adam step.
    batch_size: int = 32
    #: Adam's step size; 1e-3 is Kingma & Ba's default.
    learning_rate: float = 1e-3
    #: λ of J, on every weight matrix (not the biases).
    weight_decay: float = 1e-4
    #: dropout on each hidden layer's units during training (Hinton et al. 2012, who
    #: fine-tune pretrained DBNs so): 0 disables. 0.5 lost 4 points on the demo's drives.
    dropout: float = 0.0
    #: dropout on the normalized input pixels.
    input_dropout: float = 0.0
    #: weigh each frame's cross-entropy by 1 / its room's frequency, so that every room
    #: counts alike (the corridor is most of COLD's frames).
    balanced: bool = True
    #: seeds the shuffling and the variation (0..MAX_SEED).
    seed: int = 0

    def __post_init__(self) -> None:
        if not 1 <= self.max_epochs <= MAX_FINE_TUNE_EPOCHS:
            raise ConfigError(
                f"fine-tuning epochs ({{max_epochs}}) must be 1..{MAX_FINE_TUNE_EPOCHS}, got "
                f"{self.max_epochs}",
                "max_epochs",
            )
        if not 1 <= self.patience <= 100_000:
            raise ConfigError(
                f"fine-tuning {{patience}} must be 1..100000, got {self.patience}", "patience"
            )
        if not 1 <= self.batch_size <= 1_000_000:
            raise ConfigError(
                f"fine-tuning {{batch_size}} must be >= 1, got {self.batch_size}", "batch_size"
            )
        if not 0.0 < self.learning_rate < 10.0:
            raise ConfigError(
                f"fine-tuning {{learning_rate}} must be in (0, 10), got {self.learning_rate}",
                "learning_rate",
            )
        if not 0.0 <= self.weight_decay < 10.0:
            raise ConfigError(
                f"fine-tuning {{weight_decay}} must be in [0, 10), got {self.weight_decay}",
                "weight_decay",
            )
        if not (0.0 <= self.dropout < 1.0 and 0.0 <= self.input_dropout < 1.0):
            raise ConfigError(
                "fine-tuning {dropout} and {input_dropout} must be in [0, 1)",
                "dropout",
                "input_dropout",
            )
        _check_seed(self.seed)


#: The parts of :class:`AugmentConfig`, in the order they are applied.
PARTS: tuple[str, ...] = (
    "shift",
    "zoom",
    "occlude",
    "gamma",
    "gain",
    "offset",
    "shade",
    "noise",
)


@dataclass(frozen=True)
class AugmentConfig:
    """Which variations are drawn for each training copy, and how strong they are."""

    #: the parts applied, a subset of :data:`PARTS` (empty: no variation).
    #: The default is what helped on twin labs trained cloudy and tested cloudy, night and
    #: sunny (twin3, twin5, twin7): shift, gamma and noise; zoom, occlude and shade did not
    #: help in the mean.
    parts: tuple[str, ...] = ("shift", "gamma", "noise")
    #: std of log g: 0.4 spans g from about 0.45 to 2.2 at two sigmas.
    gamma_sigma: float = 0.4
    #: std of the log gain.
    gain_sigma: float = 0.3
    #: std of the offset, grey levels.
    offset_sigma: float = 20.0
    #: std of the shading strength (log-brightness change from the image's centre to an edge).
    shade_sigma: float = 0.5
    #: std of the sensor noise, grey levels.
    noise_sigma: float = 4.0
    #: largest shift, tiny-image pixels (1 px is 20 px of a 640x480 COLD frame).
    shift_pixels: int = 2
    #: the largest side of an ``occlude`` rectangle, as a fraction of the image's side.
    occlude_fraction: float = 0.5
    #: std of the log scale of ``zoom``.
    zoom_sigma: float = 0.08

    def __post_init__(self) -> None:
        unknown = [p for p in self.parts if p not in PARTS]
        if unknown:
            raise ConfigError(
                f"unknown augmentation {{parts}} {unknown}; choose from {list(PARTS)}", "parts"
            )
        if len(set(self.parts)) != len(self.parts):
            raise ConfigError(f"augmentation {{parts}} repeat: {list(self.parts)}", "parts")
        sigmas = (
            self.gamma_sigma,
            self.gain_sigma,
            self.offset_sigma,
            self.shade_sigma,
            self.noise_sigma,
            self.zoom_sigma,
        )
        if not 0.0 <= self.occlude_fraction <= 1.0:
            raise ConfigError(
                f"{{occlude_fraction}} must be in [0, 1], got {self.occlude_fraction}",
                "occlude_fraction",
            )
        if any(not 0.0 <= s < 1e6 for s in sigmas):
            raise ConfigError("augmentation strengths must be finite and >= 0")
        if not 0 <= self.shift_pixels <= 8:
            raise ConfigError(
                f"{{shift_pixels}} must be 0..8, got {self.shift_pixels}", "shift_pixels"
            )

    @property
    def enabled(self) -> bool:
        return bool(self.parts)


@dataclass(frozen=True)
class TrainConfig:
    """Everything ``streamplace train`` decides, one field per choice."""

    #: the DBN and its greedy pretraining (thesis §5.2.2, §5.4).
    dbn: DBNConfig = field(default_factory=DBNConfig)
    #: the frozen-code softmax (eq. 2.27); its λ is the fallback when nothing is held out.
    softmax: SoftmaxConfig = field(default_factory=SoftmaxConfig)
    #: fine-tuning of the whole stack (§2.4.6); None: the thesis's frozen codes + softmax.
    fine_tune: FineTuneConfig | None = field(default_factory=FineTuneConfig)
    #: the variation of the training frames during fine-tuning.
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    #: after selection and calibration, fit again on every frame.
    refit: bool = True
    #: hold frames out to choose λ and the epochs and to calibrate the filter.
    calibrated: bool = True
    #: the Bayes filter's observation model that ``train`` fits and ``replay`` runs by
    #: default (:mod:`streamplace.temporal.observation`); the HMM is always fitted too.
    observation: str = DEFAULT_OBSERVATION

    def __post_init__(self) -> None:
        if self.observation not in MODELS:
            raise ConfigError(
                f"unknown {{observation}} model {self.observation!r}; choose from "
                f"{', '.join(MODELS)}",
                "observation",
            )
