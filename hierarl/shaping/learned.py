"""Learned shaping functions over agent-space (Konidaris & Barto 2006, "Autonomous shaping").

An agent that solves a sequence of related tasks works in two spaces: a problem-space that is
Markov for the task at hand (a rod's lattice pose; a new table every task) and an agent-space of
sensations that keep their meaning from task to task (the five beacon signals at the rod's
tip). After each training task the agent fits a predictor `L: agent-space -> value` to
(sensation, value) pairs of that task's states; in a new task, `L`, frozen, gives the first
estimate of the value of every newly met state, which reinforcement learning then refines. As
Wiewiora (2003) showed, that is equivalent to a potential-based shaping reward with potential
`L`, which is why it cannot change what an otherwise convergent learner converges to.

`LearnedShaping` is the paper's `L`: linear in the sensations and a constant
(`form="linear"`, 6 parameters for 5 signals) or in those and their squares
(`form="quadratic"`, 11). Two ways to fit it:

* `fit="gradient"` -- the paper's words: weights from 0, per-sample gradient descent (LMS) with
  step 0.001, `epochs` passes per task in an order drawn from the generator passed in,
  continuing from the previous task's weights. `LearnedShaping.konidaris_barto_2006()` is that
  reading with one pass, kept by name. Its outcome is set by the step and the number of passes,
  not by the data: the features are nearly collinear (in a 10 x 10 task every beacon signal
  lies within about 5 % of 1, so [1, c] points almost one way) and gradient descent from 0
  learns the mean along that direction long before the differences between states. It is an
  early-stopped, implicitly regularised estimate whose strength nobody chose.
* `fit="least-squares"` (default) -- the estimate gradient descent would converge to, in
  closed form: ridge regression on standardised features (each centred and scaled by its
  spread over the pairs; a penalty, because within one task the columns are exactly collinear,
  see below), the penalty chosen by leave-one-out cross-validation over a fixed grid
  (`sklearn.linear_model.RidgeCV`),
  refitted after each task on every pair seen so far (the lifetime's data, as the gradient
  reading continues its weights).
  With `bounded=True` (default) predictions are clipped to the range of the values fitted. The
  reason is extrapolation: the training tasks are 10 x 10 and the test task 40 x 40, so a
  signal that varied over [0.95, 1] in training ranges over [0.3, 1] in the test. A slope that
  fits the training values (value rising by ~300 over 2 % of signal along a learned path, a
  slope of 10^4) predicts values of -5,000 across most of the test task: below
  -1 / (1 - gamma) = -100, the value of stepping forever, so Sarsa's backup *raises* the
  values of the states it has visited and every visited loop looks better than every unmet
  state -- a trap, not a heuristic. Within the range it has seen L keeps its data's slope;
  outside it, L says no more than the least (or greatest) value it has seen.

Which values to regress (`fit_task`'s `visited`, `values`): the paper says "the value of each
visited state", assuming values learned well. After 100 episodes of a 10 x 10 task with
optimistic initial values most visited states were met once while exploring, never on a path
to the goal: their max-Q is an untried action's initial 0 (measured: the median visited
state's value is 0, and along the learned path max-Q is uncorrelated with the optimal value).
Regressing those learns "near the target, 1000; elsewhere, 0". `greedy_values` gives instead,
for each visited state from which the learned greedy policy reaches the goal, that policy's
return (exact: the world is deterministic); the shaping-transfer procedure
(`hierarl.experiments.procedures.shaping_transfer`) fits those for `least-squares` and every
visited state's max-Q for the paper's reading. States where the task's goal holds are left out
either way: an episode ends on arrival, so their table entries are never backed up.

What one training task can teach, whatever the fit: in a 10 x 10 task no beacon is out of
range, so every signal is `1 - |tip - b|^2 / 60^2`, and any weighted sum of the five is
`a + g . tip - h |tip|^2` -- a bowl centred at the weights' centroid of the beacons. The six
features [1, c] span only {1, x, y, |tip|^2}: their matrix over a task's poses has rank 4
(tested), so two directions of the weights are not determined by the task at all. Every
least-squares solution fits the training task equally well with its bowl on the target; in
the test task, where the distractors lie elsewhere, the same weights centre the bowl on a
phantom. Only a second task, moving the distractors relative to the target, identifies the
homing beacon (the pooled matrix has rank 6); gradient descent from 0 does not resolve this
either, it picks the smallest weights, which spread over all beacons. Measured consequences are
in `experiments/README.md`.

Any world can use it that declares an agent-space: `agent_space(state) -> 1-D array` (the
sensation at a state) and, optionally, `agent_space_ahead(state) -> (n_effectors, k)` (what
the agent senses in each action direction; without it, the sensation at `model(state, e)` for
each effector e). The initial Q of a new state `s` is `Q(s, a) = L(sensation ahead in
direction a)`: the value of where the action leads, read by the sensors before going there.
"""

