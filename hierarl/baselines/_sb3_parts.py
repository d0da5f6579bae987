"""The Stable-Baselines3 subclasses behind `SB3`, in a module of their own because it
imports Stable-Baselines3: `hierarl.baselines.sb3` imports this only when an agent is built,
and pickle finds these classes here when a checkpointed run is loaded."""

from __future__ import annotations

from typing import Any, Iterator

import numpy as np
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger, configure
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.dqn.policies import DQNPolicy

__all__ = ["DQN", "ResumablePPO", "ResumedRollouts", "StopWhenPaused", "silent_logger",
           "TrialVecEnv", "QPolicy", "ActorCritic", "VecEnv"]


class ResumedRollouts(RolloutBuffer):
    """A rollout buffer whose reset keeps a rollout cut at a trial's end (SB3 resets the
    buffer at the start of every collection) and empties it only once it has been used."""

    def reset(self) -> None:
        if self.full or self.pos == 0:
            super().reset()


class ResumablePPO(PPO):
    """PPO that collects only what is missing from a resumed rollout."""

    def collect_rollouts(self, env: Any, callback: BaseCallback, rollout_buffer: RolloutBuffer,
                         n_rollout_steps: int) -> bool:
        missing = n_rollout_steps - (0 if rollout_buffer.full else rollout_buffer.pos)
        return super().collect_rollouts(env, callback, rollout_buffer, missing)


class StopWhenPaused(BaseCallback):
    """Stops `learn()` on the first step taken while the trial env is paused (not on the
    episode's last step: SB3 resets, so pauses, the env before the callback runs)."""

    def __init__(self, env: Any):
        super().__init__()
        self.trial_env = env

    def _on_step(self) -> bool:
        return not self.trial_env.stepped_while_paused


def silent_logger() -> Logger:
    """A logger that writes nothing, set once so `learn()` does not build one per trial."""
    return configure(folder=None, format_strings=[])


class TrialVecEnv(DummyVecEnv):
    """SB3's `DummyVecEnv` over the one trial env, stepping it without what a general one
    adds per step: the deep copies of the infos and the observation buffer (the trial env
    returns a new observation and info each step, which nothing else holds), and SB3's
    `Monitor` (its episode statistics are only logged, and the logger is silent). The same
    observations, rewards, dones and infos SB3 reads (`TimeLimit.truncated`,
    `terminal_observation`), so the same learning; on a DQN run these copies were a tenth of
    the time."""

    def __init__(self, env: Any):
        super().__init__([lambda: env])

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        env = self.envs[0]
        obs, reward, terminated, truncated, info = env.step(self.actions[0])
        done = terminated or truncated
        info["TimeLimit.truncated"] = truncated and not terminated
        if done:  # as DummyVecEnv: the episode's last observation, then reset
            info["terminal_observation"] = obs
            obs, self.reset_infos[0] = env.reset()
        self.buf_obs[None][0] = obs
        self.buf_rews[0], self.buf_dones[0], self.buf_infos[0] = reward, done, info
        return self._obs_from_buf(), self.buf_rews.copy(), self.buf_dones.copy(), [info]

    def _obs_from_buf(self) -> np.ndarray:
        return self.buf_obs[None].copy()


class _ModeOnce:
    """A policy that walks its modules once, not on every call: `set_training_mode` does its
    work only when the mode changes, over the modules walked when the policy was built, and
    `parameters()` yields the parameters walked then.

    SB3 sets the mode before every collection, gradient step and prediction (three times per
    DQN step), and clips the gradient over `policy.parameters()` at every gradient step; each
    walk visits every module through generators (on a DQN step a tenth of the time). The
    policy and its modules always change mode together, so a policy already in the mode has
    every module in it; and SB3 adds no module or parameter to a policy once it is built, so
    the walk's result is the same each time (the same objects, in the same order). The walk is
    not pickled: a loaded policy walks again on first use (`_walked` survives pickling, so
    that it is known to be built)."""

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._walked = True  # built: the walk may be cached from now on

    def _walk(self) -> tuple[tuple, tuple]:
        """(the modules a mode change sets, every parameter), walked once per process."""
        walk = self.__dict__.get("_walk_cache")
        if walk is None:
            walk = (self._mode_modules(), tuple(super().parameters()))
            self.__dict__["_walk_cache"] = walk  # not through Module.__setattr__
        return walk

    def _mode_modules(self) -> tuple:
        """The modules whose `training` flag the policy's `set_training_mode` sets."""
        return tuple(self.modules())

    def set_training_mode(self, mode: bool) -> None:
        if mode == self.training:
            return
        if not self.__dict__.get("_walked"):
            super().set_training_mode(mode)
            return
        for module in self._walk()[0]:  # Module.__setattr__ would store it there too
            module.__dict__["training"] = mode

    def parameters(self, recurse: bool = True) -> Iterator[Any]:
        if not (recurse and self.__dict__.get("_walked")):
            return super().parameters(recurse)
        return iter(self._walk()[1])

    def __getstate__(self) -> dict:
        state = super().__getstate__()
        state = dict(state)
        state.pop("_walk_cache", None)
        return state


class QPolicy(_ModeOnce, DQNPolicy):
    """DQN's MLP policy (SB3's `MlpPolicy`), walking its modules once."""

    def _mode_modules(self) -> tuple:
        # SB3's DQNPolicy.set_training_mode sets its own flag and the online network's
        # (the target network stays in evaluation mode)
        return (self, *self.q_net.modules())


class ActorCritic(_ModeOnce, ActorCriticPolicy):
    """PPO's MLP policy (SB3's `MlpPolicy`), walking its modules once."""
