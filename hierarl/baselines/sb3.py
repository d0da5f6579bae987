"""`SB3`: Stable-Baselines3 DQN and PPO as trial agents, on the same start states as
every other agent.

Deep RL off the shelf, beside the flat table and the hierarchy: a neural Q function (DQN) or
policy and value (PPO) over the world's raw state, one discrete action per effector, learning
through the Gymnasium adapter (`hierarl.worlds.gym.WorldEnv`). Needs the `baselines` extra
(`pip install 'hierarl[baselines]'`); this module imports Stable-Baselines3 and torch only
when an agent is built, so the rest of hierarl works without them.

    run = TrialRun(GripperBlock(), SB3("PPO"), trials=300, seed=0)

The task is the one `WorldEnv` defines: observation the world's state, scaled by the
variables' bounds to [-1, 1] (an MLP learns badly from raw values between 0 and 25 beside
values in {-1, 1}); reward -1 per primitive step, so the undiscounted return is minus the
trial's steps and the best policy is the shortest path, the quantity efficiency measures
(the step cost `FlatQ` and the hierarchy use too); terminated when the world's default goal
holds; truncated at the run's step cap, where both algorithms bootstrap from the value of the
last state instead of treating the cap as a real end.

How one trial is one episode of SB3's `learn()`
-----------------------------------------------
`TrialRun` owns the loop: it draws a trial's start state, hands it to `run_trial`, and wants
the trial over when that returns. SB3's `learn()` owns its loop too, and resets the env itself
the moment an episode ends, before the next start is known. The two meet in `_TrialEnv`:

1. `run_trial(start)` makes `start` the env's pending start and resets SB3's vectorised env,
   which places the world there (nothing is drawn), as SB3's own `learn()` set-up does.
2. `learn(max_steps + 1, reset_num_timesteps=False)` runs SB3's unchanged collection and
   training. When the episode ends (goal or cap), SB3's automatic reset finds no pending
   start: the env *pauses* (the world is not touched), and the step SB3 takes next is
   refused by `StopWhenPaused`, a callback that returns False on it. SB3 checks the callback
   before it stores a transition, so the pause step is never learned from; the episode's
   last real step was stored and learned from as usual. SB3's step counter is set back by
   that one step, so `learning_starts` and the exploration schedule count primitive steps.
3. Learning state carries over between calls: the replay buffer (DQN) and the networks;
   for PPO also the rollout, which spans trials as it spans episodes in any SB3 run: a
   rollout cut at a trial's end is continued by the next trial (`ResumedRollouts`), instead
   of SB3's reset discarding it, so PPO's batches are whole `n_steps` rollouts.

DQN's epsilon follows primitive steps (`exploration_steps`), not SB3's progress fraction,
which assumes one `learn()` call for the whole budget.

Randomness: the run's generator draws one seed for SB3 (network initialisation; the action
space; and, through SB3's `set_random_seed`, the global `random`, NumPy and torch
generators, which SB3 samples from: epsilon-greedy choices, replay and minibatch indices,
PPO's action samples). Those global states belong to the agent: they are swapped in for each
trial and out again after it, so a run's records do not depend on what else ran in the
process, and the caller's global generators are left as they were. torch runs on one CPU
thread (set process-wide: `torch.set_num_threads(1)`), since a parallel reduction may sum in
another order; on these small networks one thread is also the fastest.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import math
import numbers
import random
from dataclasses import dataclass
from typing import Any, Iterator, Literal

import numpy as np
from gymnasium import spaces

from hierarl.agent import AgentFactory, GoalAgent, TrialOutcome
from hierarl.errors import DivergenceError, SpecError, WorldError
from hierarl.extras import EXTRAS, missing, require
from hierarl.worlds.base import State, World
from hierarl.worlds.gym import WorldEnv

__all__ = ["SB3", "SB3Agent", "ALGORITHMS", "CHECKPOINT_MODULES"]

ALGORITHMS = ("DQN", "PPO")
"""The Stable-Baselines3 algorithms an `SB3` may name: the ones for discrete actions."""

CHECKPOINT_MODULES = ("torch", "stable_baselines3", "gymnasium", "hierarl.baselines",
                      "builtins", "collections", "copyreg", "functools")
"""What a saved run of an SB3 agent holds beyond hierarl's agents and worlds (torch tensors,
SB3 models, gymnasium spaces): the `allow` of `TrialRun.load` for one. Trusting them means a
planted file could run code, so pass it only for files you wrote (the engine does so only for
progress files this user signed, `hierarl.experiments.progress`)."""

def _sb3() -> Any:
    """`hierarl.baselines._sb3_parts` (which imports Stable-Baselines3), or a SpecError
    saying how to install it."""
    require("baselines", "an SB3 agent")
    try:
        return importlib.import_module("hierarl.baselines._sb3_parts")
    except ImportError as exc:
        raise SpecError(f"the SB3 baselines cannot import Stable-Baselines3 ({exc}); "
                        f"reinstall them with {EXTRAS['baselines'].install}") from None


def _real(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _count(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


@dataclass(frozen=True)
class SB3(AgentFactory):
    """Builds `SB3Agent` for a run: `TrialRun(world, SB3("DQN"), trials, seed)`.

    Fields
    ------
    algorithm : "DQN" or "PPO"
    learning_rate : float in (0, 1)
        Adam's step size, constant (SB3's default for both: 1e-4 DQN, 3e-4 PPO).
    gamma : float in (0, 1]
        Discount per step; 0.99 puts the horizon (100 steps) beyond the gripper's longest
        optimal path (71 steps), as `FlatQ`'s default does.
    hidden : tuple of ints >= 1
        Widths of the MLP's hidden layers (SB3's default 64, 64).
    exploration_steps : int >= 1
        DQN only: primitive steps over which epsilon falls linearly from 1 to
        `final_epsilon`, counted across trials.
    final_epsilon : float in [0, 1]
        DQN only: epsilon after `exploration_steps`.
    n_steps : int >= 2
        PPO only: steps per rollout (SB3's default 2048; shorter rollouts update more often
        in a run of a few hundred trials).
    """

    algorithm: Literal["DQN", "PPO"] = "DQN"
    learning_rate: float | None = None
    gamma: float = 0.99
    hidden: tuple[int, ...] = (64, 64)
    exploration_steps: int = 20_000
    final_epsilon: float = 0.05
    n_steps: int = 512

    def __post_init__(self) -> None:
        def bad(name: str, valid: str) -> SpecError:
            return SpecError(f"SB3.{name}: got {getattr(self, name)!r}; valid values are "
                             f"{valid}")

        if self.algorithm not in ALGORITHMS:
            raise bad("algorithm", f"one of {list(ALGORITHMS)}")
        if self.learning_rate is not None and not (_real(self.learning_rate)
                                                   and 0.0 < self.learning_rate < 1.0):
            raise bad("learning_rate", "a number in (0, 1), or None for SB3's default")
        if not (_real(self.gamma) and 0.0 < self.gamma <= 1.0):
            raise bad("gamma", "a number in (0, 1]")
        if not (isinstance(self.hidden, tuple) and self.hidden
                and all(_count(h) and h >= 1 for h in self.hidden)):
            raise bad("hidden", "a non-empty tuple of layer widths >= 1, such as (64, 64)")
        if not (_count(self.exploration_steps) and self.exploration_steps >= 1):
            raise bad("exploration_steps", "an integer >= 1")
        if not (_real(self.final_epsilon) and 0.0 <= self.final_epsilon <= 1.0):
            raise bad("final_epsilon", "a number in [0, 1]")
        if not (_count(self.n_steps) and self.n_steps >= 2):
            raise bad("n_steps", "an integer >= 2 (PPO's advantage needs two steps)")

    @property
    def name(self) -> str:
        return f"sb3:{self.algorithm}"

    def supports(self, world: World) -> str | None:
        install = missing("baselines")
        if install is not None:
            return f"Stable-Baselines3 is not installed ({install})"
        return (None if world.default_goal is not None
                else "it has no default_goal for the network to reach")

    def __call__(self, world: World, rng: np.random.Generator, max_steps: int) -> "SB3Agent":
        return SB3Agent(world, self, rng, max_steps)


class SB3Agent(GoalAgent):
    """The trial agent of `SB3`: one SB3 model that learns across the run's trials.

    `world` and `goal` may be replaced between trials (`TrialRun.retarget`): the model keeps
    everything it learned; the new world must have the same state variables.
    """

    def __init__(self, world: World, spec: SB3, rng: np.random.Generator, max_steps: int):
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
            raise SpecError(f"max_steps must be an integer >= 1, got {max_steps!r}")
        parts = _sb3()
        import torch

        torch.set_num_threads(1)
        self.spec, self.max_steps = spec, max_steps
        self._env = self._trial_env(world)
        seed = int(rng.integers(2**31 - 1))
        caller = _global_random_state()
        try:
            self.model = _build_model(parts, spec, self._env, seed)
            self._random = _global_random_state()
        finally:
            _set_global_random_state(caller)

    def _trial_env(self, world: World) -> "_TrialEnv":
        """The env the model learns in: the world's goal task, -1 per step."""
        return _TrialEnv(world, max_episode_steps=self.max_steps)

    @property
    def world(self) -> World:
        return self._env.world

    @world.setter
    def world(self, world: World) -> None:
        if world.space.names != self._env.world.space.names:
            raise SpecError(f"{self.spec.name} learned on the variables "
                            f"{self._env.world.space.names}; {world.name} has "
                            f"{world.space.names}")
        self._env.world = world

    @property
    def goal(self) -> dict[str, float]:
        return dict(self._env.goal)

    @goal.setter
    def goal(self, goal: dict[str, float]) -> None:
        try:
            WorldEnv(self._env.world, goal, max_episode_steps=self.max_steps)  # validates
        except WorldError as exc:
            raise SpecError(f"{self.spec.name}: {exc}") from None
        self._env.goal = dict(goal)

    def __repr__(self) -> str:
        return f"SB3Agent({self._env.world!r}, {self.spec!r}, max_steps={self.max_steps})"

    def run_trial(self, start: State, trial: int) -> TrialOutcome:
        """One episode of SB3's `learn()` from `start` (see the module docstring); a start
        where the goal already holds is a trial of 0 steps, as for `FlatQ`.

        Raises `DivergenceError` when a network weight has become non-finite, which SB3
        itself does not check: every later trial would act on NaNs."""
        env, model = self._env, self.model
        if env.world.goal_holds(tuple(start), env.goal):
            return TrialOutcome(0, 0, True, info={"learned_steps": int(model.num_timesteps)})
        caller = _global_random_state()
        _set_global_random_state(self._random)
        try:
            env.begin(start)
            model._last_obs = model.get_env().reset()  # as SB3's learn() set-up does
            model._last_episode_starts = np.ones((model.n_envs,), dtype=bool)
            try:  # SB3 counts a step of n_envs channels as n_envs timesteps
                with _unvalidated():
                    model.learn(total_timesteps=(self.max_steps + 1) * model.n_envs,
                                reset_num_timesteps=False,
                                callback=_sb3().StopWhenPaused(env))
            except (ValueError, RuntimeError):  # NaN logits: torch refuses to sample them
                _check_finite(model, self.spec.name, trial)
                raise
            model.num_timesteps -= model.n_envs  # the refused pause step: counted, not taken
            self._random = _global_random_state()
        finally:
            _set_global_random_state(caller)
        _check_finite(model, self.spec.name, trial)
        steps, success = env.finished
        return TrialOutcome(steps, steps, success,
                            info={"learned_steps": int(model.num_timesteps)})


    def evaluate(self, start: State, rng: np.random.Generator) -> TrialOutcome:
        """One episode from `start` by the policy's deterministic action (PPO's mean, DQN's
        argmax) with learning paused: nothing stored or trained, no generator drawn from
        (`rng` is unused; the evaluation protocol, `experiments.evaluation.probe`). The world
        is stepped directly, not through the env SB3 learns in."""
        world, goal = self.world, self.goal
        state = world.set_state(start)
        steps, done = 0, self._ends(state)
        while not done and steps < self.max_steps:
            action, _ = self.model.predict(self._env._observe(np.asarray(state)),
                                           deterministic=True)
            state = self._act(action)
            steps += 1
            done = self._ends(state)
        return TrialOutcome(steps, steps, world.goal_holds(state, goal))

    def _act(self, action: Any) -> State:
        """Apply the policy's `action` to the world (the goal task: an effector number)."""
        return self.world.step(int(np.asarray(action).reshape(-1)[0]))

    def _ends(self, state: State) -> bool:
        """Whether an episode ends at `state` (the goal task: where the goal holds)."""
        return self.world.goal_holds(state, self.goal)


