"""Observation models for the Bayes filter over rooms: how much evidence one frame carries.

The plain HMM (Hasasneh 2012 eq. 2.7) treats every frame's likelihood ``L_t(r)`` as
independent evidence. A classifier's errors come in runs (the robot sees the same wrong view
for a while), so a run of k near-identical wrong frames counts as k pieces of evidence. The
models here relax that assumption; each is a hidden Markov model on an *expanded* state
``s = (r, k)`` (room ``r``, auxiliary state ``k`` of ``K`` per room, index ``s = r K + k``),
so that the filter, the fixed-lag smoother, forward-backward smoothing and Viterbi of
:mod:`streamplace.temporal` run on it unchanged (Shkurti 2013 sec. 2.1-2.2: the filtering
and smoothing recursions hold for any finite state space), and the room belief is the
marginal ``b(r) = sum_k b(r, k)``.

The seam is :class:`ObservationModel`: ``expand(transitions)`` gives the expanded
:class:`~streamplace.temporal.Transitions`, ``expand_likelihood(L_t, novelty_t, pi)`` the (S,)
likelihood of a frame, ``rooms(belief)`` the marginal and ``room_path(path)`` the rooms of
an expanded Viterbi path (the most probable joint path, projected: not in general the most
probable room path). The interval model of ``Transitions.at`` (motion- and time-aware)
applies to the expanded matrix as a whole: a robot that has not moved keeps its whole state.

* :class:`HMM` (``hmm``): ``K = 1``, ``L_t`` as it is. The default of the replay today.
* :class:`Switching` (``switching``): ``k`` is the classifier's mode, reliable (0) or
  confused (1), a Markov chain with persistences ``stay_reliable`` and ``stay_confused``
  (``P(k_t = k | k_{t-1} = k)``), independent of the room chain:
  ``A[(r, k), (r', k')] = T[r, r'] M[k, k']``. Reliable frames are observed through
  ``L_t(r) ∝ p(y_t | r)``; confused ones through ``c_t^(1 - gamma) L_t(r)^gamma`` with
  ``c_t = sum_r pi(r) L_t(r) ∝ p(y_t)``, the classifier's output whatever the room
  (``confused_exponent`` gamma in [0, 1]: 0 is a classifier whose output says nothing of
  the room, e.g. one that repeats its previous decision; 1 is the HMM). The confused
  emission must be on the scale of the reliable one (in a mixture of modes the scale of a
  likelihood matters, unlike in the HMM): both are scale-free as written. This is the
  discrete form of state augmentation for coloured (correlated) measurement noise: the
  filtering recursion of Shkurti (2013) sec. 2.1, eq. 3, assumes that ``z_t`` depends only
  on ``x_t`` (its assumption 2); runs of errors break that, and a mode in the state
  restores it (a switching, or jump-Markov, observation model).
* :class:`Discounted` (``discounted``): ``K = 1``, the likelihood raised to the frame's
  novelty exponent ``w_t`` in ``[floor, 1]`` (:class:`~streamplace.temporal.novelty.Novelty`,
  from how much its tiny image, position and heading changed): a frame that repeats its
  predecessor adds ``L^floor``, a new view adds ``L``.
* :class:`Dwell` (``dwell``): explicit dwell times, a semi-Markov model in its
  expanded-state form (Murphy 2002, "Hidden semi-Markov models"; Yu 2010, "Hidden
  semi-Markov models", Artif. Intell. 174): ``k = min(d, D - 1)`` counts the frames since
  the room was entered (the run length of Adams & MacKay 2007, capped). The hazard of
  leaving is ``h(d) = 0`` for ``d < min_dwell`` and ``h`` after, with ``h`` from the mean
  dwell of the training labels; the next room is drawn from the off-diagonal of ``T``:
  ``A[(r, d), (r, d+1)] = 1 - h(d)``, ``A[(r, d), (r', 0)] = h(d) T[r, r'] / (1 - T[r, r])``
  (a room never left in training is never left). The start is the dwell chain's stationary
  distribution. ``min_dwell = 0`` is a geometric dwell (an HMM with stay ``1 - h``).

* :class:`Regimes` (``regimes``): which dynamics the drive follows is itself hidden. The
  switching model above is one regime (its two modes, the learned transitions); plain HMMs
  with uniform stays :data:`REGIME_STAYS` are the others (one state each,
  ``(1 - stay) / (R - 1)`` off the diagonal). ``k`` is the regime's slot, the regime a slow
  Markov chain: at each step, with probability ``share``, the regime is drawn again from
  the regime prior (``switching_weight`` on the switching one, the rest shared evenly); a
  regime changed to is entered in its stationary mode, an unchanged one keeps its modes'
  chain. A room moves by the dynamics of the regime it ends in:
  ``A[(r, a), (r', b)] = S[a, b] D_{z(b)}[r, r']``. This is the interacting-multiple-model
  form of a jump-Markov system (Blom & Bar-Shalom 1988, "The interacting multiple model
  algorithm for systems with Markovian switching coefficients", IEEE Trans. Automatic
  Control 33(8)), here exact on a finite state (Shkurti 2013 sec. 2.1), and the
  state-space form of tracking the best of several predictors with a fixed share (Herbster
  & Warmuth 1998, "Tracking the best expert", Machine Learning 32): the filter moves its
  weight to the regime whose predictions explain the frames, so a drive whose classifier
  rarely errs is followed nearly frame by frame and a confused one filtered hard, without
  labels. Every slot is observed through the same ``L_t`` (the switching regime's confused
  mode as in :class:`Switching`), so the regimes' predictive probabilities compare on one
  scale.

Beside them: :data:`MODELS` and :func:`model_from_parameters` (a model from its stored
name and parameters), :func:`room_marginal` and :func:`room_path` (expanded state to room).
Every model is a frozen dataclass; functions are pure and never modify their inputs.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from streamplace.errors import UsageError
from streamplace.temporal._checks import FloatArray, unit_probability
from streamplace.temporal.novelty import Novelty
from streamplace.temporal.transitions import Transitions, uniform_stay

#: The observation model the filter runs by default: the fitted switching model (reliable /
#: confused classifier modes, which do not count a run of correlated wrong frames as
#: independent evidence) as one regime among looser plain HMMs (:class:`Regimes`). The
#: switching model alone answered true room changes in 1.4 s in the median over 18 test
#: drives of six procedural labs, the plain HMM in 2.0 s (docs/measurements.md,
#: "Observation models"); among the regimes it leaves fewer drives below the per-frame
#: answer (docs/measurements.md, "Dynamics regimes").
DEFAULT_OBSERVATION = "regimes"
#: The uniform stays of the plain-HMM regimes of :class:`Regimes` (per step, the grid of
#: stays over which ``evaluate``'s hindsight ceiling finds each drive's best filter).
REGIME_STAYS = (0.6, 0.8, 0.9, 0.95, 0.98)


@runtime_checkable
class ObservationModel(Protocol):
    """An observation model on the expanded state ``(room, k)`` (see the module docstring)."""

    name: ClassVar[str]

    def states_per_room(self) -> int: ...

    def expand(self, transitions: Transitions) -> Transitions: ...

    def expand_likelihood(
        self, likelihood: FloatArray | None, novelty: FloatArray | None, prior: FloatArray
    ) -> FloatArray | None:
        """The (S,) likelihood of a frame from its room likelihood (None: rejected), its
        novelty features (None: unknown) and the room prior."""
        ...

    def parameters(self) -> dict[str, float | None]: ...


class _Evidence(ABC):
    """What every model shares: a rejected frame (no likelihood) is no evidence, in any
    auxiliary state; an accepted one is expanded to the (S,) likelihood by the model's
    :meth:`_expand`."""

    def expand_likelihood(
        self, likelihood: FloatArray | None, novelty: FloatArray | None, prior: FloatArray
    ) -> FloatArray | None:
        if likelihood is None:
            return None
        return self._expand(likelihood, novelty, prior)

    @abstractmethod
    def _expand(
        self, likelihood: FloatArray, novelty: FloatArray | None, prior: FloatArray
    ) -> FloatArray:
        """The (S,) likelihood of an accepted frame (module docstring, per model)."""


class _RoomState(_Evidence):
    """A model on the room state itself (``K = 1``): the transitions are the rooms' own."""

    def states_per_room(self) -> int:
        return 1

    def expand(self, transitions: Transitions) -> Transitions:
        return transitions


