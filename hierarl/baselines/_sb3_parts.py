"""The Stable-Baselines3 subclasses behind `SB3`, in a module of their own because it
imports Stable-Baselines3: `hierarl.baselines.sb3` imports this only when an agent is built,
and pickle finds these classes here when a checkpointed run is loaded."""

from __future__ import annotations

from typing import Any

from stable_baselines3 import DQN, PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger, configure

__all__ = ["DQN", "ResumablePPO", "ResumedRollouts", "StopWhenPaused", "silent_logger"]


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
