"""The place model: normalization, DBN and softmax over a label set (thesis §5.4).

A :class:`PlaceModel` maps tiny images to a posterior over rooms (thesis §5.4, eq. 2.30).
Scoring and rejection live in :mod:`streamplace.classifier.scoring`, the model file in
:mod:`streamplace.classifier.modelfile`: inference needs neither.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from streamplace.classifier.configs import AugmentConfig, DBNConfig, FineTuneConfig, SoftmaxConfig
from streamplace.errors import ModelError
from streamplace.temporal.localization import PlaceMap
from streamplace.temporal.observation import ObservationModel, model_from_parameters

if TYPE_CHECKING:  # torch is imported where a model computes, not to read a file's header
    import torch

    from streamplace.classifier.dbn import DBN
    from streamplace.classifier.softmax import Softmax


@dataclass(frozen=True)
class ObservationFit:
    """The Bayes filter's observation model as ``train`` fitted it on held-out posteriors
    (:mod:`streamplace.temporal.observation`), with the likelihood's T and b fitted with it."""

    name: str  #: "hmm", "switching", "discounted", "dwell" or "regimes"
    parameters: tuple[tuple[str, float | None], ...]  #: the model's ``parameters()``, sorted
    temperature: float
    prior_exponent: float

    def __post_init__(self) -> None:
        if not (0 < self.temperature < float("inf")) or not 0.0 <= self.prior_exponent <= 1.0:
            raise ValueError("observation fit: temperature > 0 and prior exponent in [0, 1]")
        self.model()  # the name and parameters make a model

    def model(self) -> ObservationModel:
        """The observation model (ValueError when the name or parameters make none)."""
        try:
            return model_from_parameters(self.name, dict(self.parameters))
        except Exception as exc:  # the model's own checks: UsageError or ValueError
            raise ValueError(f"observation model {self.name!r}: {exc}") from None

    @classmethod
    def of(
        cls, model: ObservationModel, temperature: float, prior_exponent: float
    ) -> ObservationFit:
        return cls(
            model.name, tuple(sorted(model.parameters().items())), temperature, prior_exponent
        )


@dataclass(frozen=True, eq=False)
class Calibration:
    """What ``train`` measures for the Bayes filter (thesis eq. 2.7), on the training logs.

    The softmax is overconfident on new drives, so the filter's likelihood is the posterior
    tempered by ``temperature`` (Guo et al. 2017) divided by the class ``prior`` raised to
    ``prior_exponent``, both fitted on training frames held out from the fit
    (:mod:`streamplace.classifier.calibrate`). The ``transitions`` are counted on the
    training logs' label sequences, frame to frame (``step_seconds`` and ``step_metres``
    apart, in the median).
    """

    temperature: float  #: the likelihood is p(r | I) ** (1 / temperature), renormalized
    prior: NDArray[np.float64]  #: (R,) the class prior of the training frames
    transitions: NDArray[np.float64]  #: (R, R) P(room j at t | room i at t-1), rows sum to 1
    step_seconds: float  #: the median interval between training frames
    step_metres: float | None  #: the median odometry distance between them (None: no odometry)
    held_out: int  #: training frames the temperature and prior exponent were fitted on
    prior_exponent: float = 1.0  #: the likelihood divides by prior ** prior_exponent
    #: the observation model the filter runs by default, fitted with its own T and b (from
    #: format version 4); None: the plain HMM with ``temperature`` and ``prior_exponent``
    #: (which are always the HMM's own fit)
    observation: ObservationFit | None = None
    #: how many times more a frame the classifier rejects is tempered than an accepted one
    #: (from format version 5, :data:`~streamplace.temporal.REJECTED_TEMPERATURE_FACTOR`);
    #: None: a rejected frame is no evidence, as the filter of every earlier file was fitted
    rejected_temperature_factor: float | None = None

    def __post_init__(self) -> None:
        r = self.prior.shape[0]
        if self.prior.shape != (r,) or self.transitions.shape != (r, r):
            raise ValueError(
                f"calibration prior {self.prior.shape} and transitions "
                f"{self.transitions.shape} do not fit"
            )
        ok = np.isfinite(self.prior).all() and np.isfinite(self.transitions).all()
        if not ok or (self.prior <= 0).any() or (self.transitions < 0).any():
            raise ValueError("calibration prior must be positive, transitions non-negative")
        if not np.allclose(self.transitions.sum(axis=1), 1.0, atol=1e-5):
            raise ValueError("calibration transitions: rows must sum to 1")
        if not np.isclose(self.prior.sum(), 1.0, atol=1e-5):
            raise ValueError("calibration prior must sum to 1")
        if not (0 < self.temperature < float("inf")) or not (0 < self.step_seconds < 1e9):
            raise ValueError("calibration temperature and step_seconds must be positive")
        if not (0.0 <= self.prior_exponent <= 1.0):
            raise ValueError("calibration prior_exponent must be in [0, 1]")
        if self.step_metres is not None and not (0 < self.step_metres < 1e9):
            raise ValueError("calibration step_metres must be positive")
        factor = self.rejected_temperature_factor
        if factor is not None and not (1.0 <= factor < 1e9):
            raise ValueError("calibration rejected_temperature_factor must be >= 1")


