"""`DQNJoints`: the curriculum thesis's learner (seed 002), a DQN with one 3-way output head
per joint.

The thesis drives its arm with a deep Q-network over a continuous observation (normalised
joint angles, the end effector's position and, for pushing, the object's), a shared MLP of
three hidden layers of 50 ReLUs, and an output layer split into one subset of 3 Q values per
joint (+v, -v, 0): each joint's action is its own subset's argmax, chosen independently and
simultaneously, explored by its own epsilon. The increasing-joints curriculum grows that
output layer a joint at a time. A tabular learner over the 3^n combined actions
(`FlatQ`) neither generalises across states nor shares anything between joints, so it cannot
test the thesis's finding; this agent can. What it does, and why:

* **Observation.** `q_i / limit` per joint, the end effector's (x, y) (the planar arm's
  finger for `ArmPush`) and, for pushing, the block's (x, y): the thesis's state vector.
* **Actions.** Joint j's head picks one of (+v, -v, 0); the combination is the world's
  effector named by those symbols (`PlanarArm`'s `"+-0"` naming), so the world is unchanged.
  A locked joint's head is frozen and its joint held ("0"); `retarget` to a world with fewer
  locked joints unfreezes their heads (built with the network from the same seed, so an
  unlocked head starts from the same weights whenever it is unlocked, and no trained head's
  output changes).
* **Exploration.** Per joint: epsilon is 1 for the first `learning_starts` transitions that
  the joint is free (the thesis's random buffer fill; a newly unlocked joint explores afresh,
  as the thesis's sub-tasks each fill their own buffer start), then
  `final + (1 - final) * exp(-n / exploration_steps)` (the thesis's eq. 3.1).
* **Learning.** Replay buffer of `buffer_size` transitions (the thesis's ~10^4), one Adam
  step (learning rate 1e-4) on a minibatch per transition once it holds `learning_starts`,
  each joint's Q backed up by its own head's max over the target network, which is soft
  updated (`tau`) after every step.
* **Rewards** (named, `REWARDS`): `"sparse"`, `reward_max` in a goal state and 0 elsewhere;
  `"shaped"`, `reward_max * exp(-d / reward_distance)` with d the end effector's distance to
  the target (pushing: the sum of that term for the finger-to-block and the block-to-target
  distances, the thesis's eq. 3.5). `reward_max` defaults to 1 - gamma, so a discounted
  return stays within [0, 1], the thesis's reason for a small r_max.
* **Episodes.** `fixed_length` (the thesis's, needed with positive rewards: an agent could
  otherwise gain by avoiding the end): every trial runs `max_steps` transitions and the goal
  is not terminal; success is reaching the goal at some step. Otherwise a trial ends at the
  goal, which is terminal.
* **Tests.** `evaluate(start, rng)` runs one greedy episode with learning paused: no
  transition stored, no weight, counter or generator touched.

Randomness: every draw is from the run's numpy generator: the network's initial weights (when
the agent is built), epsilon, random joint actions and minibatch indices. The network and its
update are numpy (`hierarl.baselines._dqn_net`, float64, no extra needed), so the same seed
gives the same numbers on one install; its matrix products are BLAS's, whose last bits may
differ on another CPU kernel (what that changes is measured in `benchmarks/README.md`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Literal, Sequence

import numpy as np

from hierarl.agent import AgentFactory, GoalAgent, TrialOutcome
from hierarl.baselines._dqn_net import JointHeadsNet
from hierarl.errors import SpecError
from hierarl.worlds.base import State, World

__all__ = ["DQNJoints", "DQNJointsAgent", "REWARDS"]

REWARDS = ("sparse", "shaped")
"""The thesis's two reward functions (section 3.3.2), by name."""

_HEAD = ("+", "-", "0")
"""A head's three actions, in output order: +v, -v, hold."""


