"""A Gymnasium view of any hierarl world, so off-the-shelf RL code can run on it.

`WorldEnv(world, goal)` is a `gymnasium.Env`: one `Discrete` action per effector, the state as a
float32 `Box` over the world's variable bounds, reward -1 per primitive step, terminated when the
goal holds, truncated at a step cap. The -1 step cost is what makes returns comparable with
hierarl's efficiency: the undiscounted return of an episode is minus the steps it took, so
`-return / info["min_steps"]` is the efficiency of `run_trials` and `-min_steps` is the best
return there is.

Registration: every registered domain declares its Gymnasium ids (`Domain.gym`, e.g.
`hierarl/GripperBlock-v0`; keyword arguments of `gymnasium.make` go to the world), and
`register_envs()` registers them all. Importing this module calls it, so either of these works:

    import hierarl.worlds.gym
    env = gymnasium.make("hierarl/GripperBlock-v0")

    env = gymnasium.make("hierarl.worlds.gym:hierarl/GripperBlock-v0")   # no import needed

A domain registered later (`hierarl.register_domain`) registers its ids at once.

The `gymnasium.envs` entry point in `pyproject.toml` is only honoured by Gymnasium 0.26-0.29;
Gymnasium 1.0 stopped loading plugin entry points on import, so from 1.0 on the id is known only
after one of the two forms above.
"""

from __future__ import annotations

from typing import Any, Mapping

import gymnasium
import numpy as np
from gymnasium import spaces

from hierarl.errors import WorldError
from hierarl.worlds.base import GoalValues, State, World

__all__ = ["WorldEnv", "register_envs", "register_ids"]


class WorldEnv(gymnasium.Env):
    """A hierarl `World` and a root goal as a Gymnasium environment.

    Parameters
    ----------
    world : World
        Stepped in place: the env owns it while in use.
    goal : mapping of variable name to value, optional
        The episode ends (`terminated`) when every listed variable has its value. Defaults to
        the world's `default_goal`, if it has one.
    max_episode_steps : int
        Steps after which an episode that has not reached the goal is `truncated` (the same cap
        of 1000 as `run_trials`). A step that reaches the goal on the cap is terminated, not
        truncated, so learners do not bootstrap past a real end.

    `info` holds `state` (the state as `{name: value}`) after `reset` and `step`, and
    `min_steps` (the world's oracle from the start state, `None` where it has none) after
    `reset`.
    """

    metadata = {"render_modes": []}

    def __init__(self, world: World, goal: GoalValues | None = None, *,
                 max_episode_steps: int = 1000, render_mode: None = None):
        if render_mode is not None:
            raise WorldError(f"WorldEnv({world.name}) has no render modes; got "
                             f"render_mode={render_mode!r}, valid is None")
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) \
                or max_episode_steps < 1:
            raise WorldError(f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}")
        self.world = world
        self.goal = _check_goal(world, goal)
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        space = world.space
        self.action_space = spaces.Discrete(len(world.effectors))
        self.observation_space = spaces.Box(low=space.low.astype(np.float32),
                                            high=space.high.astype(np.float32),
                                            dtype=np.float32)
        self._steps: int | None = None  # None until the first reset

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a start state from the world's start distribution.

        `seed` re-seeds `np_random` (same seed, same sequence of start states); without one the
        generator goes on. `options` are accepted, as Gymnasium requires, and ignored.
        """
        super().reset(seed=seed)
        state = self.world.reset(self.np_random)
        self._steps = 0
        info = {"state": self.world.space.as_dict(state),
                "min_steps": self.world.min_steps(state, self.goal)}
        return self._observe(state), info

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply effector number `action`; reward -1, terminated at the goal, truncated at the cap."""
        if self._steps is None:
            raise gymnasium.error.ResetNeeded("call WorldEnv.reset() before step()")
        if not self.action_space.contains(action):
            raise WorldError(
                f"WorldEnv({self.world.name}): action {action!r} is not in {self.action_space}; "
                f"valid actions are 0..{self.action_space.n - 1}, the effectors "
                f"{[e.name for e in self.world.effectors]}")
        state, terminated, truncated = self._take(int(action))
        return (self._observe(state), -1.0, terminated, truncated,
                {"state": self.world.space.as_dict(state)})

    def _take(self, effector: int) -> tuple[State, bool, bool]:
        """Apply a valid effector number: (the new state, terminated, truncated)."""
        state = self.world.step(effector)
        self._steps += 1
        terminated = self.world.goal_holds(state, self.goal)
        return state, terminated, not terminated and self._steps >= self.max_episode_steps

    @staticmethod
    def _observe(state: tuple) -> np.ndarray:
        return np.asarray(state, dtype=np.float32)

    def __repr__(self) -> str:
        return (f"WorldEnv({self.world!r}, goal={self.goal!r}, "
                f"max_episode_steps={self.max_episode_steps})")


def _check_goal(world: World, goal: GoalValues | None) -> dict[str, float]:
    """`goal` (or the world's default) validated against the world's variables and bounds."""
    if goal is None:
        goal = world.default_goal
        if goal is None:
            raise WorldError(f"{world.name} has no default_goal; give WorldEnv a goal such as "
                             f"{{{world.space.names[0]!r}: {world.space.variables[0].low:g}}}")
    if not isinstance(goal, Mapping) or not goal:
        raise WorldError(f"goal must be a non-empty mapping of variable name to value, got {goal!r}")
    if world.goal_states(goal) is not None:  # on a derived quantity: the world checked it
        return dict(goal)
    space = world.space
    for name, value in goal.items():
        if not isinstance(name, str) or name not in space:
            raise WorldError(f"goal variable {name!r} is not a state variable of {world.name}; "
                             f"valid variables are {space.names}")
        var = space[name]
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) \
                or not var.low <= value <= var.high:
            raise WorldError(f"goal {name}={value!r} must be a number within the variable's "
                             f"bounds [{var.low:g}, {var.high:g}]")
    return dict(goal)


def world_env(hierarl_world: str, render_mode: None = None, **world_kwargs: Any) -> WorldEnv:
    """Entry point of a registered world's Gymnasium id: `WorldEnv` over the world named
    `hierarl_world` (the id's registered keyword), built from the other keyword arguments.

    `render_mode` is the one keyword Gymnasium itself may pass; it goes to the env, which
    refuses any mode but None with a clear error instead of the world's TypeError.
    """
    from hierarl.domains import make_world

    return WorldEnv(make_world(hierarl_world, **world_kwargs), render_mode=render_mode)


def register_ids(ids: Mapping[str, str]) -> None:
    """Register Gymnasium ids -> a world name (wrapped by `world_env`) or an entry point
    `"module:callable"`; an id already registered is left as it is (a second call is a no-op,
    not an override)."""
    for env_id, target in ids.items():
        if env_id in gymnasium.registry:
            continue
        if ":" in target:
            gymnasium.register(id=env_id, entry_point=target)
        else:
            gymnasium.register(id=env_id, entry_point=f"{__name__}:world_env",
                               kwargs={"hierarl_world": target})


def register_envs() -> None:
    """Register the Gymnasium ids of every registered domain (`hierarl.domains.gym_ids`)."""
    from hierarl.domains import gym_ids

    register_ids(gym_ids())


register_envs()