@dataclass(frozen=True)
class TrainingInfo:
    """How the model's weights were fitted (:mod:`streamplace.classifier.fitting`)."""

    #: the fine-tuning that produced the weights, with the λ and the epoch count the
    #: held-out frames chose; None: the thesis's frozen DBN codes + softmax (§5.4).
    fine_tune: FineTuneConfig | None
    augment: AugmentConfig  #: the variation of the frames fine-tuning saw
    refit: bool  #: fitted again on every training frame after selection and calibration
    softmax_decay: float  #: the frozen-code softmax's λ (eq. 2.27), chosen on held-out frames

    @property
    def head(self) -> str:
        """ "fine-tuned" or "frozen"."""
        return "frozen" if self.fine_tune is None else "fine-tuned"


@dataclass(frozen=True, eq=False)
class PlaceModel:
    """Normalization + DBN + softmax, with the rooms the softmax's outputs stand for, and
    (from format version 2) the calibration of the Bayes filter. A fine-tuned model has the
    same parts, their weights trained end to end (thesis §2.4.6)."""

    labels: tuple[str, ...]  #: the label set, in softmax output order
    dbn: DBN
    softmax: Softmax
    softmax_config: SoftmaxConfig
    calibration: Calibration | None = None  #: None for a model without it (version 1)
    #: how it was trained (from format version 4); None: a frozen-code model of before
    training: TrainingInfo | None = None
    #: the training drives' labelled map poses, one map per lab (from format version 6),
    #: which the replay localizes on (:mod:`streamplace.temporal.localization`)
    place_maps: tuple[PlaceMap, ...] = ()

    def __post_init__(self) -> None:
        for place_map in self.place_maps:
            if int(place_map.rooms.max()) >= len(self.labels):
                raise ValueError(f"the place map of {place_map.lab} has a room beyond the labels")
        if len({m.lab for m in self.place_maps}) != len(self.place_maps):
            raise ValueError("two place maps of one lab")
        if self.calibration is not None and self.calibration.prior.shape != (len(self.labels),):
            raise ValueError(f"calibration is for {self.calibration.prior.shape[0]} rooms")
        if len(set(self.labels)) != len(self.labels):
            raise ValueError(f"label set has duplicates: {self.labels}")
        if self.softmax.n_classes != len(self.labels):
            raise ValueError(
                f"softmax has {self.softmax.n_classes} outputs for {len(self.labels)} labels"
            )
        if self.softmax.n_inputs != self.dbn.code_size:
            raise ValueError(
                f"softmax takes {self.softmax.n_inputs} inputs, DBN codes have {self.dbn.code_size}"
            )

    def place_map(self, lab: str) -> PlaceMap | None:
        """The map of ``lab``, if the training logs had one."""
        return next((m for m in self.place_maps if m.lab == lab), None)

    @property
    def head(self) -> str:
        """ "fine-tuned" or "frozen" (the thesis's codes + softmax)."""
        return "frozen" if self.training is None else self.training.head

    def codes(self, tiny_images: NDArray[np.floating]) -> NDArray[np.float64]:
        """DBN codes (N, code size) of tiny images (N, 24, 32) or (N, 768), 0..255."""
        import torch

        from streamplace.classifier.dbn import as_pixels

        with torch.no_grad():
            return self.dbn.code(as_pixels(tiny_images)).numpy()

    def posterior(self, tiny_images: NDArray[np.floating]) -> NDArray[np.float64]:
        """The posterior over :attr:`labels`, (N, R), for tiny images (N, 24, 32) or (N, 768).

        Each frame is computed on its own: a frame alone gets the same posterior as inside
        a batch (up to float64 rounding).
        """
        import torch

        from streamplace.classifier.dbn import as_pixels

        with torch.no_grad():
            return self.posterior_of_codes(self.dbn.code(as_pixels(tiny_images)))

    def posterior_of_codes(self, codes: NDArray[np.floating] | torch.Tensor) -> NDArray[np.float64]:
        """The posterior (N, R) for DBN codes (N, code size), as from :meth:`codes`."""
        import torch

        with torch.no_grad():
            return self.softmax.posterior(torch.as_tensor(codes)).numpy()

    def check_labels(self, expected: Sequence[str], path: Path | str) -> None:
        """Raise :class:`ModelError` naming ``path`` unless the label set is ``expected``."""
        if tuple(expected) != self.labels:
            missing = sorted(set(expected) - set(self.labels))
            extra = sorted(set(self.labels) - set(expected))
            detail = f"missing {missing}, extra {extra}" if missing or extra else "order differs"
            raise ModelError(
                f"{path}: model label set {list(self.labels)} does not match the expected "
                f"{list(expected)} ({detail})"
            )


