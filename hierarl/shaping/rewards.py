"""Reward shapes: the immediate reward as a declared, swappable, validated specification.

Every shape is a `Reward`, a `RewardFn` (`(d_before, d_after, steps) -> float`, see
`hierarl.activities.learner`) that may also ask for the transition's states: a shape whose
`sees_states` is True is called as `(d_before, d_after, steps, state, next_state)`. The
distances are the learner's cost, its distance to the goal: for an activity the distance of its
mapped state to its goal, for `FlatQ` the world's `min_steps` to the goal, in the `Advection`
world (goal `{cost: 0}`) the L2 norm over the cost window. So a shape is given as the `reward`
of a `QSpec` or of `FlatQ`, and the executors pass the states only to shapes that want them.

The family (thesis, Table 3.1), of the cost l after the application:

    ========================  ======================  =====================================
    CostReward(...)           reward                  note
    ========================  ======================  =====================================
    "linear", "negative"      -l / scale
    "linear", "positive"      offset - l / scale      the thesis's "-l + 5"
    "exponential", negative   exp(-l / scale) - 1
    "exponential", positive   exp(-l / scale)
    "gaussian", "negative"    exp(-l^2 / 2 s^2) - 1   s = scale; the thesis's best
    "gaussian", "positive"    exp(-l^2 / 2 s^2)
    HyperbolicReward(scale)   clip(s / l, 1, 1e5)     one sign (positive)
    ========================  ======================  =====================================

The table's last shape, displacement conservation, reads the wave at the actuator, which the
cost does not hold: it is `hierarl.domains.advection.DisplacementConservation`.

Terms added to a base reward (a `Reward`, a `REWARDS` name, or any `RewardFn`):
`PotentialShaping` (F = gamma^k Phi(s') - Phi(s), Ng, Harada & Russell 1999), with Phi from
`DeclaredPotential` (a function of the state), `LearnedPotential` (a trained regressor over
the state, e.g. a shaping function learned on an earlier task) or `DistancePotential` (minus a
multiple of the distance to the goal); `ContinuityPenalty` (successive actuator levels that
jump); `BeliefCritic` (a fixed prior belief about good actions). Each says in its docstring
whether it preserves optimal policies.
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable, ClassVar, Literal

import numpy as np

from hierarl.activities.learner import REWARDS, RewardFn
from hierarl.errors import SpecError

__all__ = ["Reward", "CostReward", "HyperbolicReward", "PotentialShaping", "Potential", "DeclaredPotential",
           "LearnedPotential", "DistancePotential", "ContinuityPenalty", "BeliefCritic",
           "reward_with_states", "COST_SHAPES"]

COST_SHAPES = ("linear", "exponential", "gaussian")
"""The functions of the cost in `CostReward`."""


def _real(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _bad(owner: str, name: str, value: object, valid: str) -> SpecError:
    return SpecError(f"{owner}.{name}: got {value!r}; valid values are {valid}")


def _finite(owner: str, value: float) -> float:
    if not math.isfinite(value):
        raise SpecError(f"{owner} produced a non-finite value {value!r}")
    return value


class Reward(ABC):
    """A reward function with a declared contract.

    `sees_states` says whether the executors must pass the transition's states;
    `preserves_optimal_policy` whether adding it (or, for a base reward, choosing it) leaves
    the optimal policies of the task unchanged in general.
    """

    sees_states: ClassVar[bool] = False
    preserves_optimal_policy: ClassVar[bool] = False

    @abstractmethod
    def __call__(self, before: float, after: float, steps: int,
                 state: tuple | None = None, next_state: tuple | None = None) -> float:
        """The reward of one application that moved the cost from `before` to `after`."""


def _base_fn(owner: str, base: "str | RewardFn") -> tuple[RewardFn, bool]:
    """The base reward as a callable, and whether it wants the states."""
    if isinstance(base, str):
        if base not in REWARDS:
            raise _bad(owner, "base", base, f"one of {sorted(REWARDS)}, a Reward or a callable")
        return REWARDS[base], False
    if not callable(base):
        raise _bad(owner, "base", base, f"one of {sorted(REWARDS)}, a Reward or a callable")
    return base, bool(getattr(base, "sees_states", False))


def reward_with_states(reward: RewardFn) -> bool:
    """Whether `reward` must be called with the transition's states (executors use this)."""
    return bool(getattr(reward, "sees_states", False))


