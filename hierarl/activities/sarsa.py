"""`SarsaLambda`: tabular Sarsa(lambda) with eligibility traces over the primitive effectors.

The learner of Konidaris & Barto (2006), "Autonomous shaping": Sarsa(lambda) with lambda 0.9,
alpha 0.1, gamma 0.99 and epsilon 0.01 in problem-space (Sutton & Barto 1998, section 7.5). It
is `FlatQ` with two changes, and shares FlatQ's table, indexing, validation and step-cost
reward: the backup is on-policy (toward Q(s', a') for the action actually taken next, not
max Q(s', .)), and every recently visited pair shares in each error through its trace.

    run = TrialRun(RodPositioning(), SarsaLambda(goal_reward=1000.0), trials=100, seed=0)

Traces are *replacing* (Singh & Sutton 1996): a revisited pair's trace is reset to 1, not
incremented, so a rod going back and forth between two poses does not pile up credit; the
paper does not say which kind it used. A trace decays by gamma * lambda (0.891) per step and is
dropped once below `trace_cutoff` (default 1e-3, after 61 steps), so one update touches at most
that many pairs: the traced pairs live in a ring buffer of that length, updated with one numpy
gather and scatter per step.

Two fields exist for the shaping experiments. `goal_reward` is the reward of the step that
reaches the goal (the paper: +1000; it replaces that step's -1). `initializer`, if given, is
called as `initializer(world, state)` the first time the learner meets a state and returns
that state's Q row (one value per effector): a learned shaping function's estimate for a newly
discovered state (`hierarl.shaping.LearnedShaping.initializer`). Unmet states keep
`initial_value`; met states are never re-initialised, so the shaping only generalises forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from hierarl.agent import TrialOutcome
from hierarl.activities.exploration import EpsilonGreedy, Exploration
from hierarl.activities.flat import FlatQ, FlatQAgent
from hierarl.errors import DivergenceError, SpecError
from hierarl.worlds.base import State, World

__all__ = ["SarsaLambda", "SarsaLambdaAgent", "QInitializer"]

QInitializer = Callable[[World, State], Sequence[float]]
"""`initializer(world, state) -> Q row`: the values of a state the learner has just met."""


@dataclass(frozen=True)
class SarsaLambda(FlatQ):
    """Builds `SarsaLambdaAgent` for a run: `TrialRun(world, SarsaLambda(), trials, seed)`.

    Fields (beyond `FlatQ`'s alpha 0.1, gamma 0.99, initial_value 0, reward "step-cost")
    ------
    exploration : Exploration
        Default `EpsilonGreedy(0.01)`, the paper's epsilon, constant.
    lam : float in [0, 1]
        Trace decay lambda (0.9 in the paper); 0 is one-step Sarsa.
    trace_cutoff : float in (0, 1)
        A trace below this is dropped (see the module docstring).
    goal_reward : float
        Reward of the step that reaches the goal, in place of the step cost.
    initializer : QInitializer or None
        Q row of a newly met state; None: every entry starts at `initial_value`.
    """

    exploration: Exploration = field(default_factory=lambda: EpsilonGreedy(0.01))
    lam: float = 0.9
    trace_cutoff: float = 1e-3
    goal_reward: float | None = None
    initializer: QInitializer | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.reward != "step-cost":
            raise SpecError(f"SarsaLambda.reward: got {self.reward!r}; valid values are "
                            f"'step-cost' (with goal_reward for the goal step)")
        if not (isinstance(self.lam, (int, float)) and not isinstance(self.lam, bool)
                and 0.0 <= self.lam <= 1.0):
            raise SpecError(f"SarsaLambda.lam: got {self.lam!r}; valid values are a number "
                            f"in [0, 1]")
        if not (isinstance(self.trace_cutoff, float) and 0.0 < self.trace_cutoff < 1.0):
            raise SpecError(f"SarsaLambda.trace_cutoff: got {self.trace_cutoff!r}; valid "
                            f"values are a float in (0, 1)")
        if self.goal_reward is not None and not (
                isinstance(self.goal_reward, (int, float)) and math.isfinite(self.goal_reward)):
            raise SpecError(f"SarsaLambda.goal_reward: got {self.goal_reward!r}; valid values "
                            f"are a finite number or None (the step cost)")
        if self.initializer is not None and not callable(self.initializer):
            raise SpecError(f"SarsaLambda.initializer: got {self.initializer!r}; valid values "
                            f"are None or a callable (world, state) -> Q row")

    @property
    def name(self) -> str:
        """`sarsa`, followed by the fields that differ from their defaults, for run configs."""
        return "sarsa" + FlatQ.name.fget(self)[len("flat"):]

    @property
    def trace_length(self) -> int:
        """Steps a trace lives: the smallest k with (gamma lambda)^k < trace_cutoff."""
        decay = self.gamma * self.lam
        if decay <= 0.0:
            return 1
        if decay >= 1.0:
            raise SpecError(f"SarsaLambda: gamma * lam = {decay} must be < 1 for traces to end; "
                            f"lower gamma or lam")
        return max(1, math.floor(math.log(self.trace_cutoff) / math.log(decay)) + 1)

    def __call__(self, world: World, rng: np.random.Generator,
                 max_steps: int) -> "SarsaLambdaAgent":
        return SarsaLambdaAgent(world, self, rng, max_steps)


class SarsaLambdaAgent(FlatQAgent):
    """The trial agent of `SarsaLambda`: FlatQ's table, backed up by Sarsa(lambda).

    Traces are cleared at the start of every trial (an episode), the table is kept.
    """

    spec: SarsaLambda

    def __init__(self, world: World, spec: SarsaLambda, rng: np.random.Generator,
                 max_steps: int):
        self.trace_length = spec.trace_length  # raises before the table is allocated
        super().__init__(world, spec, rng, max_steps)
        n = self.trace_length
        # weights[h, j]: the trace of ring slot j when the newest pair is in slot h
        age = (np.arange(n)[:, None] - np.arange(n)[None, :]) % n
        self._weights = (spec.gamma * spec.lam) ** age.astype(np.float64)

    def _meet(self, s: int, state: State) -> None:
        """First visit of row `s`: mark it, and take its values from the initializer."""
        self.seen[s] = 1
        init = self.spec.initializer
        if init is not None:
            row = np.asarray(init(self.world, state), dtype=np.float64)
            if row.shape != (self.q.shape[1],) or not np.all(np.isfinite(row)):
                raise SpecError(f"{self.spec.name}: initializer returned {row!r} for state "
                                f"{self.world.space.as_dict(state)}; it must give "
                                f"{self.q.shape[1]} finite values, one per effector")
            self.q[s] = row

    def visited(self) -> tuple[list[State], np.ndarray]:
        """Every state met so far (in table order) and its greedy value max_a Q(s, a)."""
        rows = np.flatnonzero(np.frombuffer(bytes(self.seen), dtype=np.uint8))
        lows = [int(v.low) for v in self.world.space]
        states = []
        for r in rows.tolist():
            rest, s = r, []
            for stride, low in zip(self._strides, lows):
                digit, rest = divmod(rest, stride)
                s.append(digit + low)
            states.append(tuple(s))
        return states, self.q[rows].max(axis=1).astype(np.float64)

    def run_trial(self, start: State, trial: int) -> TrialOutcome:
        """One episode from `start`, backing up every traced pair after every step."""
        world, goal, table, seen = self.world, self.goal, self.q, self.seen
        step, holds, rng = world.step, world.goal_holds, self.rng
        select, strides, offset = self.spec.exploration.select, self._strides, self._offset
        alpha, gamma = self.spec.alpha, self.spec.gamma
        cost = -1.0
        bonus = cost if self.spec.goal_reward is None else float(self.spec.goal_reward)
        n_actions = table.shape[1]
        flat = table.reshape(-1)
        n_trace, weights = self.trace_length, self._weights
        sink = flat.size  # ring slots that hold no pair point here (an extra cell, never read)
        work = np.zeros(sink + 1, dtype=flat.dtype)
        work_view = work[:sink]
        work_view[:] = flat
        ring = np.full(n_trace, sink, dtype=np.int64)
        slot_of: dict[int, int] = {}
        head = -1

        state = world.set_state(start)
        s = int(sum(x * st for x, st in zip(state, strides))) + offset
        if not seen[s]:
            self._meet(s, state)
            work_view[s * n_actions:(s + 1) * n_actions] = table[s]
        steps = 0
        done = holds(state, goal)
        a = select(work_view[s * n_actions:(s + 1) * n_actions].tolist(), rng, trial) if not done else 0
        while not done and steps < self.max_steps:
            after = step(a)
            steps += 1
            done = holds(after, goal)
            s_next = int(sum(x * st for x, st in zip(after, strides))) + offset
            if not seen[s_next]:
                self._meet(s_next, after)
                work_view[s_next * n_actions:(s_next + 1) * n_actions] = table[s_next]
            key = s * n_actions + a
            q_sa = work[key]
            if done:
                delta = bonus - q_sa
                a_next = 0
            else:
                q_next = work_view[s_next * n_actions:(s_next + 1) * n_actions].tolist()
                a_next = select(q_next, rng, trial)
                delta = cost + gamma * q_next[a_next] - q_sa
            # replacing trace: the pair moves to the newest slot, its old slot is emptied
            old = slot_of.pop(key, None)
            if old is not None:
                ring[old] = sink
            head = (head + 1) % n_trace
            evicted = int(ring[head])
            if evicted != sink:
                del slot_of[evicted]
            ring[head] = key
            slot_of[key] = head
            if not math.isfinite(delta):  # only from a non-finite value already in the table
                raise DivergenceError(f"{self.spec.name} at state {world.space.as_dict(state)}",
                                      world.effectors[a].name, trial, delta)
            work[ring] += (alpha * delta) * weights[head]
            state, s, a = after, s_next, a_next
        flat[:] = work_view
        return TrialOutcome(steps, steps, done, info={"states_seen": seen.count(1)})
