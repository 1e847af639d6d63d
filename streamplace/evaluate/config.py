"""The shared types of an evaluation: its configuration, the models a caller gives it, the
events it reports, its work counts, what it found (the report is written from that) and
its report. :mod:`.protocol` runs it and :mod:`.report` writes it; both import these,
neither imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from streamplace.classifier.baselines import BASELINES, PIXEL_BASELINES, BaselineConfig
from streamplace.classifier.configs import AugmentConfig, DBNConfig, FineTuneConfig, TrainConfig
from streamplace.classifier.features import NORMALIZATIONS, Normalization
from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.cluster import check_parallel
from streamplace.errors import ConfigError
from streamplace.evaluate.runs import Column, Run
from streamplace.evaluate.tables import Table
from streamplace.replay import ReplayConfig

FEATURES: tuple[Features, ...] = ("train", "all")


@dataclass(frozen=True)
class EvaluateConfig:
    """What an evaluation trains and reports; every default is the thesis's protocol, taken
    from the config that uses it (the DBN's, the replay's), and every rule is checked by
    that config too (:meth:`dbn_config`, :meth:`replay_config`)."""

    # CD epochs per RBM layer (thesis §5.2.2: 300 and 100)
    epochs: tuple[int, ...] = DBNConfig.epochs
    # hidden layer sizes, bottom up (thesis §5.2.2: the 768-256-128 DBN)
    layers: tuple[int, ...] = DBNConfig.layers
    # local normalization (Table 5.2) and ZCA whitening (Table 5.1); ("local",) for one
    normalizations: tuple[Normalization, ...] = NORMALIZATIONS
    # "train": DBN features from the training run only (what a robot on a new run faces);
    # "all": from every run of the lab, test images unlabelled among them (transductive)
    features: tuple[Features, ...] = ("train",)
    # the baselines on the same DBN codes (thesis Table 5.1's SVM; the review's kNN-L1,
    # bagging, AdaBoost) and on the tiny images themselves (1-NN L1, logistic regression);
    # () for the softmax and the filter only
    baselines: tuple[str, ...] = (*BASELINES, *PIXEL_BASELINES)
    # the fine-tuning of the model's stack (thesis §2.4.6); None: the thesis's frozen codes
    # + softmax. Either way the thesis's frozen-code row is reported beside it.
    fine_tune: FineTuneConfig | None = field(default_factory=FineTuneConfig)
    # the variation of the training frames while fine-tuning
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    # reject a frame whose largest posterior is below this (thesis §5.5)
    threshold: float = REJECT_THRESHOLD
    # the fixed-lag smoother's lag, seconds (1 s recovers nearly all of full smoothing)
    lag: float = ReplayConfig.lag
    # seeds the DBN, the softmax and the baselines
    seed: int = DBNConfig.seed
    # worker processes for independent trainings and tests; 1 runs everything here
    jobs: int = 1
    # the test run drawn as thesis Fig. 5.8 ("<lab>/<sequence>"); None: the first test run
    # of the first column under another condition than the training one
    timeline: str | None = None
    # draw the PNG figures (matplotlib); False writes the tables only
    plots: bool = True
    # the training conditions whose columns are evaluated; None: every one (a caller with
    # one trained model, the demo, can ask for its condition alone and train nothing)
    conditions: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if not self.normalizations or any(n not in NORMALIZATIONS for n in self.normalizations):
            raise ConfigError(
                f"{{normalizations}} must be some of {', '.join(NORMALIZATIONS)}, "
                f"got {', '.join(self.normalizations) or 'none'}",
                "normalizations",
            )
        if len(set(self.normalizations)) != len(self.normalizations):
            raise ConfigError(
                f"{{normalizations}} repeat: {', '.join(self.normalizations)}", "normalizations"
            )
        if not self.features or any(f not in FEATURES for f in self.features):
            raise ConfigError(
                f"{{features}} must be train, all or both, got {', '.join(self.features)}",
                "features",
            )
        known = (*BASELINES, *PIXEL_BASELINES)
        unknown = [b for b in self.baselines if b not in known]
        if unknown:
            raise ConfigError(
                f"unknown {{baselines}} {', '.join(unknown)}; choose from {', '.join(known)}",
                "baselines",
            )
        check_parallel(self.jobs, None)  # the rule of every parallel command
        self.dbn_config(self.normalizations[0])  # train's rules: one count per layer, ...
        self.replay_config()  # and replay's: the threshold's range, the lag's

    def dbn_config(self, normalization: Normalization) -> DBNConfig:
        return DBNConfig(
            layers=self.layers, epochs=self.epochs, normalization=normalization, seed=self.seed
        )

    def train_config(self, normalization: Normalization) -> TrainConfig:
        """What ``streamplace train`` would be asked for this evaluation's models."""
        return TrainConfig(
            dbn=self.dbn_config(normalization), fine_tune=self.fine_tune, augment=self.augment
        )

    def replay_config(self) -> ReplayConfig:
        """The replay of every test run: rejection, learned transitions, the model's
        calibrated temperature and prior exponent, fixed lag and offline smoothing."""
        return ReplayConfig(threshold=self.threshold, lag=self.lag, smooth=True)

    def baseline_config(self) -> BaselineConfig:
        return BaselineConfig(seed=self.seed)