@dataclass(frozen=True)
class CostReward(Reward):
    """A function of the cost after the application, the thesis's reward family (Table 3.1).

    shape : "linear", "exponential" or "gaussian"
    sign : "negative" (0 at best, below 0 elsewhere) or "positive" (above 0 where the negative
        one is 0, so the agent still "stacks up reward when doing the wrong thing")
    scale : float > 0
        The cost unit: l / scale in the linear and exponential shapes, sigma of the Gaussian.
    offset : float
        Added by the positive linear shape: `offset - l / scale` (the thesis's 5).

    Optimal policies: a reward that depends on the cost alone is a new objective. With
    gamma = 0 (one-step values) every shape ranks the actions of a state by their cost after,
    so all six have the optimal policy of the cost itself; with gamma > 0 the sum of a
    non-linear function of the costs is a different objective (a Gaussian ignores large costs
    that the linear one punishes), and a positive shape rewards long episodes, so they do
    not preserve optimal policies in general.
    """

    shape: Literal["linear", "exponential", "gaussian"] = "gaussian"
    sign: Literal["negative", "positive"] = "negative"
    scale: float = 1.0
    offset: float = 5.0

    def __post_init__(self) -> None:
        if self.shape not in COST_SHAPES:
            raise _bad("CostReward", "shape", self.shape, f"one of {list(COST_SHAPES)}")
        if self.sign not in ("negative", "positive"):
            raise _bad("CostReward", "sign", self.sign, "'negative' or 'positive'")
        if not (_real(self.scale) and self.scale > 0):
            raise _bad("CostReward", "scale", self.scale, "a finite number > 0")
        if not _real(self.offset):
            raise _bad("CostReward", "offset", self.offset, "a finite number")

    @property
    def name(self) -> str:
        return f"{self.shape}-{self.sign}"

    def __call__(self, before: float, after: float, steps: int,
                 state: tuple | None = None, next_state: tuple | None = None) -> float:
        z = after / self.scale
        if self.shape == "linear":
            return -z + (self.offset if self.sign == "positive" else 0.0)
        value = math.exp(-z) if self.shape == "exponential" else math.exp(-0.5 * z * z)
        return value if self.sign == "positive" else value - 1.0

    def batch(self, after: np.ndarray) -> np.ndarray:
        """The reward of many applications at once from their costs after (a vector env's
        step): `__call__`'s formula on arrays."""
        z = np.asarray(after, dtype=np.float64) / self.scale
        if self.shape == "linear":
            return -z + (self.offset if self.sign == "positive" else 0.0)
        value = np.exp(-z) if self.shape == "exponential" else np.exp(-0.5 * z * z)
        return value if self.sign == "positive" else value - 1.0


@dataclass(frozen=True)
class HyperbolicReward(Reward):
    """The thesis's hyperbolic shape (Table 3.1, "Hyperbolic: clip(1/l, 1, 10^5)"), of the
    cost l after the application: clip(scale / l, 1, 1e5) (scale = 1 is the thesis's; l = 0,
    perfect cancellation, is the cap 1e5).

    It has one sign: positive, at least 1 per step whatever the agent does (the thesis
    measured 0.86 on its test metric, below every positive twin of Table 3.2), and almost
    all of its range lies below l = scale, so a learner far from cancelling sees a flat 1.
    Optimal policies: as `CostReward`'s (a decreasing function of the cost: one-step
    rankings kept, a new objective for gamma > 0).
    """

    scale: float = 1.0
    cap: ClassVar[float] = 1e5
    name: ClassVar[str] = "hyperbolic"

    def __post_init__(self) -> None:
        if not (_real(self.scale) and self.scale > 0):
            raise _bad("HyperbolicReward", "scale", self.scale, "a finite number > 0")

    def __call__(self, before: float, after: float, steps: int,
                 state: tuple | None = None, next_state: tuple | None = None) -> float:
        return min(max(self.scale / after, 1.0), self.cap) if after > 0 else self.cap

    def batch(self, after: np.ndarray) -> np.ndarray:
        """`__call__` of many costs after at once (a vector env's step)."""
        after = np.asarray(after, dtype=np.float64)
        with np.errstate(divide="ignore"):
            return np.clip(np.where(after > 0, self.scale / after, self.cap), 1.0, self.cap)