@dataclass(frozen=True)
class HMM(_RoomState):
    """The plain HMM: every frame independent evidence (Hasasneh 2012 eq. 2.7)."""

    name: ClassVar[str] = "hmm"

    def _expand(
        self, likelihood: FloatArray, novelty: FloatArray | None, prior: FloatArray
    ) -> FloatArray:
        return likelihood

    def parameters(self) -> dict[str, float | None]:
        return {}


@dataclass(frozen=True)
class Switching(_Evidence):
    """Reliable / confused classifier modes, each persistent (see the module docstring)."""

    stay_reliable: float = 0.95
    stay_confused: float = 0.9
    confused_exponent: float = 0.0

    name: ClassVar[str] = "switching"

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "stay_reliable", unit_probability(self.stay_reliable, "stay_reliable")
        )
        object.__setattr__(
            self, "stay_confused", unit_probability(self.stay_confused, "stay_confused")
        )
        object.__setattr__(
            self, "confused_exponent", unit_probability(self.confused_exponent, "confused_exponent")
        )

    def states_per_room(self) -> int:
        return 2

    def mode_matrix(self) -> FloatArray:
        """``M[k, k']``, the mode chain (0 reliable, 1 confused)."""
        sr, sc = self.stay_reliable, self.stay_confused
        return np.array([[sr, 1.0 - sr], [1.0 - sc, sc]], dtype=np.float64)

    def mode_prior(self) -> FloatArray:
        """The mode chain's stationary distribution (uniform when both modes are absorbing)."""
        leave_r, leave_c = 1.0 - self.stay_reliable, 1.0 - self.stay_confused
        if leave_r + leave_c == 0.0:
            return np.array([0.5, 0.5])
        return np.array([leave_c, leave_r], dtype=np.float64) / (leave_r + leave_c)

    def expand(self, transitions: Transitions) -> Transitions:
        matrix = np.kron(transitions.matrix, self.mode_matrix())
        prior = np.kron(transitions.prior, self.mode_prior())
        return _expanded(transitions, matrix, prior)

    def _expand(
        self, likelihood: FloatArray, novelty: FloatArray | None, prior: FloatArray
    ) -> FloatArray:
        out = np.empty(2 * likelihood.shape[0], dtype=np.float64)
        out[0::2] = likelihood
        g = self.confused_exponent
        broad = float(prior @ likelihood)
        if g == 1.0:
            out[1::2] = likelihood
        elif g == 0.0:
            out[1::2] = broad
        else:
            out[1::2] = broad ** (1.0 - g) * np.power(likelihood, g)
        return out

    def parameters(self) -> dict[str, float | None]:
        return _fields(self)


