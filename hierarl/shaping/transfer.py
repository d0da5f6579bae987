"""Transfer between tasks: from scratch, direct transfer, memory-guided exploration.

Peterson, Owens & Carroll (2001) shape a second task (wall following) with the Q values of a
first (wall avoidance) on the same world and operators, only the reward changed. They compare:

* **scratch** -- the old values are ignored;
* **direct transfer** -- the old task's Q values are the new task's initial values. In the
  paper it fails (in our navigation world it does not: experiments/README.md): where the two
  tasks' optimal policies differ the agent must first *unlearn* the old values,
  and any step size that unlearns fast also overwrites what was right (their Section 3; see
  `hierarl.worlds.DecisionTree` and `hierarl.shaping.tree_transfer`);
* **memory-guided exploration** -- the new Q starts afresh and learns from the new rewards
  alone, while operators are *chosen* by `Eval(s, a) = W1 Q(s, a) + W2 oldQ(s, a)` with the old
  values kept apart, frozen, and W2 decaying to 0 on a schedule (W1 = 1, W2 = 0.1 -> 0 by
  50,000 steps in the paper), so the old policy biases early exploration and the final policy
  rests on the new values only. The paper chooses *best* on Eval ("a version of choose best
  exploration with an evaluation function"): `selection="greedy"`. The project's first form,
  which kept the new task's own exploration (epsilon-greedy) on Eval, stays the default under
  the name `"epsilon-greedy"`, so the numbers measured with it are reproduced as they were.

All three work on `ActivityLearner`s, so any activity can be shaped whose operators (names and
order) and features match between the two tasks: `transfer_learner` for one learner,
`transfer_executor` for every matching activity of a hierarchy.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from hierarl.activities.exploration import greedy
from hierarl.activities.learner import ActivityLearner
from hierarl.errors import SpecError

if TYPE_CHECKING:
    from hierarl.activities.control import Executor

__all__ = ["MemoryGuided", "MemoryGuidedLearner", "TRANSFERS", "Transfer", "Selection",
           "SELECTIONS", "transfer_learner", "transfer_executor"]

Transfer = Literal["scratch", "direct", "memory-guided"]
TRANSFERS: tuple[str, ...] = ("scratch", "direct", "memory-guided")
"""The transfer methods, by name."""

Selection = Literal["greedy", "epsilon-greedy"]
SELECTIONS: tuple[str, ...] = ("greedy", "epsilon-greedy")
"""How memory-guided exploration chooses on Eval: the paper's choose-best ("greedy", ties
broken uniformly), or the new task's own exploration strategy ("epsilon-greedy": the spec's,
whatever it is)."""


@dataclass(frozen=True)
class MemoryGuided:
    """The weights of memory-guided exploration and W2's schedule.

    `w2` falls linearly from its value at the learner's first decision to 0 at `decay_steps`
    decisions (for an activity over primitive effectors, a decision is a step); the paper says
    only that W2 "decayed to 0 by 50,000 steps", and linear is the simplest schedule that does.
    `selection` is how an operator is chosen on Eval (`SELECTIONS`): "greedy" is the paper's
    rule, for the whole run (after W2 reaches 0, choose best on W1 Q); "epsilon-greedy", the
    default, is the learner's own exploration.
    """

    w1: float = 1.0
    w2: float = 0.1
    decay_steps: int = 50_000
    selection: Selection = "epsilon-greedy"

    def __post_init__(self) -> None:
        for name in ("w1", "w2"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0:
                raise SpecError(f"MemoryGuided.{name}: got {v!r}; valid values are finite "
                                f"numbers >= 0")
        if self.w1 == 0:
            raise SpecError("MemoryGuided.w1: got 0; the new values must count (w1 > 0)")
        d = self.decay_steps
        if isinstance(d, bool) or not isinstance(d, int) or d < 1:
            raise SpecError(f"MemoryGuided.decay_steps: got {d!r}; valid values are integers >= 1")
        if self.selection not in SELECTIONS:
            raise SpecError(f"MemoryGuided.selection: got {self.selection!r}; valid values are "
                            f"{list(SELECTIONS)}")

    def w2_at(self, decisions: int) -> float:
        """W2 after `decisions` decisions: `w2 * max(0, 1 - decisions / decay_steps)`."""
        return self.w2 * max(0.0, 1.0 - decisions / self.decay_steps)


class MemoryGuidedLearner(ActivityLearner):
    """An `ActivityLearner` that selects by `W1 Q + W2 oldQ` and learns Q alone.

    It takes over `learner` (the new task's, usually fresh: its approximators keep learning) and
    consults `old` (the old task's) without ever updating it. `values` -- what the executors
    select by -- is the weighted sum while W2 > 0 and `W1 Q` after; `q_values` and the backup in
    `update` see Q only, so the old values never leak into what is learned.
    """

    def __init__(self, learner: ActivityLearner, old: ActivityLearner,
                 guide: MemoryGuided = MemoryGuided()) -> None:
        _check_match(learner, old)
        self.__dict__.update(vars(learner))  # the same approximators: the new Q goes on learning
        self.old = old
        self.guide = guide
        self.decisions = 0

    def values(self, x: np.ndarray) -> list[float]:  # type: ignore[override]
        w1, w2 = self.guide.w1, self.guide.w2_at(self.decisions)
        self.decisions += 1
        q = self.q_values(x)
        if w2 == 0.0:
            return [w1 * v for v in q] if w1 != 1.0 else q
        return [w1 * v + w2 * o for v, o in zip(q, self.old.q_values(x))]

    def select(self, q: list[float], rng: np.random.Generator, trial: int) -> int:
        """The operator for Eval values `q` (from `values`): the best ("greedy", ties broken
        uniformly) or by the learner's exploration strategy ("epsilon-greedy")."""
        if self.guide.selection == "greedy":
            return greedy(q, rng)
        return self._select(q, rng, trial)


def _n_features(learner: ActivityLearner) -> int | None:
    return getattr(learner.approximators[0], "n_features_in_", None) if learner.approximators \
        else None


def _check_match(new: ActivityLearner, old: ActivityLearner) -> None:
    if new.operator_names != old.operator_names:
        raise SpecError(f"transfer from activity {old.activity!r} to {new.activity!r}: the "
                        f"operators must match, got {old.operator_names} and {new.operator_names}")
    if _n_features(new) != _n_features(old):
        raise SpecError(f"transfer from activity {old.activity!r} to {new.activity!r}: the "
                        f"features must match, got {_n_features(old)} and {_n_features(new)}")


def transfer_learner(new: ActivityLearner, old: ActivityLearner, method: Transfer,
                     guide: MemoryGuided = MemoryGuided()) -> ActivityLearner:
    """The learner to use on the new task: `new` itself ("scratch"), `new` with a copy of
    `old`'s approximators as its Q, which goes on learning ("direct"; the approximators keep
    the step size they were built with), or `new` guided by a frozen copy of `old`
    ("memory-guided").

    `old` is copied either way, so the old task's learner stays as it was.
    """
    if method not in TRANSFERS:
        raise SpecError(f"transfer method {method!r}; valid methods are {list(TRANSFERS)}")
    _check_match(new, old)
    if method == "scratch":
        return new
    if method == "direct":
        learner = copy.copy(new)  # the new task's spec, exploration and discount
        learner.approximators = copy.deepcopy(old.approximators)  # its Q: the old values
        learner._predictors = [a.predict_one for a in learner.approximators]
        return learner
    return MemoryGuidedLearner(new, copy.deepcopy(old), guide)


def transfer_executor(new: "Executor", old: "Executor", method: Transfer,
                      guide: MemoryGuided = MemoryGuided()) -> list[str]:
    """Apply `transfer_learner` to every activity of `new` that `old` has under the same name
    with the same mapped features and operators; returns their names (the others learn from
    scratch)."""
    done = []
    for name, node in new.nodes.items():
        theirs = old.nodes.get(name)
        if (theirs is not None and theirs.mapped.feature_names == node.mapped.feature_names
                and theirs.learner.operator_names == node.learner.operator_names):
            node.learner = transfer_learner(node.learner, theirs.learner, method, guide)
            done.append(name)
    return done