class Potential(ABC):
    """Phi of a state (and its distance to the goal), for `PotentialShaping`."""

    sees_states: ClassVar[bool] = True

    @abstractmethod
    def __call__(self, state: tuple | None, distance: float) -> float: ...


@dataclass(frozen=True)
class DeclaredPotential(Potential):
    """Phi(s) = fn(s), a function of the state tuple that the modeller declares."""

    fn: Callable[[tuple], float]

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise _bad("DeclaredPotential", "fn", self.fn, "a callable state -> float")

    def __call__(self, state: tuple | None, distance: float) -> float:
        return float(self.fn(state))


@dataclass(frozen=True)
class LearnedPotential(Potential):
    """Phi(s) = model.predict_one(features(s)): a learned shaping function, e.g. the value
    function an agent learned on an earlier task over a shared agent-space (Konidaris & Barto
    2006), or any `hierarl.approximators` regressor trained offline. `features` maps a state
    tuple to the model's input (default: the state as a float array)."""

    model: object
    features: Callable[[tuple], np.ndarray] | None = None

    def __post_init__(self) -> None:
        if not callable(getattr(self.model, "predict_one", None)):
            raise _bad("LearnedPotential", "model", self.model,
                       "a regressor with predict_one(x), such as LinearLMS")
        if self.features is not None and not callable(self.features):
            raise _bad("LearnedPotential", "features", self.features, "a callable or None")

    def __call__(self, state: tuple | None, distance: float) -> float:
        x = self.features(state) if self.features else np.asarray(state, dtype=float)
        return float(self.model.predict_one(x))


@dataclass(frozen=True)
class DistancePotential(Potential):
    """Phi(s) = -weight * distance to the goal: "closer is better", needing no state."""

    weight: float = 1.0
    sees_states: ClassVar[bool] = False

    def __post_init__(self) -> None:
        if not (_real(self.weight) and self.weight > 0):
            raise _bad("DistancePotential", "weight", self.weight, "a finite number > 0")

    def __call__(self, state: tuple | None, distance: float) -> float:
        return -self.weight * distance


@dataclass(frozen=True)
class PotentialShaping(Reward):
    """base + F, F = gamma^steps Phi(s') - Phi(s) (potential-based reward shaping).

    gamma must be the learner's discount (per primitive step; `steps` is the length of the
    application, so an activity's multi-step application telescopes too). Over any path
    s_0 ... s_T the terms sum to gamma^T Phi(s_T) - Phi(s_0), which is why the optimal
    policies are preserved (Ng, Harada & Russell 1999): every policy's return from s_0 is
    shifted by the same -Phi(s_0) when Phi is 0 at the goal (episodes that end there) or
    gamma^T Phi(s_T) vanishes. Preserves optimal policies: yes, for the learner's gamma. A
    learner still converges through different values, which is the point: a good Phi makes
    early greedy choices better.
    """

    base: "str | RewardFn" = "step-cost"
    potential: Potential = field(default_factory=DistancePotential)
    gamma: float = 1.0
    preserves_optimal_policy: ClassVar[bool] = True

    def __post_init__(self) -> None:
        fn, base_states = _base_fn("PotentialShaping", self.base)
        if not isinstance(self.potential, Potential):
            raise _bad("PotentialShaping", "potential", self.potential,
                       "a DeclaredPotential, LearnedPotential or DistancePotential")
        if not (_real(self.gamma) and 0.0 <= self.gamma <= 1.0):
            raise _bad("PotentialShaping", "gamma", self.gamma, "a number in [0, 1]")
        object.__setattr__(self, "_fn", fn)
        object.__setattr__(self, "_base_states", base_states)

    @property
    def sees_states(self) -> bool:  # type: ignore[override]
        return self._base_states or self.potential.sees_states

    def __call__(self, before: float, after: float, steps: int,
                 state: tuple | None = None, next_state: tuple | None = None) -> float:
        base = (self._fn(before, after, steps, state, next_state) if self._base_states
                else self._fn(before, after, steps))
        phi = self.potential
        shaped = self.gamma ** steps * phi(next_state, after) - phi(state, before)
        return _finite("PotentialShaping", base + shaped)