from __future__ import annotations

import math
from typing import Callable, Literal, Protocol, Sequence, runtime_checkable

import numpy as np
from sklearn.linear_model import RidgeCV

from hierarl.errors import DivergenceError, SpecError
from hierarl.worlds.base import State, World

__all__ = ["AgentSpaceWorld", "LearnedShaping", "ShapingInitializer", "SHAPING_FITS",
           "SHAPING_FORMS", "greedy_values", "sense_ahead"]

SHAPING_FORMS = ("linear", "quadratic")
SHAPING_FITS = ("least-squares", "gradient")

_RIDGE_GRID = np.logspace(-6, 2, 17)
"""Per-sample ridge penalties (on standardised features) that leave-one-out chooses from."""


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
    ahead = world.agent_space_ahead(state)
    if ahead is not None:
        return np.asarray(ahead, dtype=np.float64)
    return np.array([world.agent_space(world.model(state, e.index)) for e in world.effectors],
                    dtype=np.float64)


def greedy_values(world: World, q_row: Callable[[State], np.ndarray], states: Sequence[State],
                  *, gamma: float, step_reward: float, goal_reward: float,
                  goal: dict | None = None) -> tuple[list[State], np.ndarray]:
    """The return of the greedy policy of `q_row` from each of `states` in a deterministic
    world, for the states from which it reaches the goal (the others are dropped: from those the
    policy loops, so no return of a path to the goal exists); goal states themselves are left out (terminal, never backed up). The
    step onto the goal earns `goal_reward` in place of `step_reward`; successors come from
    `world.model`, so the world's current state is untouched.

    Each state's greedy successor is followed until the goal, a state already valued, or a
    state already on the current chain (a loop); values are then assigned back along the chain,
    so every state is stepped through once.
    """
    goal = dict(goal if goal is not None else world.default_goal)
    value: dict[State, float | None] = {}
    for s0 in states:
        chain, on_chain, state = [], set(), tuple(s0)
        while not (world.goal_holds(state, goal) or state in value or state in on_chain):
            chain.append(state)
            on_chain.add(state)
            state = world.model(state, int(np.argmax(q_row(state))))
        reached = world.goal_holds(state, goal)
        v = None if reached else value.get(state)  # a loop: not valued yet, so None
        for i, c in enumerate(reversed(chain)):
            if reached and i == 0:
                v = float(goal_reward)
            elif v is not None:
                v = step_reward + gamma * v
            value[c] = v
    kept = [s for s in dict.fromkeys(tuple(s) for s in states) if value.get(s) is not None]
    return kept, np.array([value[s] for s in kept], dtype=np.float64)


def _features(sensations: np.ndarray, form: str) -> np.ndarray:
    one = np.ones(sensations.shape[:-1] + (1,))
    parts = [one, sensations] if form == "linear" else [one, sensations, sensations ** 2]
    return np.concatenate(parts, axis=-1)