def _real(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _count(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _arm(world: World) -> Any:
    """The planar arm of `world` (itself, or an `ArmPush`'s), or None."""
    arm = getattr(world, "arm", world)
    return arm if hasattr(arm, "end_effector") and hasattr(arm, "locked") else None


@dataclass(frozen=True)
class DQNJoints(AgentFactory):
    """Builds `DQNJointsAgent` for a run: `TrialRun(PlanarArm(start=...), DQNJoints(), ...)`.

    Fields (defaults: the thesis's where it gives them)
    ------
    hidden : tuple of ints >= 1
        Hidden layer widths of the shared MLP (the thesis's 3 x 50).
    learning_rate : float in (0, 1)
        Adam's step size (1e-4).
    gamma : float in (0, 1)
        Discount per step (the thesis gives none; 0.95 gives a horizon of 20 steps, beyond
        the fixed start's shortest path on the default arm).
    buffer_size : int >= 1
        Replay capacity, transitions (~10^4).
    batch_size : int >= 1
        Minibatch per update.
    learning_starts : int >= 0
        Transitions of pure exploration per joint before its epsilon decays; updates start
        when the buffer holds this many.
    exploration_steps : int >= 1
        N_epsilon of the decay (transitions).
    final_epsilon : float in [0, 1]
        The epsilon each joint decays to (0.01).
    tau : float in (0, 1]
        Soft target update rate per step.
    reward : "sparse" or "shaped"
    reward_max : float > 0 or None
        r_max (None: 1 - gamma).
    reward_distance : float > 0
        D of the shaped reward, metres.
    fixed_length : bool
        Every trial runs `max_steps` transitions, the goal not terminal (True, the thesis's).
    """

    hidden: tuple[int, ...] = (50, 50, 50)
    learning_rate: float = 1e-4
    gamma: float = 0.95
    buffer_size: int = 10_000
    batch_size: int = 32
    learning_starts: int = 1_000
    exploration_steps: int = 10_000
    final_epsilon: float = 0.01
    tau: float = 0.01
    reward: Literal["sparse", "shaped"] = "shaped"
    reward_max: float | None = None
    reward_distance: float = 0.1
    fixed_length: bool = True

    def __post_init__(self) -> None:
        def bad(name: str, valid: str) -> SpecError:
            return SpecError(f"DQNJoints.{name}: got {getattr(self, name)!r}; valid values "
                             f"are {valid}")

        object.__setattr__(self, "hidden", tuple(self.hidden))
        if not self.hidden or not all(_count(h) and h >= 1 for h in self.hidden):
            raise bad("hidden", "one or more integers >= 1")
        for name, low, high, closed in (("learning_rate", 0, 1, False), ("gamma", 0, 1, False),
                                        ("final_epsilon", 0, 1, True), ("tau", 0, 1, True)):
            v = getattr(self, name)
            if not (_real(v) and (low <= v <= high if closed and name == "final_epsilon"
                                  else low < v <= high if closed else low < v < high)):
                raise bad(name, f"a number in {'[' if name == 'final_epsilon' else '('}"
                                f"{low}, {high}{']' if closed else ')'}")
        for name, low in (("buffer_size", 1), ("batch_size", 1), ("learning_starts", 0),
                          ("exploration_steps", 1)):
            if not (_count(getattr(self, name)) and getattr(self, name) >= low):
                raise bad(name, f"an integer >= {low}")
        if self.reward not in REWARDS:
            raise bad("reward", f"one of {list(REWARDS)}")
        if self.reward_max is not None and not (_real(self.reward_max) and self.reward_max > 0):
            raise bad("reward_max", "a number > 0, or None for 1 - gamma")
        if not (_real(self.reward_distance) and self.reward_distance > 0):
            raise bad("reward_distance", "a number > 0 (metres)")
        if not isinstance(self.fixed_length, bool):
            raise bad("fixed_length", "true or false")

    @property
    def name(self) -> str:
        return f"dqn-joints({self.reward})"

    def supports(self, world: World) -> str | None:
        """None on a planar arm (`PlanarArm`, `ArmPush`) with a default goal, else why not."""
        arm = _arm(world)
        if arm is None:
            return (f"DQNJoints needs a planar arm (PlanarArm or ArmPush: per-joint actions and "
                    f"an end effector), not {world.name}")
        if world.default_goal is None:
            return f"{world.name} has no default_goal for DQNJoints to reach"
        return None

    def __call__(self, world: World, rng: np.random.Generator, max_steps: int
                 ) -> "DQNJointsAgent":
        return DQNJointsAgent(world, self, rng, max_steps)


class DQNJointsAgent(GoalAgent):
    """The agent of `DQNJoints`: the network with its target and Adam's state (`net`, a
    `JointHeadsNet`) and the replay buffer, kept across trials and curriculum stages (see the
    module docstring)."""

    def __init__(self, world: World, spec: DQNJoints, rng: np.random.Generator, max_steps: int):
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
            raise SpecError(f"max_steps must be an integer >= 1, got {max_steps!r}")
        reason = spec.supports(world)
        if reason is not None:
            raise SpecError(reason)
        self.spec, self.rng, self.max_steps = spec, rng, max_steps
        self.n_joints = _arm(world).n_joints
        self._set_task(world, None)
        self.free_steps = [0] * self.n_joints  # transitions each joint has been free for
        self.active = self._free(world)
        size = len(self._observe(world.state))
        self.net = JointHeadsNet(rng, size, spec.hidden, self.n_joints, spec.learning_rate)
        cap, n = spec.buffer_size, spec.batch_size
        self.buffer = {"obs": np.zeros((cap, size)),
                       "actions": np.zeros((cap, self.n_joints), np.int64),
                       "rewards": np.zeros(cap),
                       "next_obs": np.zeros((cap, size)),
                       "bootstrap": np.zeros(cap)}
        # the minibatch, gathered in place: no allocation per update
        self._minibatch = {key: np.empty((n, *column.shape[1:]), column.dtype)
                           for key, column in self.buffer.items()}
        self.stored = 0  # transitions ever stored; the buffer holds the last `cap`
        self.updates = 0

    # -- the task -------------------------------------------------------------------------
    def _set_task(self, world: World, goal) -> None:
        super()._set_task(world, goal)
        arm = _arm(world)
        self._arm, self._push = arm, arm is not world
        self._limit = float(arm.limit)
        index = {e.name: e.index for e in world.effectors}
        self._effector = {codes: index["".join(_HEAD[c] for c in codes)]
                          for codes in np.ndindex(*(3,) * self.n_joints)}

    def _free(self, world: World) -> list[int]:
        return [j for j in range(self.n_joints) if j not in _arm(world).locked]

    def retarget(self, world: World, goal=None) -> list[str]:
        """The new task; a joint the new world frees gets its head unfrozen (and explores
        afresh). Everything learned is kept."""
        kept = super().retarget(world, goal)
        self.active = self._free(world)
        return kept

    # -- observation and reward -----------------------------------------------------------
    def _observe(self, state: State) -> np.ndarray:
        n = self.n_joints
        q = [v / self._limit for v in state[:n]]
        if self._push:
            return np.array([*q, *self.world.finger(state), state[n], state[n + 1]])
        return np.array([*q, *self._arm.end_effector(state)])

    def _reward(self, state: State, done: bool) -> float:
        spec = self.spec
        top = spec.reward_max if spec.reward_max is not None else 1.0 - spec.gamma
        if spec.reward == "sparse":
            return top if done else 0.0
        n, goal = self.n_joints, self.goal
        if self._push:
            finger, block = self.world.finger(state), (state[n], state[n + 1])
            d = (math.dist(finger, block), math.hypot(block[0] - goal["block_x"],
                                                      block[1] - goal["block_y"]))
        else:
            tip = self._arm.end_effector(state)
            d = (math.hypot(tip[0] - goal["target_x"], tip[1] - goal["target_y"]),)
        return sum(top * math.exp(-x / spec.reward_distance) for x in d)

    # -- acting ---------------------------------------------------------------------------
    def epsilon(self, joint: int) -> float:
        """Joint `joint`'s exploration rate now (1 while it fills its share of the buffer)."""
        spec = self.spec
        n = self.free_steps[joint] - spec.learning_starts
        if n < 0:
            return 1.0
        return spec.final_epsilon + (1.0 - spec.final_epsilon) * math.exp(
            -n / spec.exploration_steps)

    def joint_actions(self, obs: np.ndarray, rng: np.random.Generator | None) -> tuple[int, ...]:
        """Each joint's head action (0: +v, 1: -v, 2: hold): its own argmax, or, with `rng`,
        a uniform one with its own epsilon; a locked joint holds."""
        q = self.net.q_values(obs).tolist()
        codes = [2] * self.n_joints
        for j in self.active:
            if rng is not None and rng.random() < self.epsilon(j):
                codes[j] = int(rng.integers(3))
            else:
                row = q[j]
                codes[j] = row.index(max(row))
        return tuple(codes)

    def run_trial(self, start: State, trial: int) -> TrialOutcome:
        """One training episode from `start`, one update per transition; `info` has its
        undiscounted return and the step it first reached the goal (None: never)."""
        world, goal, spec = self.world, self.goal, self.spec
        state = world.set_state(start)
        obs = self._observe(state)
        done = world.goal_holds(state, goal)
        steps, total, first = 0, 0.0, 0 if done else None
        while steps < self.max_steps and (spec.fixed_length or not done):
            codes = self.joint_actions(obs, self.rng)
            after = world.step(self._effector[codes])
            steps += 1
            done = world.goal_holds(after, goal)
            r = self._reward(after, done)
            total += r
            if done and first is None:
                first = steps
            next_obs = self._observe(after)
            self._store(obs, codes, r, next_obs, 0.0 if done and not spec.fixed_length else 1.0)
            for j in self.active:
                self.free_steps[j] += 1
            self._learn()
            obs = next_obs
        return TrialOutcome(steps, steps, first is not None,
                            info={"return": total, "first_success": first})

    def _store(self, obs, codes, reward, next_obs, bootstrap) -> None:
        b, i = self.buffer, self.stored % self.spec.buffer_size
        b["obs"][i], b["actions"][i], b["rewards"][i] = obs, codes, reward
        b["next_obs"][i], b["bootstrap"][i] = next_obs, bootstrap
        self.stored += 1

    def _learn(self) -> None:
        spec = self.spec
        held = min(self.stored, spec.buffer_size)
        if held < max(spec.learning_starts, 1):
            return
        pick = self.rng.integers(held, size=spec.batch_size)
        batch = self._minibatch
        for key, column in self.buffer.items():
            np.take(column, pick, axis=0, out=batch[key], mode="clip")  # valid anyway
        self.net.td_step(batch["obs"], batch["actions"], batch["rewards"], batch["next_obs"],
                         batch["bootstrap"], spec.gamma, self.active)
        self.net.soft_update(spec.tau)
        self.updates += 1

    def evaluate(self, start: State, rng: np.random.Generator) -> TrialOutcome:
        """One greedy episode from `start` with learning paused (nothing stored, no weight,
        counter or generator of the agent touched; `rng` is unused, Q values do not tie in
        practice and a tie goes to the first action). Fixed length as in training; `steps`
        is the step the goal was first reached (`max_steps` if never), `info` the return."""
        world, goal = self.world, self.goal
        state = world.set_state(start)
        done = world.goal_holds(state, goal)
        steps, total, first = 0, 0.0, 0 if done else None
        while steps < self.max_steps and (self.spec.fixed_length or not done):
            state = world.step(self._effector[self.joint_actions(self._observe(state), None)])
            steps += 1
            done = world.goal_holds(state, goal)
            total += self._reward(state, done)
            if done and first is None:
                first = steps
        success = first is not None
        return TrialOutcome(first if success else steps, steps, success, info={"return": total})

    def head_values(self, state: State) -> np.ndarray:
        """Q(state, .) of every joint's head, shape (joints, 3): +v, -v, hold."""
        return self.net.q_values(self._observe(state))