# --- the env ----------------------------------------------------------------------------

class _TrialEnv(WorldEnv):
    """`WorldEnv` whose episodes start where the trial run says, observing the state scaled
    to [-1, 1], and which pauses when an episode has ended until the next start is given."""

    def __init__(self, world: World, *, max_episode_steps: int):
        super().__init__(world, max_episode_steps=max_episode_steps)
        self._low, self._span = _bounds(world)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(len(world.space.names),),
                                            dtype=np.float32)
        self._pending: State | None = None
        self.paused = True  # an episode has ended; no start given yet
        self.stepped_while_paused = False  # SB3 went on: time to stop learn()
        self.finished: tuple[int, bool] = (0, False)  # (steps, success) of the last episode

    def begin(self, start: State) -> None:
        """Make `start` the state the next reset places the world in."""
        self._pending = tuple(start)
        self.stepped_while_paused = False

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        if self._pending is None:  # SB3's automatic reset after an episode
            self.paused = True
            return self._observe(self.world.state), {}
        state = self.world.set_state(self._pending)
        self._pending, self.paused, self._steps = None, False, 0
        return self._observe(state), {"state": self.world.space.as_dict(state)}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self.paused:  # refused by the callback before SB3 stores it
            self.stepped_while_paused = True
            return self._observe(self.world.state), 0.0, False, False, {}
        obs, reward, terminated, truncated, info = self._advance(action)
        if terminated or truncated:
            self.finished = (self._steps, bool(terminated))
        return obs, reward, terminated, truncated, info

    def _advance(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One step of the task: `WorldEnv`'s (-1 per step, terminated at the goal), without
        its check of the action (SB3 draws it from the action space) and its `state` info
        (SB3 reads no info of ours): per step, those cost more than the world's step."""
        state, terminated, truncated = self._take(int(action))
        return self._observe(state), -1.0, terminated, truncated, {}

    def _observe(self, state: tuple) -> np.ndarray:
        scaled = 2.0 * (np.asarray(state, dtype=np.float64) - self._low) / self._span - 1.0
        return scaled.astype(np.float32)


def _bounds(world: World) -> tuple[np.ndarray, np.ndarray]:
    """The low bounds and spans by which the SB3 baselines scale `world`'s states."""
    space = world.space
    unbounded = [v.name for v in space if not (math.isfinite(v.low) and math.isfinite(v.high))]
    if unbounded:
        raise SpecError(f"the SB3 baselines scale the state by its bounds; {world.name} "
                        f"has unbounded variables {unbounded}")
    return (space.low.astype(np.float64),
            np.maximum(space.high - space.low, 1e-12).astype(np.float64))


# --- the model --------------------------------------------------------------------------

def _build_model(parts: Any, spec: SB3, env: Any, seed: int) -> Any:
    """The SB3 model of `spec` on `env` (a trial env, in `parts.TrialVecEnv`, or a VecEnv of
    our own), seeded, with a silent logger set once. The policies are SB3's MLP policies
    (`parts.QPolicy`, `parts.ActorCritic`: the same networks, walking their modules once
    instead of at every mode change and gradient clip)."""
    common = {"gamma": spec.gamma, "seed": seed, "verbose": 0, "device": "cpu",
              "policy_kwargs": {"net_arch": list(spec.hidden)}}
    if spec.learning_rate is not None:
        common["learning_rate"] = spec.learning_rate
    if not isinstance(env, parts.VecEnv):
        env = parts.TrialVecEnv(env)
    if spec.algorithm == "DQN":
        model = parts.DQN(parts.QPolicy, env, **common)
        model.exploration_schedule = _StepEpsilon(model, spec.exploration_steps,
                                                  spec.final_epsilon)
    else:
        model = parts.ResumablePPO(parts.ActorCritic, env, n_steps=spec.n_steps,
                                   batch_size=min(64, spec.n_steps),
                                   rollout_buffer_class=parts.ResumedRollouts, **common)
    model.set_logger(parts.silent_logger())
    return model


def _check_finite(model: Any, name: str, trial: int) -> None:
    """`DivergenceError` naming the first non-finite parameter of the model's networks."""
    import torch

    for param_name, param in model.policy.named_parameters():
        if not bool(torch.isfinite(param).all()):
            bad = param[~torch.isfinite(param)].flatten()[0].item()
            raise DivergenceError(name, f"network parameter {param_name}", trial, bad)


class _StepEpsilon:
    """DQN's epsilon as a function of primitive steps taken (SB3 passes its progress
    fraction, which is ignored: it assumes one `learn()` call for the whole budget)."""

    def __init__(self, model: Any, steps: int, final: float):
        self.model, self.steps, self.final = model, steps, final

    def __call__(self, _progress_remaining: float) -> float:
        done = min(1.0, self.model.num_timesteps / self.steps)
        return 1.0 + done * (self.final - 1.0)


@contextlib.contextmanager
def _unvalidated() -> Iterator[None]:
    """torch's distributions without their argument checks while SB3 learns, the
    process-wide default restored after. Each check tests a whole tensor (a policy's logits or
    means at every step, an action's support at every log-probability): about a third of the
    distribution's cost, which PPO pays once per step and per minibatch. The checks draw
    nothing and change no value, so samples and log-probabilities are the same; what they
    caught, NaN logits from diverged weights, still stops the trial (sampling from them
    raises, and `run_trial` reports the non-finite weight)."""
    from torch.distributions import Distribution

    before = Distribution._validate_args
    Distribution.set_default_validate_args(False)
    try:
        yield
    finally:
        Distribution.set_default_validate_args(before)


# --- the process-wide generators SB3 samples from ---------------------------------------

def _global_random_state() -> tuple:
    import torch

    return random.getstate(), np.random.get_state(), torch.get_rng_state()


def _set_global_random_state(state: tuple) -> None:
    import torch

    py, numpy_state, torch_state = state
    random.setstate(py)
    np.random.set_state(numpy_state)
    torch.set_rng_state(torch_state)