class ShapingInitializer:
    """A frozen copy of `L` as a `SarsaLambda.initializer`: Q(s, a) = L(sensation ahead, a),
    clipped to `value_range` when one is given."""

    def __init__(self, weights: np.ndarray, form: str,
                 value_range: tuple[float, float] | None = None):
        self.weights, self.form, self.value_range = weights.copy(), form, value_range
        self.weights.setflags(write=False)

    def __call__(self, world: World, state: State) -> np.ndarray:
        row = _features(sense_ahead(world, state), self.form) @ self.weights
        return row if self.value_range is None else np.clip(row, *self.value_range)

    def __repr__(self) -> str:
        return (f"ShapingInitializer(weights={self.weights.tolist()!r}, form={self.form!r}, "
                f"value_range={self.value_range!r})")


class LearnedShaping:
    """The learned shaping function `L`, trained after each task, used frozen in the next.

    Parameters
    ----------
    n_inputs : int >= 1
        Size of the agent-space (5 beacon signals for the rod).
    form : "linear" | "quadratic"
        Features [1, c] (n_inputs + 1 weights) or [1, c, c^2] (2 n_inputs + 1).
    fit : "least-squares" | "gradient"
        Ridge regression on every pair so far, or LMS continuing the weights (module docstring).
    step_size : float > 0
        Gradient-descent step per sample (0.001 in the paper); `fit="gradient"` only.
    epochs : int >= 1
        Passes over a task's pairs per `fit`; `fit="gradient"` only.
    bounded : bool
        Clip predictions to the range of the values fitted so far (module docstring).
    """

    def __init__(self, n_inputs: int, form: Literal["linear", "quadratic"] = "linear", *,
                 fit: Literal["least-squares", "gradient"] = "least-squares",
                 step_size: float = 0.001, epochs: int = 1, bounded: bool = True):
        if isinstance(n_inputs, bool) or not isinstance(n_inputs, int) or n_inputs < 1:
            raise SpecError(f"LearnedShaping.n_inputs: got {n_inputs!r}; valid values are an "
                            f"integer >= 1")
        if form not in SHAPING_FORMS:
            raise SpecError(f"LearnedShaping.form: got {form!r}; valid values are {SHAPING_FORMS}")
        if fit not in SHAPING_FITS:
            raise SpecError(f"LearnedShaping.fit: got {fit!r}; valid values are {SHAPING_FITS}")
        if not (isinstance(step_size, (int, float)) and math.isfinite(step_size) and step_size > 0):
            raise SpecError(f"LearnedShaping.step_size: got {step_size!r}; valid values are a "
                            f"finite number > 0")
        if isinstance(epochs, bool) or not isinstance(epochs, int) or epochs < 1:
            raise SpecError(f"LearnedShaping.epochs: got {epochs!r}; valid values are an "
                            f"integer >= 1")
        if not isinstance(bounded, bool):
            raise SpecError(f"LearnedShaping.bounded: got {bounded!r}; valid values are True "
                            f"or False")
        self.n_inputs, self.form, self.fit_method = n_inputs, form, fit
        self.step_size, self.epochs, self.bounded = float(step_size), epochs, bounded
        self.weights = np.zeros(n_inputs + 1 if form == "linear" else 2 * n_inputs + 1)
        self.value_range: tuple[float, float] | None = None
        self.penalty: float | None = None
        self.tasks_fitted = 0
        self._pairs: list[tuple[np.ndarray, np.ndarray]] = []

    @classmethod
    def konidaris_barto_2006(cls, n_inputs: int = 5,
                             form: Literal["linear", "quadratic"] = "linear") -> "LearnedShaping":
        """The paper's reading: weights from 0, one pass of LMS (step 0.001) per task, unbounded."""
        return cls(n_inputs, form, fit="gradient", step_size=0.001, epochs=1, bounded=False)

    def __repr__(self) -> str:
        return (f"LearnedShaping(n_inputs={self.n_inputs}, form={self.form!r}, "
                f"fit={self.fit_method!r}, step_size={self.step_size}, epochs={self.epochs}, "
                f"bounded={self.bounded})")

    def predict(self, sensations: np.ndarray) -> np.ndarray:
        """L at each row of `sensations` (shape (..., n_inputs)), clipped if `bounded`."""
        v = _features(np.asarray(sensations, dtype=np.float64), self.form) @ self.weights
        return v if not (self.bounded and self.value_range) else np.clip(v, *self.value_range)

    def fit(self, sensations: np.ndarray, values: np.ndarray, rng: np.random.Generator) -> None:
        """Fit to one task's (sensation, value) pairs; `rng` orders the gradient passes."""
        c = np.asarray(sensations, dtype=np.float64)
        v = np.asarray(values, dtype=np.float64)
        if c.ndim != 2 or c.shape[1] != self.n_inputs or v.shape != (c.shape[0],) or not len(v):
            raise SpecError(f"LearnedShaping.fit: sensations must be (n, {self.n_inputs}) with "
                            f"n >= 1 and values (n,), got {c.shape} and {v.shape}")
        for name, arr in (("sensations", c), ("values", v)):
            if not np.all(np.isfinite(arr)):
                raise SpecError(f"LearnedShaping.fit: {name} must be finite, got "
                                f"{arr[~np.isfinite(arr)][:3].tolist()}")
        if self.fit_method == "gradient":
            w = self._gradient(_features(c, self.form), v, rng)
        else:
            self._pairs.append((c, v))
            w = self._ridge(np.concatenate([p[0] for p in self._pairs]),
                            np.concatenate([p[1] for p in self._pairs]))
        if not np.all(np.isfinite(w)):
            raise DivergenceError(repr(self), "fit", self.tasks_fitted,
                                  float(w[~np.isfinite(w)][0]))
        lo, hi = float(v.min()), float(v.max())
        if self.value_range is not None:
            lo, hi = min(lo, self.value_range[0]), max(hi, self.value_range[1])
        self.weights, self.value_range = w, (lo, hi)
        self.tasks_fitted += 1

    def _gradient(self, phi: np.ndarray, v: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        w, eta = self.weights.copy(), self.step_size
        for _ in range(self.epochs):
            for i in rng.permutation(len(v)).tolist():
                x = phi[i]
                w += eta * (v[i] - x @ w) * x
        return w

    def _ridge(self, c: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Ridge on standardised features, penalty by leave-one-out; back to raw weights."""
        x = _features(c, self.form)[:, 1:]
        mean, scale = x.mean(axis=0), x.std(axis=0)
        scale[scale < 1e-12] = 1.0  # a constant column: centred to 0, its weight stays 0
        if len(v) < 2:
            self.penalty = None
            return np.concatenate([[v.mean()], np.zeros(x.shape[1])])
        model = RidgeCV(alphas=_RIDGE_GRID * len(v)).fit((x - mean) / scale, v)
        self.penalty = float(model.alpha_) / len(v)
        slopes = model.coef_ / scale
        return np.concatenate([[model.intercept_ - slopes @ mean], slopes])

    def fit_task(self, world: World, visited: Sequence[State], values: np.ndarray,
                 rng: np.random.Generator, goal: dict | None = None) -> int:
        """Fit to a finished task: states and their values (every visited state from
        `SarsaLambdaAgent.visited()`, or `greedy_values`'), leaving out the goal's states;
        returns the pairs used."""
        _check_world(world)
        goal = dict(goal if goal is not None else world.default_goal or {})
        keep = [i for i, s in enumerate(visited) if not (goal and world.goal_holds(s, goal))]
        if not keep:
            raise SpecError(f"LearnedShaping.fit_task: no visited non-goal state in {world!r}")
        c = np.array([world.agent_space(visited[i]) for i in keep], dtype=np.float64)
        self.fit(c, np.asarray(values, dtype=np.float64)[keep], rng)
        return len(keep)

    def initializer(self) -> ShapingInitializer:
        """The current weights (and range, if bounded), frozen, as a new-state Q initializer."""
        return ShapingInitializer(self.weights, self.form,
                                  self.value_range if self.bounded else None)
