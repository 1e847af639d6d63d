"""Temporal integration of per-frame room posteriors: an HMM over rooms.

Contract, in order of use:

1. :func:`likelihood` turns each frame's classifier posterior into
   ``p(I_t | r) ∝ temper(p(r | I_t), T)(r) / pi(r)^b``, with the temperature T and prior
   exponent b that ``train`` fits through the filter on held-out frames
   (:mod:`streamplace.classifier.calibrate`; :func:`fit_temperature` is the per-frame fit);
   a frame the classifier rejects is tempered more (:func:`frame_likelihoods`).
2. A :class:`Transitions` (:func:`uniform_stay` or :func:`learned_transitions`) gives the
   per-interval matrix ``Transitions.at(dt, moved)`` (motion- and time-aware).
3. Inference, Hasasneh (2012) eq. 2.7: :class:`BayesFilter` (streaming, causal),
   :class:`FixedLagSmoother` (streaming, a lag in seconds of message time), or in batch
   :func:`forward_filter`, :func:`forward_backward`, :func:`viterbi`.
4. An observation model (:mod:`streamplace.temporal.observation`: :class:`HMM`,
   :class:`Switching`, :class:`Discounted`, :class:`Dwell`, :class:`Regimes`) says how much
   evidence a frame carries when errors come in runs; each runs the machinery of 3 on its
   expanded state (:func:`model_filter`, :func:`model_smooth`, :func:`model_viterbi` in batch), and
   :func:`fit_observation_model` fits it with T and b on labelled held-out frames
   (:class:`HeldOutSegments`), as :class:`FitSettings` say.
5. Where the training drives' map poses and the test drive's odometry are known,
   :mod:`streamplace.temporal.localization` tracks the robot's position instead
   (:class:`Localizer`, Monte Carlo localization on a :class:`PlaceMap`, as
   :class:`LocalizationConfig` says; :class:`Islands` of them averaged; seeded per drive,
   :func:`drive_seed`) and reads the room off the map.

Beliefs are always finite (R,) distributions. Everything is numpy (the localization's map
search scipy's k-d tree), deterministic (the localization from its seed), and never reads
the wall clock. Bad parameters raise :class:`streamplace.errors.UsageError`
(except the likelihood given to ``FixedLagSmoother.push_unchecked``, which its caller
vouches for).
"""

from streamplace.temporal.bayes import BayesFilter, predict, update
from streamplace.temporal.calibration import (
    REJECTED_TEMPERATURE_FACTOR,
    fit_temperature,
    frame_likelihoods,
    frame_temperatures,
    likelihood,
    temper,
)
from streamplace.temporal.fixedlag import FixedLagSmoother, Smoothed
from streamplace.temporal.islands import Islands, drive_seed
from streamplace.temporal.localization import (
    LocalizationConfig,
    Localizer,
    PlaceMap,
)
from streamplace.temporal.modelfit import (
    FitSettings,
    HeldOutSegments,
    ModelFit,
    Steps,
    fit_observation_model,
    make_steps,
    model_filter,
    model_smooth,
    model_viterbi,
)
from streamplace.temporal.novelty import (
    NOVELTY_FEATURES,
    Novelty,
    novelty_features,
    novelty_of_rows,
)
from streamplace.temporal.observation import (
    HMM,
    Discounted,
    Dwell,
    ObservationModel,
    Regimes,
    Switching,
    model_from_parameters,
)
from streamplace.temporal.smoothing import forward_backward, forward_filter, viterbi
from streamplace.temporal.transitions import (
    COLD_STEP_SECONDS,
    DEFAULT_RELAX_SECONDS,
    UNKNOWN_LABEL,
    Transitions,
    intervals_seconds,
    learned_transitions,
    uniform_stay,
)

__all__ = [
    "COLD_STEP_SECONDS",
    "DEFAULT_RELAX_SECONDS",
    "HMM",
    "NOVELTY_FEATURES",
    "REJECTED_TEMPERATURE_FACTOR",
    "UNKNOWN_LABEL",
    "BayesFilter",
    "Discounted",
    "Dwell",
    "FitSettings",
    "FixedLagSmoother",
    "HeldOutSegments",
    "Islands",
    "LocalizationConfig",
    "Localizer",
    "ModelFit",
    "Novelty",
    "ObservationModel",
    "PlaceMap",
    "Regimes",
    "Smoothed",
    "Steps",
    "Switching",
    "Transitions",
    "drive_seed",
    "fit_observation_model",
    "fit_temperature",
    "forward_backward",
    "forward_filter",
    "frame_likelihoods",
    "frame_temperatures",
    "intervals_seconds",
    "learned_transitions",
    "likelihood",
    "make_steps",
    "model_filter",
    "model_from_parameters",
    "model_smooth",
    "model_viterbi",
    "novelty_features",
    "novelty_of_rows",
    "predict",
    "temper",
    "uniform_stay",
    "update",
    "viterbi",
]
