"""Learned shaping functions over agent-space (Konidaris & Barto 2006, "Autonomous shaping").

An agent that solves a sequence of related tasks works in two spaces: a problem-space that is
Markov for the task at hand (a rod's lattice pose; a new table every task) and an agent-space of
sensations that keep their meaning from task to task (the five beacon signals at the rod's
tip). After each training task the agent fits a predictor `L: agent-space -> value` to the
(sensation, value) pairs of the states it visited; in a new task, `L`, frozen, gives the first
estimate of the value of every newly met state, which reinforcement learning then refines. As
Wiewiora (2003) showed, that is equivalent to a potential-based shaping reward with potential
`L`, which is why it cannot change what an otherwise convergent learner converges to.

`LearnedShaping` is the paper's `L`: a linear estimator over the sensations and a constant
(`form="linear"`, 6 parameters for 5 signals) or over those and their squares
(`form="quadratic"`, 11), all weights starting at 0, trained by per-sample gradient descent
(LMS) with step size 0.001. The paper does not say in what order or how many passes; here it
is one pass per training task over the visited states in an order drawn from the generator
passed in (`epochs` for more), continuing from the previous task's weights, so `L` is refined
over the agent's lifetime. States where the task's goal holds are left out: an episode ends on
arrival, so their table entries are never backed up and hold no learned value.

Any world can use it that declares an agent-space: `agent_space(state) -> 1-D array` (the
sensation at a state) and, optionally, `agent_space_ahead(state) -> (n_effectors, k)` (what
the agent senses in each action direction; without it, the sensation at `model(state, e)` for
each effector e). The initial Q of a new state `s` is `Q(s, a) = L(sensation ahead in
direction a)`: the value of where the action leads, read by the sensors before going there.
"""

from __future__ import annotations

import math
from typing import Literal, Protocol, Sequence, runtime_checkable

import numpy as np

from hierarl.errors import DivergenceError, SpecError
from hierarl.worlds.base import State, World

__all__ = ["AgentSpaceWorld", "LearnedShaping", "ShapingInitializer", "SHAPING_FORMS",
           "sense_ahead"]

SHAPING_FORMS = ("linear", "quadratic")


@runtime_checkable
class AgentSpaceWorld(Protocol):
    """A world that declares an agent-space: names of its sensations and the reading at a state."""

    agent_space_names: Sequence[str]

    def agent_space(self, state: Sequence[float]) -> np.ndarray: ...


def _check_world(world: object) -> None:
    if not isinstance(world, AgentSpaceWorld):
        raise SpecError(f"{getattr(world, 'name', world)!r} declares no agent-space; a learned "
                        f"shaping function needs agent_space_names and agent_space(state)")


def sense_ahead(world: World, state: State) -> np.ndarray:
    """The agent-space reading in each action direction at `state`: (n_effectors, k)."""
    ahead = getattr(world, "agent_space_ahead", None)
    if ahead is not None:
        return np.asarray(ahead(state), dtype=np.float64)
    return np.array([world.agent_space(world.model(state, e.index)) for e in world.effectors],
                    dtype=np.float64)


def _features(sensations: np.ndarray, form: str) -> np.ndarray:
    one = np.ones(sensations.shape[:-1] + (1,))
    parts = [one, sensations] if form == "linear" else [one, sensations, sensations ** 2]
    return np.concatenate(parts, axis=-1)


class ShapingInitializer:
    """A frozen copy of `L` as a `SarsaLambda.initializer`: Q(s, a) = L(sensation ahead, a)."""

    def __init__(self, weights: np.ndarray, form: str):
        self.weights, self.form = weights.copy(), form
        self.weights.setflags(write=False)

    def __call__(self, world: World, state: State) -> np.ndarray:
        return _features(sense_ahead(world, state), self.form) @ self.weights

    def __repr__(self) -> str:
        return f"ShapingInitializer(weights={self.weights.tolist()!r}, form={self.form!r})"


