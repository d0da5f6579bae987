"""`QSpec`, the eight specifications of a Q-learning task, and the per-activity learner.

Utgoff & Cohen list what must be specified (and tinkered with) before Q-learning can learn an
activity: (1) the state space, (2) the operators, (3) the function approximator, (4) the
immediate reward, (5) the penultimate (terminal) reward, (6) the step size alpha, (7) the
discount gamma, (8) the exploration strategy. `QSpec` holds one validated field per item, plus
the persistence `patience` of the paper's control, so that "programming in specification space"
is a matter of swapping fields, and a named preset reproduces the paper.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields, replace
from functools import partial
from typing import Callable, Literal, Union

import numpy as np

from hierarl.activities.exploration import EpsilonGreedy, Exploration
from hierarl.approximators.base import ApproximatorFactory
from hierarl.errors import DivergenceError, SpecError

__all__ = ["QSpec", "ActivityLearner", "RewardFn", "REWARDS", "PRESETS"]

RewardFn = Callable[[float, float, int], float]
"""Immediate reward of one operator application: `(distance_before, distance_after, steps)`.
A reward whose attribute `sees_states` is True is called with the application's start and end
states too, `(distance_before, distance_after, steps, state, next_state)` (the shapes of
`hierarl.shaping` that need them: potentials over states, continuity, belief critics)."""


def _distance_reduction(before: float, after: float, steps: int) -> float:
    return before - after


def _step_cost(before: float, after: float, steps: int) -> float:
    return -float(steps)


REWARDS: dict[str, RewardFn] = {
    "distance-reduction": _distance_reduction,
    "step-cost": _step_cost,
}
"""Named immediate rewards. The paper chose distance reduction over -1 per step because "some
steps are better than others"."""


def _default_approximator() -> ApproximatorFactory:
    from hierarl.approximators import ObliqueLinearTree

    return ObliqueLinearTree


