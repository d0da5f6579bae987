"""`AdvectionVecEnv`: N advection channels (`VecAdvection`) as one Stable-Baselines3 `VecEnv`,
so PPO collects N interactions per network call and its interaction rate is bound by the
network, not by N Python-level world steps (needs the `baselines` extra; this module imports
Stable-Baselines3).

Each channel is the flow task of `AdvectionEnv`: observation the world's state scaled by its
bounds to [-1, 1] (as every SB3 agent in hierarl sees it), reward a shape of the cost (by
default the thesis's linear negative -l), truncated after `max_episode_steps`, never
terminated; then SB3's protocol holds: `infos[i]["terminal_observation"]` and
`"TimeLimit.truncated"` (PPO bootstraps from the last state's value), and the channel starts
a new episode at once. All channels start together and run episodes of one length, so they
truncate together.

Rewards: a shape with a `batch(after)` method (`CostReward`, `HyperbolicReward`) is called
once per step on all channels' costs; any other reward (one that sees the states, or keeps a
history) is copied once per channel and called per channel, as `shaped_step` calls it.

Randomness: channel i draws its forcings from `default_rng(seed + i)` (SB3's `seed()`
convention: the seeds given to the next `reset`), so channel i's episodes are those of an
`AdvectionEnv` reset with seed `seed + i`.

    env = AdvectionVecEnv(Advection(n_cells=100), 8, reward=CostReward("gaussian"), seed=0)
    PPO("MlpPolicy", env).learn(100_000)
"""

from __future__ import annotations

import copy
from typing import Any, Callable, Sequence

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from hierarl.baselines.sb3 import _bounds
from hierarl.domains.advection.vector import VecAdvection
from hierarl.domains.advection.world import Advection
from hierarl.errors import SpecError, WorldError

__all__ = ["AdvectionVecEnv"]


class AdvectionVecEnv(VecEnv):
    """`n_envs` channels of `world`'s configuration as an SB3 `VecEnv`; see the module
    docstring. `continuous`: a `Box` action in [-1, 1] scaled to +/- max_control, else the
    world's discrete levels."""

    render_mode = None

    def __init__(self, world: Advection, n_envs: int, *, reward: Callable[..., float] | None = None,
                 continuous: bool = True, max_episode_steps: int | None = None, seed: int = 0):
        if not isinstance(world, Advection):
            raise SpecError(f"AdvectionVecEnv needs an Advection world, got {world!r}")
        if reward is None:
            from hierarl.shaping.rewards import CostReward

            reward = CostReward("linear", "negative")
        if not callable(reward):
            raise SpecError(f"AdvectionVecEnv.reward: got {reward!r}; valid values are reward "
                            f"functions such as hierarl.shaping.CostReward('gaussian')")
        self.world, self.reward, self.continuous = world, reward, bool(continuous)
        self.channels = VecAdvection(world, n_envs)
        self.max_episode_steps = (world.episode_steps if max_episode_steps is None
                                  else int(max_episode_steps))
        low, span = _bounds(world)
        self._gain, self._shift = 2.0 / span, -2.0 * low / span - 1.0  # state -> [-1, 1]
        # a reward with `batch` is computed for all channels at once; kept as a flag, not as
        # the bound method, which would pickle as `getattr(reward, "batch")`: a call that a
        # progress file's restricted unpickler rightly refuses
        self._batched = hasattr(reward, "batch")
        self._rewards = (None if self._batched
                         else [copy.deepcopy(reward) for _ in range(n_envs)])
        self._rngs = [np.random.default_rng(seed + i) for i in range(n_envs)]
        self._actions: np.ndarray | None = None
        self._steps = 0
        action_space = (spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32) if self.continuous
                        else spaces.Discrete(len(world.levels)))
        super().__init__(n_envs, spaces.Box(-1.0, 1.0, shape=(len(world.space.names),),
                                            dtype=np.float32), action_space)

    # -- SB3's VecEnv protocol ----------------------------------------------------------
    def reset(self) -> np.ndarray:
        """New forcings for every channel (from the seeds of `seed()`, if given since)."""
        self._reseed()
        self._steps = 0
        return self._observe(self.channels.reset(self._rngs))

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        if self._actions is None:
            raise WorldError("AdvectionVecEnv: step_async(actions) must come before step_wait()")
        obs, rewards = self._advance(self._actions)
        self._actions = None
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        if self._steps >= self.max_episode_steps:
            dones[:] = True
            for i, info in enumerate(infos):
                info.update({"terminal_observation": obs[i], "TimeLimit.truncated": True,
                             "episode_cost": float(self.channels.episode_cost[i])})
            obs = self._episode_end(obs)
        return obs, rewards, dones, infos

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One step of every channel: the scaled observations and the rewards."""
        channels = self.channels
        before = None if self._batched else channels.state.copy()
        if self.continuous:
            state = channels.apply(np.multiply(actions.reshape(-1), self.world.max_control,
                                               dtype=np.float64))
        else:
            state = channels.step(actions.reshape(-1).astype(np.int64))
        self._steps += 1
        if before is None:
            rewards = self.reward.batch(state[:, -1])
        else:
            rewards = np.array([_shaped(fn, tuple(b), tuple(s))
                                for fn, b, s in zip(self._rewards, before, state)])
        if not np.isfinite(rewards.sum()):
            raise WorldError(f"AdvectionVecEnv: reward {self.reward!r} returned {rewards!r}")
        return self._observe(state), rewards

    def _episode_end(self, obs: np.ndarray) -> np.ndarray:
        """The observations after the channels' episodes ended: a new episode's (SB3's
        automatic reset)."""
        return self.reset()

    def _reseed(self) -> None:
        if any(s is not None for s in self._seeds):
            self._rngs = [np.random.default_rng(s) if s is not None else rng
                          for s, rng in zip(self._seeds, self._rngs)]
        self._reset_seeds()

    def _observe(self, state: np.ndarray) -> np.ndarray:
        """The states scaled by their bounds to [-1, 1], as `_TrialEnv` observes them (one
        multiply-add instead of its four operations: equal to float32 rounding)."""
        return (state * self._gain + self._shift).astype(np.float32)

    def close(self) -> None:
        """Nothing to release: the channels are arrays in this process."""

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        method = getattr(self, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def _shaped(reward: Callable[..., float], before: Sequence[float],
            after: Sequence[float]) -> float:
    """`reward` of one channel's transition, called as `shaped_step` calls it."""
    if getattr(reward, "sees_states", False):
        return reward(before[-1], after[-1], 1, before, after)
    return reward(before[-1], after[-1], 1)