class LearnedShaping:
    """The learned shaping function `L`, trained after each task, used frozen in the next.

    Parameters
    ----------
    n_inputs : int >= 1
        Size of the agent-space (5 beacon signals for the rod).
    form : "linear" | "quadratic"
        Features [1, c] (n_inputs + 1 weights) or [1, c, c^2] (2 n_inputs + 1).
    step_size : float > 0
        Gradient-descent step per sample (0.001 in the paper).
    epochs : int >= 1
        Passes over a task's visited states per `fit` (1: see the module docstring).
    """

    def __init__(self, n_inputs: int, form: Literal["linear", "quadratic"] = "linear", *,
                 step_size: float = 0.001, epochs: int = 1):
        if isinstance(n_inputs, bool) or not isinstance(n_inputs, int) or n_inputs < 1:
            raise SpecError(f"LearnedShaping.n_inputs: got {n_inputs!r}; valid values are an "
                            f"integer >= 1")
        if form not in SHAPING_FORMS:
            raise SpecError(f"LearnedShaping.form: got {form!r}; valid values are {SHAPING_FORMS}")
        if not (isinstance(step_size, (int, float)) and math.isfinite(step_size) and step_size > 0):
            raise SpecError(f"LearnedShaping.step_size: got {step_size!r}; valid values are a "
                            f"finite number > 0")
        if isinstance(epochs, bool) or not isinstance(epochs, int) or epochs < 1:
            raise SpecError(f"LearnedShaping.epochs: got {epochs!r}; valid values are an "
                            f"integer >= 1")
        self.n_inputs, self.form, self.step_size, self.epochs = n_inputs, form, float(step_size), epochs
        self.weights = np.zeros(n_inputs + 1 if form == "linear" else 2 * n_inputs + 1)
        self.tasks_fitted = 0

    def __repr__(self) -> str:
        return (f"LearnedShaping(n_inputs={self.n_inputs}, form={self.form!r}, "
                f"step_size={self.step_size}, epochs={self.epochs})")

    def predict(self, sensations: np.ndarray) -> np.ndarray:
        """L at each row of `sensations` (shape (..., n_inputs))."""
        return _features(np.asarray(sensations, dtype=np.float64), self.form) @ self.weights

    def fit(self, sensations: np.ndarray, values: np.ndarray, rng: np.random.Generator) -> None:
        """LMS passes over (sensation, value) pairs in an order drawn from `rng`."""
        c = np.asarray(sensations, dtype=np.float64)
        v = np.asarray(values, dtype=np.float64)
        if c.ndim != 2 or c.shape[1] != self.n_inputs or v.shape != (c.shape[0],):
            raise SpecError(f"LearnedShaping.fit: sensations must be (n, {self.n_inputs}) and "
                            f"values (n,), got {c.shape} and {v.shape}")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(v))):
            raise SpecError("LearnedShaping.fit: sensations and values must be finite")
        phi = _features(c, self.form)
        w, eta = self.weights.copy(), self.step_size
        for _ in range(self.epochs):
            for i in rng.permutation(len(v)).tolist():
                x = phi[i]
                w += eta * (v[i] - x @ w) * x
        if not np.all(np.isfinite(w)):
            raise DivergenceError(repr(self), "fit", self.tasks_fitted,
                                  float(w[~np.isfinite(w)][0]))
        self.weights = w
        self.tasks_fitted += 1

    def fit_task(self, world: World, visited: Sequence[State], values: np.ndarray,
                 rng: np.random.Generator, goal: dict | None = None) -> int:
        """Fit to a finished task: its visited states and their values (e.g.
        `SarsaLambdaTrials.visited()`), leaving out the goal's states; returns the pairs used."""
        _check_world(world)
        goal = dict(goal if goal is not None else getattr(world, "default_goal", {}))
        keep = [i for i, s in enumerate(visited) if not (goal and world.goal_holds(s, goal))]
        if not keep:
            raise SpecError(f"LearnedShaping.fit_task: no visited non-goal state in {world!r}")
        c = np.array([world.agent_space(visited[i]) for i in keep], dtype=np.float64)
        self.fit(c, np.asarray(values, dtype=np.float64)[keep], rng)
        return len(keep)

    def initializer(self) -> ShapingInitializer:
        """The current weights, frozen, as a new-state Q initializer."""
        return ShapingInitializer(self.weights, self.form)