@dataclass(frozen=True)
class Discounted(_RoomState):
    """Evidence discounted by novelty: ``L_t^{w_t}`` (see :class:`Novelty`)."""

    novelty: Novelty = Novelty()  # noqa: RUF009 (a frozen dataclass: one shared default is safe)

    name: ClassVar[str] = "discounted"

    def _expand(
        self, likelihood: FloatArray, novelty: FloatArray | None, prior: FloatArray
    ) -> FloatArray:
        w = self.novelty.weight(novelty)
        if w == 1.0:
            return likelihood
        out: FloatArray = np.power(likelihood, w)
        return out

    def parameters(self) -> dict[str, float | None]:
        return _fields(self.novelty)


@dataclass(frozen=True)
class Dwell(_Evidence):
    """Explicit dwell times: no room change within ``min_dwell`` frames of the last one, a
    constant hazard ``hazard`` after (see the module docstring)."""

    min_dwell: int = 5
    hazard: float = 0.02

    name: ClassVar[str] = "dwell"

    def __post_init__(self) -> None:
        if isinstance(self.min_dwell, bool) or int(self.min_dwell) != self.min_dwell:
            raise UsageError(f"min_dwell must be a whole number of frames, got {self.min_dwell!r}.")
        if not 0 <= int(self.min_dwell) <= 200:
            raise UsageError(f"min_dwell must be in [0, 200], got {self.min_dwell!r}.")
        object.__setattr__(self, "min_dwell", int(self.min_dwell))
        object.__setattr__(self, "hazard", unit_probability(self.hazard, "hazard"))

    def states_per_room(self) -> int:
        return self.min_dwell + 1

    def hazards(self) -> FloatArray:
        """``h(d)`` for ``d = 0..D-1`` (the last is the tail's)."""
        h = np.zeros(self.states_per_room(), dtype=np.float64)
        h[-1] = self.hazard
        return h

    def dwell_prior(self) -> FloatArray:
        """The dwell chain's stationary distribution: survival ``S(d) = prod_{j<d} (1-h(j))``,
        the capped tail weighted ``S(D-1) / h(D-1)`` (all on the tail if ``h = 0``)."""
        d = self.states_per_room()
        if self.hazard == 0.0:
            out = np.zeros(d)
            out[-1] = 1.0
            return out
        weights = np.ones(d, dtype=np.float64)
        weights[-1] = 1.0 / self.hazard
        out_w: FloatArray = weights / weights.sum()
        return out_w

    def expand(self, transitions: Transitions) -> Transitions:
        t = transitions.matrix
        n_rooms = t.shape[0]
        d = self.states_per_room()
        h = self.hazards()
        stay = np.diag(t)
        leave = 1.0 - stay
        # destination of a change, from the off-diagonal of T (none for a room never left)
        dest = np.where(leave[:, None] > 0, t / np.where(leave > 0, leave, 1.0)[:, None], 0.0)
        np.fill_diagonal(dest, 0.0)
        never_left = leave <= 0.0
        matrix = np.zeros((n_rooms * d, n_rooms * d), dtype=np.float64)
        for r in range(n_rooms):
            for k in range(d):
                row = r * d + k
                hk = 0.0 if never_left[r] else h[k]
                matrix[row, r * d + min(k + 1, d - 1)] += 1.0 - hk
                if hk > 0.0:
                    matrix[row, np.arange(n_rooms) * d] += hk * dest[r]
        prior = np.kron(transitions.prior, self.dwell_prior())
        return _expanded(transitions, matrix, prior)

    def _expand(
        self, likelihood: FloatArray, novelty: FloatArray | None, prior: FloatArray
    ) -> FloatArray:
        return np.repeat(likelihood, self.states_per_room())

    def parameters(self) -> dict[str, float | None]:
        return {"min_dwell": float(self.min_dwell), "hazard": self.hazard}