@dataclass(frozen=True)
class TrainedModel:
    """A model the caller has already trained on a training log (``streamplace train`` on a
    log holding one run), to be used for that run's column instead of training it again.
    Its settings (normalization, layers, epochs, seed) must be the evaluation's."""

    log: Path  #: the training log
    model: Path  #: the model file
    #: the thesis's frozen-code model of the same training (``train_model``'s
    #: ``frozen_output``); None: the column has no thesis row
    frozen: Path | None = None


#: which frames the DBN of a column is trained on: the training run's, or every run's
Features = Literal["train", "all"]
EventKind = Literal["dbn", "model", "test", "warning"]
Source = Literal["trained", "cache", "given", "computed", ""]


@dataclass(frozen=True)
class Event:
    """Something the evaluation did, as it happens (for messages and progress)."""

    kind: EventKind
    source: Source  #: trained/computed now, taken from the cache, or given by the caller
    text: str  #: one line for a person


@dataclass
class WorkCounts:
    """How much was done and how much reused."""

    dbn_trained: int = 0
    dbn_reused: int = 0
    models_trained: int = 0
    models_reused: int = 0  #: from the cache
    models_given: int = 0  #: passed by the caller
    tests_run: int = 0  #: test runs replayed and scored
    tests_reused: int = 0  #: test records from the cache
    training_seconds: float = 0.0  #: time spent training, in all processes
    testing_seconds: float = 0.0

    def describe(self) -> str:
        parts = [
            f"trained {self.models_trained} model(s)",
            f"reused {self.models_reused} from the cache",
        ]
        if self.models_given:
            parts.append(f"used {self.models_given} given")
        if self.dbn_trained or self.dbn_reused:
            parts.append(f"shared DBNs: {self.dbn_trained} trained, {self.dbn_reused} reused")
        parts.append(f"tested {self.tests_run} run(s), reused {self.tests_reused} results")
        return "; ".join(parts)


@dataclass(frozen=True)
class Findings:
    """What an evaluation found: everything its report files are written from."""

    config: EvaluateConfig
    runs: tuple[Run, ...]
    columns: tuple[Column, ...]
    table: Table
    records: tuple[dict[str, Any], ...]  #: one per (block, column, test run), with arrays
    work: WorkCounts
    seconds: float  #: wall time until the report
    warnings: tuple[str, ...]  #: of finding the runs, then of the test records
    #: where the units ran, when not in this machine's ``jobs`` (on a Dask cluster's workers)
    where: str | None = None


@dataclass(frozen=True)
class EvaluateReport:
    """What :func:`evaluate` wrote and measured."""

    report_dir: Path
    files: tuple[Path, ...]  #: report.md, results.csv, results.json, the PNGs
    runs: tuple[Run, ...]
    columns: tuple[Column, ...]
    table: Table
    records: tuple[dict[str, Any], ...]  #: one per (block, column, test run), without arrays
    work: WorkCounts
    seconds: float  #: wall time of the call
    warnings: tuple[str, ...]
    comparisons: dict[str, Any] = field(default_factory=dict)
