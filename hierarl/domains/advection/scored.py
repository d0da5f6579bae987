"""`ScoredAdvection`: the flow-control thesis's standardised test environment.

The thesis (eq. 2.17) tests a trained model by comparing the action a_t it chooses with the
known optimal control a_t^opt at every step, R(a_t, t) = exp(-|a_t - a_t^opt|), and reports the
total of R over each test episode (mean over 100 episodes; Tables 3.2, 3.4 and 3.5). R is 1
at the oracle's action and falls with the distance from it; an episode's total lies in
[0, steps], so the thesis's "of about 35" is a sum over its own episode length, which it does
not state. Here a_t^opt is the world's own oracle (`Advection.cancelling_control`, the forcing
inverted and delayed), and both actions are in the thesis's units, the actuator range [-1, 1]
(the applied, saturated level divided by `max_control`; with the default `max_control` of 1
these are the world's own units).

A subclass rather than a field of `Advection`: the oracle's forcing costs about a fifth of a
step, which learning never needs, so only the copies a test runs on pay it. `trial_measure()`
adds the episode's total (`test_reward`) and its mean per step (`test_reward_per_step`) to
`Advection`'s.
"""

from __future__ import annotations

import math

import numpy as np

from hierarl.domains.advection.world import Advection
from hierarl.errors import WorldError
from hierarl.worlds.base import State

__all__ = ["ScoredAdvection", "step_test_reward"]


def step_test_reward(action: float, optimal: float) -> float:
    """The thesis's test reward of one step, exp(-|action - optimal|) (eq. 2.17): 1 at the
    optimal action, falling with the distance from it."""
    if not (math.isfinite(action) and math.isfinite(optimal)):
        raise WorldError(f"step_test_reward needs finite actions, got action={action!r}, "
                         f"optimal={optimal!r}")
    return math.exp(-abs(action - optimal))


class ScoredAdvection(Advection):
    """An `Advection` that also scores each step of an episode by `step_test_reward` against the
    cancelling control (see the module docstring); build it from a world with `of`."""

    episode_test_reward: float = 0.0
    """Sum of the test reward over the steps since the last reset (the warm-up excluded)."""

    @classmethod
    def of(cls, world: Advection) -> "ScoredAdvection":
        """A scored copy of `world`: its configuration and its current episode."""
        if not isinstance(world, Advection):
            raise WorldError(f"ScoredAdvection.of needs an Advection world, got {world!r}")
        scored = object.__new__(cls)
        scored.__dict__.update(world.__dict__)
        scored.u = world.u.copy()
        scored.episode_test_reward = 0.0
        return scored

    def _sample_start(self, rng: np.random.Generator) -> State:
        state = super()._sample_start(rng)
        self.episode_test_reward = 0.0  # the warm-up's uncontrolled steps are not the test's
        return state

    def apply(self, control: float) -> State:
        optimal = self.cancelling_control()  # the oracle's control for the step about to be taken
        state = super().apply(control)
        scale = self.max_control
        self.episode_test_reward += step_test_reward(state[-2] / scale, optimal / scale)
        return state

    def trial_measure(self) -> dict[str, float]:
        measure = super().trial_measure()
        steps = self.n - self.warmup
        measure["test_reward"] = self.episode_test_reward
        measure["test_reward_per_step"] = self.episode_test_reward / steps if steps else None
        return measure