@dataclass(frozen=True)
class Regimes(_Evidence):
    """The switching model as one dynamics regime among plain HMMs of the stays
    :data:`REGIME_STAYS`, the regime hidden and slowly switching (module docstring)."""

    stay_reliable: float = 0.95  #: the switching regime's modes, as in :class:`Switching`
    stay_confused: float = 0.9
    confused_exponent: float = 0.0
    share: float = 0.003  #: per step, the probability of a jump to a regime from the prior
    switching_weight: float = 0.5  #: the switching regime's share of the regime prior

    name: ClassVar[str] = "regimes"

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, unit_probability(getattr(self, f.name), f.name))
        # made once: every accepted frame's emission asks for it
        modes = Switching(self.stay_reliable, self.stay_confused, self.confused_exponent)
        object.__setattr__(self, "_switching", modes)

    @classmethod
    def around(cls, switching: Switching) -> Regimes:
        """The regimes around a (fitted) switching model, with the default share and prior."""
        return cls(switching.stay_reliable, switching.stay_confused, switching.confused_exponent)

    def switching(self) -> Switching:
        """The switching regime's model."""
        modes: Switching = self.__dict__["_switching"]
        return modes

    def states_per_room(self) -> int:
        return 2 + len(REGIME_STAYS)

    def regime_prior(self) -> FloatArray:
        """(1 + len(REGIME_STAYS),) the regime prior: the switching regime first."""
        others = len(REGIME_STAYS)
        rest = (1.0 - self.switching_weight) / others
        return np.array([self.switching_weight, *([rest] * others)], dtype=np.float64)

    def expand(self, transitions: Transitions) -> Transitions:
        n_rooms = transitions.n_rooms
        k = self.states_per_room()
        switching = self.switching()
        zr = self.regime_prior()
        regime = np.array([0, 0, *range(1, k - 1)])  # the regime of each slot
        entry = np.concatenate([switching.mode_prior(), np.ones(k - 2)])
        within = np.eye(k)
        within[:2, :2] = switching.mode_matrix()
        same = regime[:, None] == regime[None, :]
        slots = np.where(
            same,
            (1.0 - self.share + self.share * zr[regime][:, None]) * within,
            self.share * (zr[regime] * entry)[None, :],
        )
        rooms = [transitions.matrix] + [
            uniform_stay(n_rooms, stay, prior=transitions.prior).matrix for stay in REGIME_STAYS
        ]
        matrix = np.zeros((n_rooms, k, n_rooms, k), dtype=np.float64)
        for a in range(k):
            for b in range(k):
                matrix[:, a, :, b] = slots[a, b] * rooms[regime[b]]
        prior = np.kron(transitions.prior, zr[regime] * entry)
        return _expanded(transitions, matrix.reshape(n_rooms * k, n_rooms * k), prior)

    def _expand(
        self, likelihood: FloatArray, novelty: FloatArray | None, prior: FloatArray
    ) -> FloatArray:
        k = self.states_per_room()
        modes = self.switching()._expand(likelihood, novelty, prior)
        out = np.repeat(likelihood, k)
        out[0::k] = modes[0::2]
        out[1::k] = modes[1::2]
        return out

    def parameters(self) -> dict[str, float | None]:
        return _fields(self)


