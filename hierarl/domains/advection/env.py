"""`AdvectionEnv`: the `Advection` world as a Gymnasium environment, for deep-RL baselines.

Unlike `WorldEnv` (a goal, -1 per step, terminated at the goal) a flow-control episode has no
goal to reach: it runs `episode_steps` steps and is then truncated, never terminated, and the
reward is a function of the cost (the L2 norm over the window), by default the thesis's
"linear negative" -cost. Any `hierarl.shaping` shape (or `RewardFn`) can be given as `reward`;
it is called with the cost before and after the step as the distances, and with the
observations before and after where it `sees_states`.

Actions: `Discrete(levels)` (the world's effectors) or, with `continuous=True`, a `Box` in
[-1, 1] scaled to the actuator's range (as in the thesis). `info` holds the `cost`, the
oracle's control for the step just taken (`oracle_control`) and, at truncation, the episode
cost and its fraction of the oracle's cost reduction (`cost_reduction`).

    import hierarl.domains.advection.env
    env = gymnasium.make("hierarl/Advection-v0", continuous=True)
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium
import numpy as np
from gymnasium import spaces

from hierarl.errors import WorldError
from hierarl.domains.advection.world import Advection

__all__ = ["AdvectionEnv", "ADVECTION_ID", "shaped_step", "apply_action"]

ADVECTION_ID = "hierarl/Advection-v0"


def _linear_negative(before: float, after: float, steps: int) -> float:
    return -after


def apply_action(world: Advection, action: Any, continuous: bool) -> tuple:
    """Apply a learner's `action`: with `continuous` a value in [-1, 1] scaled to the
    actuator's range, else a level number; the new state."""
    if continuous:
        return world.apply(float(np.asarray(action).reshape(-1)[0]) * world.max_control)
    return world.step(int(np.asarray(action).reshape(-1)[0]))


def shaped_step(world: Advection, reward: Callable[..., float], action: Any,
                continuous: bool) -> tuple[tuple, float]:
    """Apply `action` (a level number, or with `continuous` a value in [-1, 1] scaled to
    the actuator's range) and return the new state and `reward` of the cost before and after
    (with the states where the reward `sees_states`); a non-finite reward is a WorldError.
    The step of `AdvectionEnv` and of the SB3 flow agents."""
    before = world.state
    state = apply_action(world, action, continuous)
    r = (reward(before[-1], state[-1], 1, before, state)
         if getattr(reward, "sees_states", False) else reward(before[-1], state[-1], 1))
    if not np.isfinite(r):
        raise WorldError(f"Advection: reward {reward!r} returned {r!r}")
    return state, float(r)


class AdvectionEnv(gymnasium.Env):
    """An `Advection` world as a `gymnasium.Env`; see the module docstring."""

    metadata = {"render_modes": []}

    def __init__(self, world: Advection | None = None, *,
                 reward: Callable[..., float] | None = None, continuous: bool = False,
                 render_mode: None = None):
        if render_mode is not None:
            raise WorldError(f"AdvectionEnv has no render modes (use Advection.render(path)); "
                             f"got render_mode={render_mode!r}, valid is None")
        world = world if world is not None else Advection()
        if not isinstance(world, Advection):
            raise WorldError(f"AdvectionEnv needs an Advection world, got {world!r}")
        if reward is not None and not callable(reward):
            raise WorldError(f"AdvectionEnv.reward must be a reward function such as "
                             f"hierarl.shaping.CostReward(), got {reward!r}")
        self.world, self.continuous, self.render_mode = world, bool(continuous), render_mode
        self.reward = reward or _linear_negative
        space = world.space
        self.observation_space = spaces.Box(space.low.astype(np.float32),
                                            space.high.astype(np.float32), dtype=np.float32)
        self.action_space = (spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
                             if self.continuous else spaces.Discrete(len(world.levels)))
        self._steps: int | None = None

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """A new episode: forcing drawn from `np_random` (same seed, same forcing)."""
        super().reset(seed=seed)
        state = self.world.reset(self.np_random)
        self._steps, self._cost = 0, 0.0
        return self._observe(state), {"cost": state[-1]}

    def step(self, action):
        if self._steps is None:
            raise gymnasium.error.ResetNeeded("call AdvectionEnv.reset() before step()")
        if not self.action_space.contains(action):
            raise WorldError(f"AdvectionEnv: action {action!r} is not in {self.action_space}")
        world = self.world
        oracle = world.cancelling_control()
        state, r = shaped_step(world, self.reward, action, self.continuous)
        self._steps += 1
        self._cost += state[-1]
        truncated = self._steps >= world.episode_steps
        info: dict[str, Any] = {"cost": state[-1], "oracle_control": oracle}
        if truncated:
            info["episode_cost"] = self._cost
            info["cost_reduction"] = world.cost_reduction(self._cost, world.reference_costs())
        return self._observe(state), r, False, truncated, info

    @staticmethod
    def _observe(state: tuple) -> np.ndarray:
        return np.asarray(state, dtype=np.float32)


def _advection_env(render_mode: None = None, continuous: bool = False,
                   **world_kwargs: Any) -> AdvectionEnv:
    """Entry point of `hierarl/Advection-v0`: other keyword arguments configure the world."""
    return AdvectionEnv(Advection(**world_kwargs), continuous=continuous,
                        render_mode=render_mode)
