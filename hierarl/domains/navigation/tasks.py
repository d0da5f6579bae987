"""The navigation tasks of Peterson, Owens & Carroll (2001) as continuing Q-learning runs.

Both tasks are on the same `Navigation` world and operators, only the reward differs -- the
setting in which they study shaping:

* **wall avoidance**: -1 on a collision (a blocked move), else 0;
* **wall following**: +1 when the left or the right sonar sees a wall within 35 % of its range,
  -1 on a collision (which takes precedence), else 0.

The learner sees what the paper's saw: the 8 sonar readings, through a CMAC of 10 layers x 3
bins per input (`TileCoder.layout("peterson-2001")`), one per action, updated by one-step
Q-learning at every step of one long run (no episodes: the robot keeps moving). `run_task`
records, per block of steps, the share of steps spent wall following and the collisions --
the quantity of the paper's Figures 1, 2, 6 and 7.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from hierarl.activities.exploration import EpsilonGreedy, Exploration
from hierarl.activities.learner import ActivityLearner, QSpec
from hierarl.approximators import TileCoder
from hierarl.errors import SpecError
from hierarl.worlds.base import State
from hierarl.domains.navigation.world import N_SONARS, Navigation

__all__ = ["NavigationTask", "WALL_AVOIDANCE", "WALL_FOLLOWING", "TASKS", "is_wall_following",
           "navigation_spec", "navigation_learner", "TaskRecord", "run_task"]

_LEFT, _RIGHT, _BUMPED = 2, 6, N_SONARS + 3


def is_wall_following(state: State, threshold: float = 0.35) -> bool:
    """True when the left or right sonar reads a wall within `threshold` of its range and the
    last move was not blocked."""
    return not state[_BUMPED] and (state[_LEFT] <= threshold or state[_RIGHT] <= threshold)


@dataclass(frozen=True)
class NavigationTask:
    """A reward over the state after a step: `reward(state)`."""

    name: str
    reward: Callable[[State], float]


def _avoidance(state: State) -> float:
    return -1.0 if state[_BUMPED] else 0.0


def _following(state: State) -> float:
    return -1.0 if state[_BUMPED] else (1.0 if is_wall_following(state) else 0.0)


WALL_AVOIDANCE = NavigationTask("wall-avoidance", _avoidance)
WALL_FOLLOWING = NavigationTask("wall-following", _following)
TASKS = {t.name: t for t in (WALL_AVOIDANCE, WALL_FOLLOWING)}
"""The tasks by name."""


def navigation_spec(alpha: float = 0.2, gamma: float = 0.9,
                    exploration: Exploration = EpsilonGreedy(0.05)) -> QSpec:
    """The Q-learning spec of both tasks: the paper's CMAC over the sonars (inputs in [0, 1]);
    alpha, gamma and the exploration are not given in the paper and are ours."""
    return QSpec(approximator=TileCoder.layout("peterson-2001"), alpha=alpha, gamma=gamma,
                 exploration=exploration, operators="all")


def navigation_learner(world: Navigation, spec: QSpec | None = None,
                       name: str = "navigate") -> ActivityLearner:
    """A fresh learner over the sonar readings with one approximator per effector."""
    return ActivityLearner(name, [e.name for e in world.effectors], N_SONARS,
                           spec or navigation_spec())


@dataclass
class TaskRecord:
    """Per block of `block` steps: the share of steps wall following, the collisions, and the
    mean reward of the task that was learned."""

    block: int
    following: list[float]
    collisions: list[int]
    reward: list[float]

    def steps_to(self, criterion: float, window: int = 1) -> int | None:
        """Steps until the first `window` consecutive blocks whose wall-following share is at
        least `criterion` have been completed (None: never within the run)."""
        run = 0
        for i, share in enumerate(self.following):
            run = run + 1 if share >= criterion else 0
            if run == window:
                return (i + 1) * self.block
        return None


def run_task(world: Navigation, task: NavigationTask, learner: ActivityLearner, steps: int,
             rng: np.random.Generator, *, block: int = 1000) -> TaskRecord:
    """Learn `task` online for `steps` steps from a start pose drawn from `rng`."""
    for name, v in (("steps", steps), ("block", block)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise SpecError(f"run_task {name}: got {v!r}; valid values are integers >= 1")
    if steps % block:
        raise SpecError(f"run_task steps={steps} must be a multiple of block={block}")
    record = TaskRecord(block, [], [], [])
    reward_of, values, select, update = task.reward, learner.values, learner.select, \
        learner.update
    state = world.reset(rng)
    x = np.array(state[:N_SONARS])
    following = collisions = 0
    total = 0.0
    for t in range(steps):
        q = values(x)
        a = select(q, rng, t)
        state = world.step(a)
        r = reward_of(state)
        x_next = np.array(state[:N_SONARS])
        update(x, a, q[a], r, x_next, 1, False, t)
        x = x_next
        following += is_wall_following(state)
        collisions += state[_BUMPED]
        total += r
        if (t + 1) % block == 0:
            record.following.append(following / block)
            record.collisions.append(int(collisions))
            record.reward.append(total / block)
            following = collisions = 0
            total = 0.0
    return record