#: The observation models by name, each under its own ``name``.
MODELS: dict[str, type[HMM] | type[Switching] | type[Discounted] | type[Dwell] | type[Regimes]] = {
    model.name: model for model in (HMM, Switching, Discounted, Dwell, Regimes)
}


def model_from_parameters(name: str, parameters: Mapping[str, float | None]) -> ObservationModel:
    """The model called ``name`` with ``parameters`` (as from ``parameters()``): what a
    model file or a results log stores is ``name`` and this dictionary."""
    if name not in MODELS:
        raise UsageError(f"unknown observation model {name!r}; one of {sorted(MODELS)}.")
    try:
        if name == Discounted.name:
            return Discounted(Novelty(**parameters))  # type: ignore[arg-type]
        if name == Dwell.name:
            return Dwell(
                min_dwell=int(parameters["min_dwell"] or 0),
                hazard=float(parameters["hazard"] or 0.0),
            )
        return MODELS[name](**parameters)  # type: ignore[arg-type]
    except (TypeError, KeyError) as error:
        raise UsageError(f"bad parameters for observation model {name!r}: {error}") from None


def room_marginal(belief: FloatArray, states_per_room: int) -> FloatArray:
    """``b(r) = sum_k b(r, k)`` of an (S,) or (N, S) expanded belief."""
    if states_per_room == 1:
        return belief
    shape = (*belief.shape[:-1], belief.shape[-1] // states_per_room, states_per_room)
    out: FloatArray = belief.reshape(shape).sum(axis=-1)
    return out


def room_path(path: NDArray[np.int64], states_per_room: int) -> NDArray[np.int64]:
    """The rooms of an expanded state path."""
    return path // states_per_room


def _expanded(
    transitions: Transitions, matrix: NDArray[np.floating], prior: NDArray[np.floating]
) -> Transitions:
    return Transitions(
        matrix=np.asarray(matrix, dtype=np.float64),
        prior=np.asarray(prior, dtype=np.float64),
        step_seconds=transitions.step_seconds,
        relax_seconds=transitions.relax_seconds,
        step_metres=transitions.step_metres,
    )


def _fields(instance: object) -> dict[str, float | None]:
    return {f.name: getattr(instance, f.name) for f in fields(instance)}  # type: ignore[arg-type]