@dataclass(frozen=True)
class QSpec:
    """The specification of one activity's Q-learning task.

    Fields
    ------
    state : "mapped" or "mapped-scaled"
        (1) The paper's mapped state (raw values, overshoot/undershoot for goal variables), or
        the same with every feature divided by its variable's span.
    operators : "all" or "unsatisfied"
        (2) Which of the activity's operators are candidates at a decision: all of them (the
        paper), or only effectors and sub-activities whose goal does not already hold. An
        activity whose goal holds has nothing to do: applying it takes no step, teaches
        nothing but "useless here", and at a root that never gives up it can be chosen again
        and again until exploration breaks the loop.
    approximator : factory
        (3) Called as `factory(learning_rate=alpha, n_features=d)` once per approximator; a class from
        `hierarl.approximators` or a `functools.partial` of one.
    reward : name or callable
        (4) Immediate reward `(d_before, d_after, steps) -> float`: "distance-reduction" (the
        paper) or "step-cost" (-1 per primitive step), or your own callable.
    terminal_reward : float
        (5) The paper's penultimate reward, added when the activity's goal is reached (0).
    alpha : float in (0, 1]
        (6) Step size: how far Q(x, op) moves toward its target per update.
    gamma : float in [0, 1]
        (7) Discount per primitive step; 0 makes Q the expected immediate reward.
    exploration : Exploration
        (8) Operator selection, e.g. `EpsilonGreedy(0.02)` (98 % greedy).
    patience : int >= 1
        Persistence: an invoked sub-activity returns after this many consecutive applications
        of its operators that fail to reach a new minimum distance to its goal.
    no_progress : "retry" or "exclude"
        What an activity may choose where it has been before without progress (persistent
        control). "retry" (the paper): any candidate. "exclude": not an operator it already
        applied at this same state since its last new minimum distance to its goal, unless it
        applied every candidate there (then that state's exclusions are lifted). With gamma 0
        and distance-reduction rewards an application that makes no progress is worth about
        nothing, like every other one that does not finish the goal, so a greedy activity can
        cycle: a root that never gives up re-invokes a sub-activity whose goal already holds
        (no step, same state) until the decision cap, or alternates Lower and Lift (back to
        the same state) until the step cap. Excluding ends every such cycle within one round
        of the candidates at a state, and changes nothing where the activity does not return
        to a state without progress.
    q_limit : float > 0
        A Q value or target beyond +/- this is reported as divergence (`DivergenceError`),
        like a non-finite one: a diverging Q function grows for thousands of updates before it
        overflows, failing every trial meanwhile, and the paper's distance rewards are
        bounded by the variables' spans.
    q_bound : float > 0 or None
        With `q_bound_trials`: a learner whose Q values or targets pass +/- this in each of
        `q_bound_trials` consecutive trials is reported as diverged (`DivergenceError`)
        there, instead of after the thousands of capped trials it takes to reach `q_limit`
        (a gamma 0.95 hierarchy passes 1,000 about a hundred trials before 1e6). The
        distance-reduction rewards telescope, so no Q value of them exceeds twice the largest
        distance to the goal; a bound well beyond that is clear divergence. None (the
        default): `q_limit` alone.
    q_bound_trials : int >= 1
        The consecutive trials `q_bound` must be passed in.
    """

    state: Literal["mapped", "mapped-scaled"] = "mapped-scaled"
    operators: Literal["all", "unsatisfied"] = "unsatisfied"
    approximator: ApproximatorFactory = field(default_factory=_default_approximator)
    reward: Union[str, RewardFn] = "distance-reduction"
    terminal_reward: float = 0.0
    alpha: float = 0.3
    gamma: float = 0.0
    exploration: Exploration = field(
        default_factory=lambda: EpsilonGreedy(0.02, final_epsilon=0.002, decay_trials=1000))
    patience: int = 4
    no_progress: Literal["retry", "exclude"] = "exclude"
    q_limit: float = 1e6
    q_bound: float | None = None
    q_bound_trials: int = 10

    def __post_init__(self) -> None:
        def bad(name: str, value: object, valid: str) -> SpecError:
            return SpecError(f"QSpec.{name}: got {value!r}; valid values are {valid}")

        if self.state not in ("mapped", "mapped-scaled"):
            raise bad("state", self.state, "'mapped' or 'mapped-scaled'")
        if self.operators not in ("all", "unsatisfied"):
            raise bad("operators", self.operators, "'all' or 'unsatisfied'")
        if not callable(self.approximator):
            raise bad("approximator", self.approximator, "a factory such as ObliqueLinearTree")
        if isinstance(self.reward, str) and self.reward not in REWARDS:
            raise bad("reward", self.reward, f"one of {sorted(REWARDS)} or a callable")
        if not isinstance(self.reward, str) and not callable(self.reward):
            raise bad("reward", self.reward, f"one of {sorted(REWARDS)} or a callable")
        def real(v: object) -> bool:
            return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)

        if not real(self.terminal_reward):
            raise bad("terminal_reward", self.terminal_reward, "a finite number")
        if not (real(self.alpha) and 0.0 < self.alpha <= 1.0):
            raise bad("alpha", self.alpha, "a number in (0, 1]")
        if not (real(self.gamma) and 0.0 <= self.gamma <= 1.0):
            raise bad("gamma", self.gamma, "a number in [0, 1]")
        if not isinstance(self.exploration, Exploration):
            raise bad("exploration", self.exploration, "an Exploration such as EpsilonGreedy(0.02)")
        if isinstance(self.patience, bool) or not isinstance(self.patience, int) or self.patience < 1:
            raise bad("patience", self.patience, "an integer >= 1")
        if self.no_progress not in ("retry", "exclude"):
            raise bad("no_progress", self.no_progress, "'retry' or 'exclude'")
        if not (real(self.q_limit) and self.q_limit > 0):
            raise bad("q_limit", self.q_limit, "a positive number")
        if self.q_bound is not None and not (real(self.q_bound) and self.q_bound > 0):
            raise bad("q_bound", self.q_bound, "a positive number or None")
        if (isinstance(self.q_bound_trials, bool) or not isinstance(self.q_bound_trials, int)
                or self.q_bound_trials < 1):
            raise bad("q_bound_trials", self.q_bound_trials, "an integer >= 1")

    @classmethod
    def utgoff_cohen_1998(cls) -> "QSpec":
        """The paper's configuration: raw mapped state, every operator a candidate, one ATI per
        operator, distance-reduction reward, terminal reward 0, alpha 0.3, gamma 0, 98 %
        greedy, patience 4, and an operator that made no progress may be chosen again at once
        (`no_progress="retry"`: the paper names no rule against it)."""
        from hierarl.approximators import ObliqueLinearTree

        return cls(state="mapped", operators="all", approximator=ObliqueLinearTree,
                   reward="distance-reduction", terminal_reward=0.0, alpha=0.3, gamma=0.0,
                   exploration=EpsilonGreedy(0.02), patience=4, no_progress="retry")

    @classmethod
    def paper_as_run(cls) -> "QSpec":
        """The paper's configuration as the paper ran it: `utgoff_cohen_1998()` with every
        ATI held at a single leaf (`ObliqueLinearTree` with `max_leaves=1`, one linear unit
        per operator). The paper reports that its trees "always remained a leaf, i.e. a single
        linear fit"; hierarl's ATI, given the same experience, splits a few of them, so this
        preset is the learner the paper's Figure 3 was measured with, and the difference from
        `utgoff_cohen_1998()` is what splitting does."""
        from hierarl.approximators import Configured, ObliqueLinearTree

        return cls.utgoff_cohen_1998().replace(
            approximator=Configured(ObliqueLinearTree, max_leaves=1))

    @classmethod
    def fast(cls) -> "QSpec":
        """The default with exploration that ends: epsilon falls from 2 % to 0 over the first
        500 trials (the default falls to 0.2 % over 1,000). Measured on Obtain over seeds 0-9
        it reaches the default's plateau about twice as fast (block 10 at about 1.1 instead of
        1.4, learning cost about 14,000 primitive steps instead of 29,000) and settles lower
        (about 1.01); after trial 500 it is greedy, and `no_progress="exclude"` is what keeps
        a greedy root from cycling."""
        return cls(exploration=EpsilonGreedy(0.02, final_epsilon=0.0, decay_trials=500))

    @property
    def reward_fn(self) -> RewardFn:
        return REWARDS[self.reward] if isinstance(self.reward, str) else self.reward

    def replace(self, **changes: object) -> "QSpec":
        """A copy with some fields changed (validated again); unknown names are refused."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise SpecError(f"QSpec has no field(s) {unknown}; its fields are {sorted(known)}")
        return replace(self, **changes)

    def describe(self) -> dict[str, object]:
        """Plain values of every field, for run records and reports."""
        def plain(v: object) -> object:
            if isinstance(v, (int, float, str)) or v is None:
                return v
            if isinstance(v, partial):
                return f"{v.func.__name__}({', '.join(f'{k}={x!r}' for k, x in v.keywords.items())})"
            return getattr(v, "__name__", None) or repr(v)
        return {f.name: plain(getattr(self, f.name)) for f in fields(self)}


class ActivityLearner:
    """The Q function of one activity, one approximator per operator over the mapped features,
    and its update rule."""

    def __init__(self, activity: str, operator_names: list[str], n_features: int, spec: QSpec):
        self.activity = activity
        self.operator_names = operator_names
        self.spec = spec
        self.n_ops = len(operator_names)
        self.approximators = [spec.approximator(learning_rate=spec.alpha, n_features=n_features)
                              for _ in operator_names]
        self._predictors = [a.predict_one for a in self.approximators]
        self._select = spec.exploration.select
        self._gamma = spec.gamma
        self._terminal = spec.terminal_reward
        self._limit = spec.q_limit
        # one comparison pair in `update` for both bounds; `_past` tells them apart
        self._bound = min(spec.q_limit, spec.q_bound or math.inf)
        self._past = (-1, 0)  # (the last trial with a value past q_bound, consecutive ones)

    def q_values(self, x: np.ndarray) -> list[float]:
        """Q(x, op) for every operator, in operator order."""
        return [predict(x) for predict in self._predictors]

    values = q_values
    """The values operators are selected by (`select`): Q itself here; a learner that guides
    its choices by other values (`hierarl.shaping.MemoryGuidedLearner`) overrides this, while
    the backup in `update` always bootstraps from `q_values`."""

    def select(self, q: list[float], rng: np.random.Generator, trial: int) -> int:
        """The operator to apply given its values `q`, by the spec's exploration strategy."""
        return self._select(q, rng, trial)

    def update(self, x: np.ndarray, op: int, old: float, reward: float,
               x_next: np.ndarray | None, steps: int, done: bool, trial: int) -> None:
        """One Q-learning backup of Q(x, op), whose value was `old`, after an application
        that took `steps` primitive steps.

        The target is `reward + terminal_reward` when the goal was reached, else
        `reward + gamma**max(steps, 1) * max Q(x_next)` (with gamma 0, just the reward). A
        target or value that is non-finite or beyond `q_limit` raises `DivergenceError`.
        """
        if done:
            target = reward + self._terminal
        elif self._gamma > 0.0 and x_next is not None:
            # at least one step of discount: an application that changed nothing must not be
            # worth as much as the best operator here, or it becomes a loop that pays
            target = reward + self._gamma ** max(steps, 1) * max(self.q_values(x_next))
        else:
            target = reward
        bound = self._bound
        if not (-bound <= target <= bound and -bound <= old <= bound):  # False for nan too
            self._out_of_bounds(op, old, target, trial)
        self.approximators[op].learn_one(x, target)

    def _out_of_bounds(self, op: int, old: float, target: float, trial: int) -> None:
        """`old` or `target` is past `q_bound` or `q_limit` (or not finite): raise
        `DivergenceError` past `q_limit`, or once `q_bound` has been passed in
        `q_bound_trials` consecutive trials; else count this trial."""
        limit = self._limit
        value = old if -self._bound <= target <= self._bound else target
        if not (-limit <= target <= limit and -limit <= old <= limit):
            raise DivergenceError(self.activity, self.operator_names[op], trial,
                                  old if -limit <= target <= limit else target)
        last, run = self._past
        if trial != last:
            run = run + 1 if trial == last + 1 else 1
            self._past = (trial, run)
            if run >= self.spec.q_bound_trials:
                raise DivergenceError(self.activity, self.operator_names[op], trial, value)


PRESETS: dict[str, Callable[[], QSpec]] = {
    "default": QSpec,
    "utgoff-cohen-1998": QSpec.utgoff_cohen_1998,
    "paper-as-run": QSpec.paper_as_run,
    "fast": QSpec.fast,
}
"""Named specs (the CLI's `--spec`): the default, the paper's configuration, the paper's
configuration as run (its trees held at one leaf), and the default with exploration that ends
by trial 500 (`fast`)."""
