"""A replay's settings (:class:`ReplayConfig`) and what they make of a model file: the
filter's transition model and likelihood settings (:func:`transitions_for`).

Every default is the documented one; an out-of-range setting is a
:class:`~streamplace.errors.ConfigError` naming its field (``{threshold} must be in [0, 1]``:
the command line shows the option that sets it, :func:`streamplace.console.flag`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Literal, get_args

from streamplace.classifier.model import PlaceModel
from streamplace.classifier.scoring import REJECT_THRESHOLD
from streamplace.errors import ConfigError, UsageError
from streamplace.logs import IMAGE_TOPIC, LABEL_TOPIC, ODOM_TOPIC, POSE_TOPIC
from streamplace.replay.classify import Likelihood
from streamplace.temporal import COLD_STEP_SECONDS, Transitions, uniform_stay
from streamplace.temporal.localization import LocalizationConfig
from streamplace.temporal.observation import HMM, ObservationModel

if TYPE_CHECKING:
    from streamplace.bags.importer import ImportConfig

TransitionKind = Literal["learned", "stay"]
#: The transition models a replay takes (``transitions``), their one home: learned by
#: ``train`` and stored in the model file, or a uniform stay probability.
TRANSITIONS: tuple[TransitionKind, ...] = get_args(TransitionKind)


#: The frame topics of a log that are not its camera, by what they hold.
_FRAME_TOPICS = {LABEL_TOPIC: "label", POSE_TOPIC: "pose", ODOM_TOPIC: "odometry"}


@dataclass(frozen=True)
class ReplayConfig:
    """How a replay classifies and filters; every default is the documented one."""

    threshold: float = REJECT_THRESHOLD  # reject below this max posterior (thesis §5.5)
    transitions: TransitionKind = "learned"  # from the model file's training labels, or "stay"
    stay: float = 0.95  # P(same room next frame) for "stay" (Wu et al. 2009: 0.9-0.99)
    temperature: float | None = None  # None: the model's calibrated temperature
    prior_exponent: float | None = None  # None: the model's calibrated one (b in p_T / pi^b)
    relax_seconds: float = 30.0  # after a gap, the belief relaxes to the room prior this fast
    odometry: bool = True  # a robot that has not moved does not change room
    lag: float = 1.0  # fixed-lag smoother: the answer at t uses frames up to t + lag seconds
    smooth: bool = False  # offline forward-backward and Viterbi at the end of each drive
    batch: int = 64  # frames per DBN batch (results are the same for any batch)
    rate: float | None = None  # 1.0 = recorded speed; None = as fast as possible
    image_topic: str = IMAGE_TOPIC  # the camera topic to classify
    # the filter's observation model; None: the one ``train`` fitted and stored in the model
    # file (the plain HMM for files before format 4)
    observation: ObservationModel | None = None
    # where the model holds a map of the drive's lab and the log has wheel odometry, the
    # room is read off the map where Monte Carlo localization puts the robot (None: filter
    # over rooms alone, as for a drive without either)
    localization: LocalizationConfig | None = field(default_factory=LocalizationConfig)

    #: how a robot's own recordings among the inputs are read (its camera, pose, odometry
    #: and label topics, its ROOMS.csv): None, its only image topic and no labels. A log's
    #: camera is ``image_topic``; each recording's reading is in the results' settings.
    recording: ImportConfig | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.threshold <= 1.0:
            raise ConfigError(f"{{threshold}} must be in [0, 1], got {self.threshold}", "threshold")
        if not 0.0 < self.stay <= 1.0:
            raise ConfigError(f"{{stay}} must be in (0, 1], got {self.stay}", "stay")
        if self.temperature is not None and not (0.0 < self.temperature < math.inf):
            raise ConfigError(
                f"{{temperature}} must be positive, got {self.temperature}", "temperature"
            )
        if self.prior_exponent is not None and not (0.0 <= self.prior_exponent <= 1.0):
            raise ConfigError(
                f"{{prior_exponent}} must be in [0, 1], got {self.prior_exponent}",
                "prior_exponent",
            )
        if not (0.0 < self.relax_seconds < math.inf):
            raise ConfigError(
                f"{{relax_seconds}} must be positive, got {self.relax_seconds}", "relax_seconds"
            )
        if not (0.0 <= self.lag < math.inf):
            raise ConfigError(
                f"{{lag}} must be a finite number of seconds >= 0, got {self.lag}", "lag"
            )
        if self.batch < 1:
            raise ConfigError(f"{{batch}} must be at least 1, got {self.batch}", "batch")
        if self.rate is not None and not (0.0 < self.rate < math.inf):
            raise ConfigError(f"{{rate}} must be positive, got {self.rate}", "rate")
        other = _FRAME_TOPICS.get(self.image_topic)
        if other is not None:
            raise ConfigError(
                f"{{image_topic}} {self.image_topic}: that is the log's {other} topic, not a "
                f"camera's (the camera of a log pack wrote is {IMAGE_TOPIC})",
                "image_topic",
            )

    def settings(self) -> dict[str, object]:
        """The settings that change results (JSON values), for the results' metadata."""
        out = asdict(self)
        for key in ("batch", "rate"):  # speed only
            out.pop(key)
        out.pop("observation")
        out.pop("recording")  # each recording's reading is stated apart (its ImportConfig)
        if self.observation is not None:  # asked for; what was used is in the results too
            out["observation_model"] = self.observation.name
            out["observation_parameters"] = self.observation.parameters()
        return out


def transitions_for(model: PlaceModel, config: ReplayConfig) -> tuple[Transitions, Likelihood]:
    """The transition model and the likelihood settings a replay uses.

    ``learned`` takes the transitions, room prior, temperature and prior exponent stored by
    ``train``; ``stay`` a uniform stay probability with the stored prior (uniform for a
    model without calibration, as format version 1 files are: then T = 1 and b = 1). An explicit
    temperature or prior exponent wins.
    """
    n = len(model.labels)
    cal = model.calibration
    if config.transitions == "learned" and cal is None:
        raise UsageError(
            "the model file holds no learned transitions (no calibration: a file of format "
            "version 1, or a model trained without it); retrain it, or pass {transitions} stay",
            "transitions",
        )
    step_metres = cal.step_metres if cal is not None and config.odometry else None
    if config.transitions == "learned":
        assert cal is not None
        trans = Transitions(
            matrix=cal.transitions,
            prior=cal.prior,
            step_seconds=cal.step_seconds,
            relax_seconds=config.relax_seconds,
            step_metres=step_metres,
        )
    else:
        trans = uniform_stay(
            n,
            config.stay,
            prior=cal.prior if cal is not None else None,  # None: uniform
            step_seconds=cal.step_seconds if cal is not None else COLD_STEP_SECONDS,
            relax_seconds=config.relax_seconds,
            step_metres=step_metres,
        )
    fit = cal.observation if cal is not None else None
    obs: ObservationModel = HMM()
    stored_t, stored_b = (cal.temperature, cal.prior_exponent) if cal is not None else (1.0, 1.0)
    if config.observation is not None:
        obs = config.observation
        if fit is not None and fit.model() == obs:  # the fitted one, asked for by name
            stored_t, stored_b = fit.temperature, fit.prior_exponent
    elif fit is not None:
        obs, stored_t, stored_b = fit.model(), fit.temperature, fit.prior_exponent
    temperature = stored_t if config.temperature is None else config.temperature
    exponent = stored_b if config.prior_exponent is None else config.prior_exponent
    rejected = cal.rejected_temperature_factor if cal is not None else None
    return trans, Likelihood(temperature, exponent, obs, rejected)
