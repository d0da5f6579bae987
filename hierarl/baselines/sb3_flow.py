"""`SB3Flow`: Stable-Baselines3 PPO on a flow-control world, as in the thesis: a
continuous actuator level and a reward shaped from the cost.

`SB3` learns a world's goal task (-1 per step, terminated at the goal); a flow episode
has no goal to reach: it runs the step cap and is truncated, and the reward is a function of
the L2 norm over the cost window (any `hierarl.shaping` shape, with its shaping terms). This
agent is `SB3` with that task: the same one-`learn()`-episode-per-trial machinery
(`SB3Agent`: pending start, pause, resumed rollouts, swapped global generators, the
divergence check, one seed drawn from the run's generator), the same observation scaling to
[-1, 1], and only the env's step replaced by `AdvectionEnv`'s (`shaped_step`):

    run = TrialRun(Advection(n_cells=100), SB3Flow(reward=CostReward("gaussian")),
                   trials=200, seed=0, max_steps=100)

Actions: a `Box` in [-1, 1] scaled to +/- `max_control` (the thesis's; PPO's Gaussian policy,
whose samples SB3 clips to the box), or with `continuous=False` the discrete levels (then DQN
may be used too). `TrialRun` records the world's `trial_measure` after each trial, so a run's
quality is the fraction of the oracle's cost reduction, as for every other flow agent.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from gymnasium import spaces

from hierarl.baselines.sb3 import SB3, SB3Agent, _TrialEnv
from hierarl.errors import SpecError
from hierarl.domains.advection.world import Advection
from hierarl.domains.advection.env import apply_action, shaped_step
from hierarl.worlds.base import World

__all__ = ["SB3Flow", "SB3FlowAgent"]


@dataclass(frozen=True)
class SB3Flow(SB3):
    """Builds `SB3FlowAgent`: `SB3`'s fields (default algorithm PPO) and

    reward : a reward function of the cost (a `hierarl.shaping` `Reward`); None (the
        default) is the thesis's linear negative -l, `CostReward("linear", "negative")`;
        called with the states where it `sees_states`. Or a `FlowRewardSpec`, built by each
        agent for its world (and its own generator: the curiosity networks), so rewards that
        read the world's geometry or keep a history can be given before the world is known.
    continuous : bool
        A continuous actuator level (PPO only) or the world's discrete levels.
    n_envs : int >= 1
        Channels PPO collects from at once (`AdvectionVecEnv`): channel 0 is the trial run's
        world, the others draw their own forcings, so a trial of `max_steps` steps is
        `n_envs * max_steps` interactions. 1 (the default) is one `_FlowTrialEnv`, as before.
    """

    algorithm: Literal["DQN", "PPO"] = "PPO"
    reward: Any = None
    continuous: bool = True
    n_envs: int = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.reward is None:  # imported here: hierarl.shaping imports the experiments
            from hierarl.shaping.rewards import CostReward

            object.__setattr__(self, "reward", CostReward("linear", "negative"))
        from hierarl.domains.advection.reward_spec import FlowRewardSpec

        if not (callable(self.reward) or isinstance(self.reward, FlowRewardSpec)):
            raise SpecError(f"SB3Flow.reward: got {self.reward!r}; valid values are reward "
                            f"functions such as hierarl.shaping.CostReward('gaussian'), or a "
                            f"FlowRewardSpec")
        if not isinstance(self.continuous, bool):
            raise SpecError(f"SB3Flow.continuous: got {self.continuous!r}; valid values "
                            f"are True or False")
        if self.continuous and self.algorithm != "PPO":
            raise SpecError(f"SB3Flow.algorithm: got {self.algorithm!r} with "
                            f"continuous=True; a continuous actuator needs 'PPO' (DQN only "
                            f"with continuous=False)")
        if isinstance(self.n_envs, bool) or not isinstance(self.n_envs, int) or self.n_envs < 1:
            raise SpecError(f"SB3Flow.n_envs: got {self.n_envs!r}; valid values are integers "
                            f">= 1 (channels stepped together)")
        if self.n_envs > 1 and self.algorithm != "PPO":
            raise SpecError(f"SB3Flow.n_envs: got {self.n_envs} with algorithm "
                            f"{self.algorithm!r}; several channels need 'PPO'")

    @property
    def name(self) -> str:
        return f"sb3-flow:{self.algorithm}"

    def supports(self, world: World) -> str | None:
        if not isinstance(world, Advection):
            return "it needs a continuous-control flow world (Advection)"
        return super().supports(world)

    def __call__(self, world: World, rng: np.random.Generator,
                 max_steps: int) -> "SB3FlowAgent":
        return SB3FlowAgent(world, self, rng, max_steps)


class SB3FlowAgent(SB3Agent):
    """The trial agent of `SB3Flow`: `SB3Agent` in a `_FlowTrialEnv` (an `AdvectionVecEnv`
    of `n_envs` channels where n_envs > 1), rewarded by `reward` (the spec's, built for
    `world` where the spec gives a `FlowRewardSpec`)."""

    def __init__(self, world: World, spec: SB3Flow, rng: np.random.Generator, max_steps: int):
        from hierarl.domains.advection.reward_spec import FlowRewardSpec

        self.reward = (spec.reward.for_world(world, spec.gamma, rng.spawn(1)[0])
                       if isinstance(spec.reward, FlowRewardSpec) else spec.reward)
        super().__init__(world, spec, rng, max_steps)

    def _trial_env(self, world: World) -> Any:
        if not isinstance(world, Advection):
            raise SpecError(f"{self.spec.name} needs a continuous-control flow world "
                            f"(Advection), got {world.name}")
        if self.spec.n_envs > 1:  # imported here: it imports Stable-Baselines3
            from hierarl.baselines.flow_vec_env import _FlowVecTrialEnv

            return _FlowVecTrialEnv(world, self.spec, self.reward,
                                    max_episode_steps=self.max_steps)
        return _FlowTrialEnv(world, self.spec, self.reward, max_episode_steps=self.max_steps)

    def _act(self, action: Any) -> tuple:
        """The action as the flow task applies it (`apply_action`)."""
        return apply_action(self.world, action, self.spec.continuous)

    def _ends(self, state: tuple) -> bool:
        """Never before the cap: a flow episode with every window cancelled still runs on."""
        return False


class _FlowTrialEnv(_TrialEnv):
    """`_TrialEnv` whose step is the flow task's: shaped reward, truncated at the cap, never
    terminated (a trial with every window cancelled still runs to the cap)."""

    def __init__(self, world: World, spec: SB3Flow, reward: Any, *, max_episode_steps: int):
        super().__init__(world, max_episode_steps=max_episode_steps)
        self.reward, self.continuous = reward, spec.continuous
        if self.continuous:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def _advance(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        state, reward = shaped_step(self.world, self.reward, action, self.continuous)
        self._steps += 1
        return self._observe(state), reward, False, self._steps >= self.max_episode_steps, {}