def fit_place_model(
    pixels: NDArray[np.floating],
    labels: Sequence[str],
    dbn_config: DBNConfig,
    softmax_config: SoftmaxConfig | None = None,
    *,
    progress: bool = False,
) -> tuple[PlaceModel, list[list[float]]]:
    """Train the DBN on tiny images (N, 768) and the softmax on their codes.

    The label set is the sorted distinct ``labels``. Returns the model and the RBMs'
    reconstruction error per epoch.
    """
    from streamplace.classifier.dbn import as_pixels, train_dbn

    x = as_pixels(pixels)
    if len(labels) != x.shape[0]:
        raise ValueError(f"{len(labels)} labels for {x.shape[0]} images")
    dbn, errors = train_dbn(x, dbn_config, progress=progress)
    return fit_head(dbn, x, labels, softmax_config), errors


def fit_head(
    dbn: DBN,
    pixels: NDArray[np.floating],
    labels: Sequence[str],
    softmax_config: SoftmaxConfig | None = None,
) -> PlaceModel:
    """Fit the softmax on the codes of labelled tiny images under an already trained DBN.

    The thesis trains the DBN, unsupervised, on images from the whole database (§4.4:
    137,069 COLD tiny images) and the classifier per lab and condition (§5.2.2); this is
    the second step. The label set is the sorted distinct ``labels``.
    """
    import torch

    from streamplace.classifier.dbn import as_pixels
    from streamplace.classifier.softmax import fit_softmax

    softmax_config = softmax_config or SoftmaxConfig()
    x = as_pixels(pixels)
    if len(labels) != x.shape[0]:
        raise ValueError(f"{len(labels)} labels for {x.shape[0]} images")
    label_set = tuple(sorted(set(labels)))
    index = {label: i for i, label in enumerate(label_set)}
    y = np.fromiter((index[label] for label in labels), dtype=np.int64, count=len(labels))
    with torch.no_grad():
        codes = dbn.code(x)
    softmax = fit_softmax(codes, y, len(label_set), softmax_config)
    return PlaceModel(label_set, dbn, softmax, softmax_config)