@dataclass(frozen=True)
class ContinuityPenalty(Reward):
    """base - weight * max(|s'[index] - s[index]| - tolerance, 0): successive actions too far
    apart are penalised (thesis 3.2), read from the state variable that holds the action last
    applied (`Advection`'s `control`); build it by name with `ContinuityPenalty.on(space, ...)`.

    Preserves optimal policies: no. It is a term of a new objective that trades cost for
    smoothness; with a `tolerance` above the largest jump of the optimal control (a smooth
    wave sampled finely) and gamma = 0 it leaves that control's ranking intact, but it can
    make a worse smooth control look better.
    """

    index: int
    weight: float = 1.0
    tolerance: float = 0.0
    base: "str | RewardFn" = "distance-reduction"
    sees_states: ClassVar[bool] = True

    def __post_init__(self) -> None:
        fn, base_states = _base_fn("ContinuityPenalty", self.base)
        if isinstance(self.index, bool) or not isinstance(self.index, int) or self.index < 0:
            raise _bad("ContinuityPenalty", "index", self.index, "a state index >= 0 (use .on())")
        if not (_real(self.weight) and self.weight >= 0):
            raise _bad("ContinuityPenalty", "weight", self.weight, "a finite number >= 0")
        if not (_real(self.tolerance) and self.tolerance >= 0):
            raise _bad("ContinuityPenalty", "tolerance", self.tolerance, "a finite number >= 0")
        object.__setattr__(self, "_fn", fn)
        object.__setattr__(self, "_base_states", base_states)

    @classmethod
    def on(cls, space, variable: str, **kwargs: object) -> "ContinuityPenalty":
        """The penalty on the state variable named `variable` of `space`."""
        if variable not in space:
            raise _bad("ContinuityPenalty", "variable", variable, f"one of {space.names}")
        return cls(index=space.index(variable), **kwargs)

    def __call__(self, before: float, after: float, steps: int,
                 state: tuple | None = None, next_state: tuple | None = None) -> float:
        base = (self._fn(before, after, steps, state, next_state) if self._base_states
                else self._fn(before, after, steps))
        jump = abs(next_state[self.index] - state[self.index])
        return _finite("ContinuityPenalty", base - self.weight * max(jump - self.tolerance, 0.0))


@dataclass(frozen=True)
class BeliefCritic(Reward):
    """base - weight * belief(s, s'): an internal critic with a fixed prior belief (belief
    reward shaping, Marom & Rosman 2018, simplified as in thesis 3.3: the belief is not
    updated). `belief(state, next_state)` is the critic's disagreement with the action that
    led from `state` to `next_state`, a finite number >= 0 (0: the action is what the belief
    prescribes); `hierarl.domains.advection.belief.energy_belief` is the thesis's energy-conservation
    belief for `Advection`.

    Preserves optimal policies: no, unless the belief is 0 on an optimal policy's actions and
    the learner is one-step (gamma = 0): then the optimal action loses nothing and every
    other loses something. A wrong belief biases the agent toward the modeller's prejudice.
    """

    belief: Callable[[tuple, tuple], float]
    weight: float = 1.0
    base: "str | RewardFn" = "distance-reduction"
    sees_states: ClassVar[bool] = True

    def __post_init__(self) -> None:
        fn, base_states = _base_fn("BeliefCritic", self.base)
        if not callable(self.belief):
            raise _bad("BeliefCritic", "belief", self.belief,
                       "a callable (state, next_state) -> disagreement >= 0")
        if not (_real(self.weight) and self.weight >= 0):
            raise _bad("BeliefCritic", "weight", self.weight, "a finite number >= 0")
        object.__setattr__(self, "_fn", fn)
        object.__setattr__(self, "_base_states", base_states)

    def __call__(self, before: float, after: float, steps: int,
                 state: tuple | None = None, next_state: tuple | None = None) -> float:
        base = (self._fn(before, after, steps, state, next_state) if self._base_states
                else self._fn(before, after, steps))
        disagreement = float(self.belief(state, next_state))
        if not (math.isfinite(disagreement) and disagreement >= 0):
            raise SpecError(f"BeliefCritic.belief returned {disagreement!r}; it must be a "
                            f"finite disagreement >= 0")
        return _finite("BeliefCritic", base - self.weight * disagreement)

