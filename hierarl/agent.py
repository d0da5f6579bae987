"""The agent contract: what a trial run needs of anything that acts in a world.

Every method hierarl measures -- a hierarchy of Q-learners, a flat Q or Sarsa(lambda) table,
the means-ends planner, the navigation lattice planner, the advection controller, a
Stable-Baselines3 network -- is an `AgentFactory`, and what it builds for one run is an
`Agent`. A `TrialRun` knows only these two protocols, so every method runs on the same start
states, into the same records, through one code path.

Naming rule: a factory is named for its method (`FlatQ`, `SarsaLambda`, `Planner`, `SB3`,
`SB3Flow`, `LatticePlanner`, `CancellingController`, `HierarchicalQ`) and holds the method's
settings; what it makes for a run is its agent (`FlatQAgent`, `PlannerAgent`, `SB3Agent`, ...;
a hierarchy's agents are its executors, `PersistentExecutor` and `StepwiseExecutor`, the
paper's two control designs).

Before a factory builds anything it is asked whether it `supports` the world, after Unified
Planning's `supports(problem.kind)` check before solving: the answer is None, or the reason it
cannot run there ("FlatQ needs a discrete state space; ..."), which a command reports before
the first trial instead of failing inside it.

This module sits above `worlds/` and below `activities/`: it names no learner or planner.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Mapping, Protocol, runtime_checkable

import numpy as np

from hierarl.errors import SpecError
from hierarl.state import Maximize, Minimize

if TYPE_CHECKING:
    from hierarl.worlds.base import GoalValues, State, World

__all__ = ["TrialOutcome", "Agent", "AgentFactory", "Trained", "GoalAgent", "goal_values",
           "require_support"]


@dataclass
class TrialOutcome:
    """What one trial did: primitive steps, decisions, whether the root goal was reached, how
    often each activity was invoked, and agent-specific counts (`info`, e.g. replans)."""

    steps: int
    decisions: int
    success: bool
    invocations: dict[str, int] = field(default_factory=dict)
    info: dict = field(default_factory=dict)


@runtime_checkable
class Agent(Protocol):
    """One method's learner (or planner) for one run, kept across its trials.

    `max_steps` is the primitive-step cap of a trial (a capped trial is a failure);
    `root_goal(start)` the goal a trial from `start` is measured against (what the world's
    oracle is asked about); `run_trial(start, trial)` one trial from `start`, learning as it
    goes; `retarget(world, goal)` changes the task from the next trial on (the adaptation
    experiments) and returns the names of what carried over (["everything"] for an agent that
    keeps all it learned).
    """

    max_steps: int

    def root_goal(self, state: "State") -> dict[str, float]: ...

    def run_trial(self, start: "State", trial: int) -> TrialOutcome: ...

    def retarget(self, world: "World", goal: "Mapping[str, object] | None" = None) -> list[str]: ...


@runtime_checkable
class AgentFactory(Protocol):
    """Builds an `Agent` for one run: `factory(world, rng, max_steps)`.

    `name` labels run configs; `supports(world)` is None where the method can run on `world`,
    else the reason it cannot; `describe(agent)` is what a run's config records of the agent
    it built. The factory holds settings only (it is immutable and cheap to pickle);
    everything learned lives in the agent it builds, which draws every random choice from the
    generator it is given.

    A factory class may subclass this protocol to inherit the defaults of `supports` (every
    world) and `describe` (the name).
    """

    @property
    def name(self) -> str: ...

    def supports(self, world: "World") -> str | None:
        return None

    def describe(self, agent: Agent) -> dict:
        return {"agent": self.name}

    def __call__(self, world: "World", rng: np.random.Generator, max_steps: int) -> Agent: ...


@dataclass(frozen=True)
class Trained(AgentFactory):
    """An agent that has already learned, as a factory that hands it over: more trials of the
    same agent in a new run (a test phase after training, with its own start states). The
    run's world is the agent's own (`retarget` it first to test on another)."""

    agent: Agent
    name: str = "trained"

    def __call__(self, world: "World", rng: np.random.Generator, max_steps: int) -> Agent:
        return self.agent


def require_support(factory: AgentFactory, world: "World") -> None:
    """Raise `SpecError` with the factory's own reason where it does not support `world`."""
    reason = factory.supports(world)
    if reason is not None:
        raise SpecError(f"agent {factory.name!r} cannot run on {world.name}: {reason}")


def goal_values(world: "World", goal: "Mapping[str, object] | None") -> dict[str, float]:
    """`goal` as plain numbers for `world` (`Maximize` / `Minimize` as the variable's bound; a
    goal on a quantity the world derives, such as an arm's target point, as given), or the
    world's `default_goal` where `goal` is None; `SpecError` where there is neither."""
    if goal is None:
        if world.default_goal is None:
            raise SpecError(f"{world.name} has no default_goal; give the agent a goal")
        return dict(world.default_goal)
    values = {}
    for name, target in goal.items():
        if name in world.space:
            var = world.space[name]
            target = var.high if target is Maximize else var.low if target is Minimize else target
        values[name] = float(target)
    return values


class GoalAgent:
    """Base of the agents that pursue one goal on the world, fixed across trials (every agent
    but a hierarchy, whose goal is its root activity's): `world` and `goal`, `root_goal`, and
    a `retarget` that keeps everything the agent learned and changes only the task."""

    world: "World"
    goal: "GoalValues"

    def _set_task(self, world: "World", goal: "Mapping[str, object] | None") -> None:
        self.world, self.goal = world, goal_values(world, goal)

    def root_goal(self, state: "State") -> dict[str, float]:
        return dict(self.goal)

    def retarget(self, world: "World", goal: "Mapping[str, object] | None" = None) -> list[str]:
        # the new task's goal as numbers, the world's default goal included
        self._set_task(world, goal if goal is not None else goal_values(world, None))
        return ["everything"]
