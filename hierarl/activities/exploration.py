"""Exploration strategies: how an activity picks an operator from its Q values.

Every strategy draws only from the `numpy.random.Generator` it is handed, and may depend on the
trial number (for schedules), never on wall-clock or global state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hierarl.errors import SpecError

__all__ = ["Exploration", "EpsilonGreedy", "Softmax", "greedy"]


def greedy(q: list[float], rng: np.random.Generator) -> int:
    """Index of the largest value; ties broken uniformly (all-zero Q at the start is a tie) --
    "choose best", with no exploration of its own; `rng` is drawn from only on a tie."""
    best = max(q)
    if q.count(best) == 1:
        return q.index(best)
    ties = [i for i, v in enumerate(q) if v == best]
    return ties[int(rng.integers(len(ties)))]


class Exploration:
    """Base class: `select(q, rng, trial)` returns the index of the operator to apply."""

    def select(self, q: list[float], rng: np.random.Generator, trial: int) -> int:  # pragma: no cover
        raise NotImplementedError


@dataclass(frozen=True)
class EpsilonGreedy(Exploration):
    """Greedy with probability 1 - epsilon, otherwise a *different* operator uniformly.

    This is the paper's rule ("the action with highest value 98% of the time, and a different
    action selected at random the remaining 2%"). With `final_epsilon` and `decay_trials`,
    epsilon falls linearly from `epsilon` at trial 0 to `final_epsilon` at `decay_trials`.
    """

    epsilon: float = 0.02
    final_epsilon: float | None = None
    decay_trials: int | None = None

    def __post_init__(self) -> None:
        for name in ("epsilon", "final_epsilon"):
            v = getattr(self, name)
            if v is not None and not (0.0 <= v <= 1.0):
                raise SpecError(f"EpsilonGreedy.{name} must be in [0, 1], got {v}")
        if (self.final_epsilon is None) != (self.decay_trials is None):
            raise SpecError("EpsilonGreedy: give both final_epsilon and decay_trials, or neither")
        if self.decay_trials is not None and self.decay_trials < 1:
            raise SpecError(f"EpsilonGreedy.decay_trials must be >= 1, got {self.decay_trials}")

    def epsilon_at(self, trial: int) -> float:
        if self.decay_trials is None:
            return self.epsilon
        frac = min(trial / self.decay_trials, 1.0)
        return self.epsilon + frac * (self.final_epsilon - self.epsilon)

    def select(self, q: list[float], rng: np.random.Generator, trial: int) -> int:
        best = max(q)
        choice = q.index(best) if q.count(best) == 1 else greedy(q, rng)
        eps = self.epsilon if self.decay_trials is None else self.epsilon_at(trial)
        if len(q) > 1 and rng.random() < eps:
            other = int(rng.integers(len(q) - 1))
            return other + (other >= choice)
        return choice


@dataclass(frozen=True)
class Softmax(Exploration):
    """Boltzmann selection: P(i) proportional to exp(q_i / temperature).

    The paper tried "several versions of softmax" and found them worse than 2% exploration;
    this one is here so that finding can be measured.
    """

    temperature: float = 0.1

    def __post_init__(self) -> None:
        if not (self.temperature > 0 and math.isfinite(self.temperature)):
            raise SpecError(f"Softmax.temperature must be positive, got {self.temperature}")

    def select(self, q: list[float], rng: np.random.Generator, trial: int) -> int:
        z = np.asarray(q) / self.temperature
        p = np.exp(z - z.max())
        p /= p.sum()
        return int(rng.choice(len(q), p=p))
