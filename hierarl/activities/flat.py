"""`FlatQ`: tabular one-step Q-learning over the primitive effectors, with no hierarchy.

The baseline that separates what the hierarchy buys from what learning costs: Watkins'
Q-learning (Sutton & Barto 2018, section 6.5) on the world's raw discrete state tuple, one
action per primitive effector, toward the world's default goal. It sees the same world, the
same start states and the same step cap as a hierarchy in a `TrialRun`, and nothing else: no
mapped state, no sub-goals, no function approximation.

    run = TrialRun(GripperBlock(), FlatQ(), trials=2000, seed=0)

The table is dense, one float32 row per state of the world's `StateSpace` (every variable must
be discrete), indexed through the variables' bounds: on the gripper's 11 x 3 x 21 x 26 x 21 =
378,378 states x 6 effectors that is 9 MB (only 6,026 of the states are reachable, but a row
lookup measured faster than a dict keyed by the state tuple).

What to expect: from optimistic zeros the learner tries every (state, effector) pair it can
reach, and drives each value down to the truth, before its greedy path is a shortest one. That
cost is the same whatever the start distribution, because the reachable space is; it is what
the hierarchy's sub-goals avoid paying.

The trial loop runs compiled (`_flat_kernel`, numba) where it can give the Python loop's
records exactly, which is where the agent's `loop` is "auto" (the default) and: numba is
installed, the world has a compiled transition over integer states (`World.kernel`) and the
base class's goal test, the reward is "step-cost" and the exploration `EpsilonGreedy`. The
Python loop is the reference (`loop = "python"`); both draw the same stream from the run's
generator.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import MISSING, dataclass, field, fields
from operator import mul
from typing import Callable, Literal, Union

import numpy as np

from hierarl._transient import Transient
from hierarl.activities.exploration import EpsilonGreedy, Exploration
from hierarl.agent import AgentFactory, GoalAgent, TrialOutcome
from hierarl.errors import DivergenceError, SpecError
from hierarl.worlds.base import State, World

__all__ = ["FlatQ", "FlatQAgent"]

MAX_TABLE_ENTRIES = 100_000_000
"""Largest dense table (states x effectors) `FlatQ` builds: 400 MB of float32."""

STEP_REWARDS: dict[str, float] = {"step-cost": -1.0}
"""Reward per primitive step, by name. Reaching the goal ends the trial, so the goal's own value
is 0 and the return of a trial is minus its steps (discounted)."""

_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _real(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class FlatQ(AgentFactory):
    """Builds `FlatQAgent` for a run: `TrialRun(world, FlatQ(), trials, seed)`.

    Fields
    ------
    alpha : float in (0, 1]
        Step size of the update `Q(s, a) += alpha * (r + gamma * max Q(s', .) - Q(s, a))`;
        0.1 is the textbook value.
    gamma : float in [0, 1]
        Discount per step. 0.99 puts the horizon 1 / (1 - gamma) = 100 beyond the longest
        optimal path of the gripper world (71 steps), so discounting hardly reshapes the
        values, while it keeps them bounded (>= -100) where a trial is cut at the step cap
        instead of ending. In a deterministic world with a constant step cost any gamma in
        (0, 1] has the same optimal policy, the shortest path.
    exploration : Exploration
        Action selection from the state's Q row, drawing only from the run's generator; ties
        among greedy actions are broken at random, which matters here: at the start every row
        is a tie. Default: the hierarchy's default, `EpsilonGreedy(0.02, final_epsilon=0.002,
        decay_trials=1000)`, so both learners explore by the same rule (the paper's: with
        probability epsilon a *different* action than the greedy one, where the textbook draws
        from all actions; the difference is a factor (n - 1) / n on epsilon).
    initial_value : float
        Q of every (state, effector) before its first update. With the step-cost reward every
        true value is negative, so 0 is optimistic: an untried action looks better than any
        tried one, which drives systematic exploration without relying on epsilon.
    reward : "step-cost" or a reward function
        "step-cost": -1 per primitive step, 0 at the goal (the goal ends the trial, no
        bootstrap from it); the undiscounted return is minus the trial's steps, the quantity
        efficiency measures. Or a `RewardFn` such as a `hierarl.shaping` shape, called per step
        with the world's `min_steps` to the goal before and after as the distances (and the
        states, for a shape that `sees_states`): e.g. `PotentialShaping("step-cost",
        DeclaredPotential(phi), gamma=0.99)`. The oracle is called twice per step, cheap for
        a closed-form world, a search elsewhere.
    """

    alpha: float = 0.1
    gamma: float = 0.99
    exploration: Exploration = field(
        default_factory=lambda: EpsilonGreedy(0.02, final_epsilon=0.002, decay_trials=1000))
    initial_value: float = 0.0
    reward: Union[Literal["step-cost"], Callable[..., float]] = "step-cost"

    def __post_init__(self) -> None:
        def bad(name: str, valid: str) -> SpecError:
            return SpecError(f"FlatQ.{name}: got {getattr(self, name)!r}; valid values are {valid}")

        if not (_real(self.alpha) and 0.0 < self.alpha <= 1.0):
            raise bad("alpha", "a number in (0, 1]")
        if not (_real(self.gamma) and 0.0 <= self.gamma <= 1.0):
            raise bad("gamma", "a number in [0, 1]")
        if not isinstance(self.exploration, Exploration):
            raise bad("exploration", "an Exploration such as EpsilonGreedy(0.02)")
        if not (_real(self.initial_value) and abs(self.initial_value) <= _FLOAT32_MAX):
            raise bad("initial_value", f"a number in [-{_FLOAT32_MAX:.4g}, {_FLOAT32_MAX:.4g}] "
                                       f"(the table is float32)")
        if not callable(self.reward) and self.reward not in STEP_REWARDS:
            raise bad("reward", f"one of {sorted(STEP_REWARDS)} or a reward function")

    @property
    def name(self) -> str:
        """`flat`, followed by the fields that differ from their defaults, for run configs."""
        changed = []
        for f in fields(self):
            default = f.default if f.default is not MISSING else f.default_factory()
            value = getattr(self, f.name)
            if value != default:
                changed.append(f"{f.name}={value!r}")
        return f"flat({', '.join(changed)})" if changed else "flat"

    def supports(self, world: World) -> str | None:
        """None where a dense table over the world's raw states can be built toward its
        default goal, else why not."""
        if world.default_goal is None:
            return f"{world.name} has no default_goal for {type(self).__name__} to reach"
        continuous = [v.name for v in world.space if not v.discrete]
        if continuous:
            return (f"{type(self).__name__} needs a discrete state space; {world.name} has "
                    f"continuous variables {continuous}")
        n_states = math.prod(int(v.high - v.low) + 1 for v in world.space)
        if n_states * len(world.effectors) > MAX_TABLE_ENTRIES:
            return (f"{type(self).__name__} on {world.name} needs a table of {n_states:,} "
                    f"states x {len(world.effectors)} effectors, more than "
                    f"{MAX_TABLE_ENTRIES:,} entries")
        return None

    def __call__(self, world: World, rng: np.random.Generator, max_steps: int) -> "FlatQAgent":
        return FlatQAgent(world, self, rng, max_steps)


class FlatQAgent(Transient, GoalAgent):
    """The agent of `FlatQ`: one Q table over the world's states, kept across trials.

    A trial starts at `start`, takes one effector per step chosen from the current state's Q
    row, backs up Q(s, a) after every step, and ends when the world's own goal test holds for
    its `default_goal` (success) or after `max_steps` steps (failure). A capped trial is cut,
    not ended: its last update bootstrapped from the state it reached, as if it went on.

    `loop`: "auto" runs each trial compiled where it can (the module docstring says where),
    "python" always in Python; the records are the same.
    """

    loop: Literal["auto", "python"] = "auto"
    _transient = ("_compiled",)  # the compiled loop's arrays: rebuilt on the next trial

    def __init__(self, world: World, spec: FlatQ, rng: np.random.Generator, max_steps: int):
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
            raise SpecError(f"max_steps must be an integer >= 1, got {max_steps!r}")
        reason = spec.supports(world)
        if reason is not None:
            raise SpecError(reason)
        sizes = [int(v.high - v.low) + 1 for v in world.space]
        n_states, n_actions = math.prod(sizes), len(world.effectors)
        self.spec, self.rng, self.max_steps = spec, rng, max_steps
        self._set_task(world, None)
        # row of state s = sum(s_i * stride_i) + offset, with the last variable fastest
        self._strides = tuple(math.prod(sizes[i + 1:]) for i in range(len(sizes)))
        self._offset = -sum(int(v.low) * st for v, st in zip(world.space, self._strides))
        self.q = np.full((n_states, n_actions), spec.initial_value, dtype=np.float32)
        self.seen = bytearray(n_states)  # 1 for every state some trial has been in
        self._compiled: dict = {}

    def _row(self, state: State) -> int:
        return int(sum(map(mul, state, self._strides))) + self._offset

    def values(self, state: State) -> np.ndarray:
        """A copy of Q(state, .), one value per effector in effector order."""
        return self.q[self._row(state)].copy()

    def run_trial(self, start: State, trial: int) -> TrialOutcome:
        """One trial from `start`, learning after every step; `info` counts the states seen."""
        loop = self._compiled_loop() if self.loop == "auto" else None
        if loop is not None:
            return loop.run_trial(self, start, trial)
        # the innermost loop of a run: locals instead of attribute lookups
        world, goal, table, seen = self.world, self.goal, self.q, self.seen
        step, holds, rng = world.step, world.goal_holds, self.rng
        select, strides, offset = self.spec.exploration.select, self._strides, self._offset
        alpha, gamma = self.spec.alpha, self.spec.gamma
        shaped = callable(self.spec.reward)
        reward = self.spec.reward if shaped else STEP_REWARDS[self.spec.reward]
        with_states = shaped and bool(getattr(reward, "sees_states", False))
        distance = world.min_steps
        state = world.set_state(start)
        s = int(sum(map(mul, state, strides))) + offset  # self._row, inlined
        seen[s] = 1
        q = table[s].tolist()
        steps = 0
        done = holds(state, goal)
        while not done and steps < self.max_steps:
            a = select(q, rng, trial)
            after = step(a)
            steps += 1
            done = holds(after, goal)
            if shaped:
                d, d_next = distance(state, goal), distance(after, goal)
                r = (reward(d, d_next, 1, state, after) if with_states
                     else reward(d, d_next, 1))
            else:
                r = reward
            s_next = int(sum(map(mul, after, strides))) + offset
            seen[s_next] = 1
            q_next = table[s_next].tolist()
            target = r if done else r + gamma * max(q_next)
            value = q[a] + alpha * (target - q[a])
            if not math.isfinite(value):  # only from a non-finite value already in the table
                raise DivergenceError(f"{self.spec.name} at state {world.space.as_dict(state)}",
                                      world.effectors[a].name, trial, value)
            table[s, a] = value
            if s_next == s:  # a no-op step: the row just updated is also the next state's
                q_next[a] = value
            state, s, q = after, s_next, q_next
        return TrialOutcome(steps, steps, done, info={"states_seen": seen.count(1)})

    def _compiled_loop(self) -> "_FlatLoop | None":
        """The compiled loop for the current task, built on first use (None where the
        Python loop must run); rebuilt when the world, goal, generator or table changes."""
        memo = self.__dict__.setdefault("_compiled", {})  # none in a pickle from before
        identity = (self.world, tuple(self.goal.items()), self.rng, self.q, self.seen)
        loop = memo.get("loop")
        if loop is None or not all(map(_same, loop.identity, identity)):
            loop = memo["loop"] = _FlatLoop.build(self, identity)
        return loop or None

    def evaluate(self, start: State, rng: np.random.Generator) -> TrialOutcome:
        """One greedy episode from `start` with learning paused: the table, the record of
        states seen and the agent's own generator are left as they were (`rng` breaks ties
        between equal values), so a test never changes what the learner knows."""
        world, goal, table = self.world, self.goal, self.q
        state = world.set_state(start)
        steps, done = 0, world.goal_holds(state, goal)
        while not done and steps < self.max_steps:
            row = table[self._row(state)]
            best = np.flatnonzero(row == row.max())
            state = world.step(int(best[0] if len(best) == 1 else rng.choice(best)))
            steps += 1
            done = world.goal_holds(state, goal)
        return TrialOutcome(steps, steps, done)


def _same(a: object, b: object) -> bool:
    return a is b or (isinstance(a, tuple) and a == b)


class _FlatLoop:
    """`FlatQAgent.run_trial` compiled for one task (`_flat_kernel.run`): the world's compiled
    transition, the goal as arrays, the exploration as one activity row of the hierarchy's
    compiled epsilon-greedy, the generator's bit generator; falsy where the task cannot run
    compiled (`build`)."""

    def __init__(self, identity: tuple, arrays: "dict | None" = None):
        self.identity, self.arrays = identity, arrays

    def __bool__(self) -> bool:
        return self.arrays is not None

    @classmethod
    def build(cls, agent: "FlatQAgent", identity: tuple) -> "_FlatLoop":
        from hierarl._numba import numba_missing
        from hierarl.worlds.base import World as _World

        world, spec = agent.world, agent.spec
        if (numba_missing() or spec.reward != "step-cost"
                or type(spec.exploration) is not EpsilonGreedy
                or type(world).goal_holds is not _World.goal_holds):
            return cls(identity)
        kernel = world.kernel()
        if kernel is None or not kernel.integer:
            return cls(identity)
        from hierarl._bitgen import addresses
        from hierarl.activities import _loop_kernel as k

        explore, space = spec.exploration, world.space
        act, actf = np.zeros((1, 13), np.int64), np.zeros((1, 7))
        act[0, k.DECAY_TRIALS] = explore.decay_trials or 0
        actf[0, k.EPSILON], actf[0, k.FINAL_EPSILON] = explore.epsilon, explore.final_epsilon or 0.0
        goal_var = np.array([space.index(n) for n in agent.goal], np.int64)
        n, width = agent.q.shape[1], len(space)
        return cls(identity, {
            "address": kernel.address, "params": np.ascontiguousarray(kernel.params, np.float64),
            "kernel": kernel, "strides": np.array(agent._strides, np.int64),
            "goal_var": goal_var,
            "goal_value": np.array(list(agent.goal.values()), np.float64),
            "goal_tol": np.array([space.variables[i].tolerance for i in goal_var], np.float64),
            "act": act, "actf": actf, "bitgen": addresses(agent.rng),
            "seen": np.frombuffer(agent.seen, dtype=np.uint8),
            "state": np.zeros(width), "before": np.zeros(width), "q": np.zeros(n),
            "q_next": np.zeros(n), "q_pick": np.zeros(n), "out": np.zeros(4, np.int64),
            "out_value": np.zeros(1)})

    def run_trial(self, agent: "FlatQAgent", start: State, trial: int) -> TrialOutcome:
        from hierarl.activities import _flat_kernel as fk

        a, world = self.arrays, agent.world
        world.set_state(start)
        a["state"][:] = start
        try:
            fk.run(a["address"], a["params"], agent.q, a["seen"], a["state"], a["before"],
                   a["strides"], agent._offset, a["goal_var"], a["goal_value"], a["goal_tol"],
                   a["act"], a["actf"], a["bitgen"], trial, agent.max_steps,
                   agent.spec.alpha, agent.spec.gamma, STEP_REWARDS[agent.spec.reward],
                   a["q"], a["q_next"], a["q_pick"], a["out"], a["out_value"])
        finally:
            world.state = a["kernel"].state(a["state"])
        out = a["out"]
        if out[fk.DIVERGED]:
            before = a["kernel"].state(a["before"])
            raise DivergenceError(f"{agent.spec.name} at state {world.space.as_dict(before)}",
                                  world.effectors[int(out[fk.ACTION])].name, trial,
                                  float(a["out_value"][0]))
        steps, done = int(out[fk.STEPS]), bool(out[fk.DONE])
        return TrialOutcome(steps, steps, done, info={"states_seen": agent.seen.count(1)})