class _FlowVecTrialEnv(AdvectionVecEnv):
    """`AdvectionVecEnv` for `SB3FlowAgent` with `n_envs` > 1: channel 0 is the trial run's
    own world, started where the run says (`begin`) and written back to it when the episode
    ends, so `TrialRun` measures it as the trial; channels 1.. draw their own forcings. When
    the episode ends the env pauses, as `_TrialEnv` does (see `hierarl.baselines.sb3`)."""

    def __init__(self, world: Advection, spec: Any, reward: Callable[..., float], *,
                 max_episode_steps: int):
        super().__init__(world, spec.n_envs, reward=reward, continuous=spec.continuous,
                         max_episode_steps=max_episode_steps)
        self.goal = dict(world.default_goal)
        self._pending: tuple | None = None
        self.paused = True
        self.stepped_while_paused = False
        self.finished: tuple[int, bool] = (0, False)

    def begin(self, start: tuple) -> None:
        """Make `start` (the run world's current state) channel 0's next start."""
        self._pending = tuple(start)
        self.stepped_while_paused = False

    def reset(self) -> np.ndarray:
        if self._pending is None:  # SB3's set-up or automatic reset with no start given
            self.paused = True
            return self._observe(self.channels.state)
        self.world.set_state(self._pending)  # refuses anything but the world's current state
        self._reseed()
        self.channels.reset(self._rngs)
        self.channels.load(0, self.world)
        self._pending, self.paused, self._steps = None, False, 0
        return self._observe(self.channels.state)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        if self.paused:  # refused by the callback before SB3 stores it
            self.stepped_while_paused = True
            self._actions = None
            return (self._observe(self.channels.state), np.zeros(self.num_envs, np.float32),
                    np.zeros(self.num_envs, dtype=bool), [{} for _ in range(self.num_envs)])
        return super().step_wait()

    def _episode_end(self, obs: np.ndarray) -> np.ndarray:
        self.channels.store(0, self.world)
        self.finished = (self._steps, False)
        self.paused = True
        return obs
