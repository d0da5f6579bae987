"""`LatticePlannerAgent`: the go-to-goal planner for `Navigation`, replanning when an obstacle appears.

The means-ends planner's difference table describes discrete operators; a round robot among
boxes and discs is geometry, so this planner searches the geometry instead: shortest paths on
the pose lattice (`PoseLattice`, the same search as the world's approximate oracle) over the
obstacles present now. Like `ElementAwareAgent` it reads the world's element list
(`world.elements()`) after every step and, when the list has changed, replans from where it is
-- it reasons about the new obstacle instead of waiting to bump into it. Execution is
monitored too: a pose other than the one the plan predicted is a surprise and also replans.

Every trial starts with a plan (`plans`); `replans` counts the plans made mid-trial, and
`replanning_seconds` their search time.

When an obstacle appears on the robot, the world lets it back out (`Navigation`: a move that
touches only the shapes it overlaps and gets farther from each), and the lattice searches the
same moves, so the replan backs out to free poses and goes on to the goal. With no path at all
(the goal or the robot walled off, or the search bound exceeded) the agent applies effectors
drawn from its generator until the element list changes or the trial ends, and a failed trial
records why in its `info["failure"]`: the message of the `PlanningError` of its last failed
plan, or that the step cap ran out while a plan was being followed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from hierarl.agent import AgentFactory, GoalAgent, TrialOutcome
from hierarl.errors import PlanningError, SpecError
from hierarl.worlds.base import World
from hierarl.domains.navigation.world import Navigation
from hierarl.domains.navigation.lattice import LatticePath, PoseLattice

__all__ = ["LatticePlannerAgent", "LatticePlanner"]

_COUNTERS = ("plans", "replans", "surprises", "failed_plans", "exploration_steps")


class LatticePlannerAgent(GoalAgent):
    """A trial agent (`TrialRun`'s protocol) that plans on the pose lattice toward `goal`
    (default: the world's goal point), replanning when the element list changes."""

    def __init__(self, world: Navigation, rng: np.random.Generator, max_steps: int,
                 goal: Mapping[str, float] | None = None, cell: float | None = None):
        if not isinstance(world, Navigation):
            raise SpecError(f"the lattice planner plans for a Navigation world, got {world!r}")
        self.rng, self.max_steps, self.cell = rng, max_steps, cell
        self._set_task(world, goal)
        self.plans = self.replans = self.surprises = self.failed_plans = 0
        self.exploration_steps = 0
        self.planning_seconds = self.replanning_seconds = 0.0
        self.last_failure: PlanningError | None = None

    def retarget(self, world: Navigation, goal: Mapping[str, float] | None = None) -> list[str]:
        if not isinstance(world, Navigation):
            raise SpecError(f"the lattice planner plans for a Navigation world, got {world!r}")
        return super().retarget(world, goal)

    def plan(self, state: Sequence[float], *, replan: bool = False) -> LatticePath | None:
        """A lattice path from `state` over the obstacles present now, timed and counted."""
        t0 = time.perf_counter()
        try:
            path = PoseLattice(self.world, self.cell).search(state, self.goal)
            if path is None:
                raise PlanningError(
                    f"no lattice path from pose (x={state[8]:.3g}, y={state[9]:.3g}, heading="
                    f"{state[10]:.3g}) to {self.goal} past the {len(self.world.elements())} "
                    f"obstacles present", goal=self.goal)
        except PlanningError as error:
            path, self.last_failure = None, error
        elapsed = time.perf_counter() - t0
        self.planning_seconds += elapsed
        if path is None:
            self.failed_plans += 1
            return None
        self.plans += 1
        if replan:
            self.replans += 1
            self.replanning_seconds += elapsed
        return path

    def run_trial(self, start: tuple, trial: int) -> TrialOutcome:
        before = {name: getattr(self, name) for name in _COUNTERS}
        seconds = (self.planning_seconds, self.replanning_seconds)
        world, goal = self.world, self.goal
        state = world.set_state(start)
        elements = world.elements()
        self.last_failure = None
        path, cursor, steps = self.plan(state), 0, 0
        while steps < self.max_steps and not world.goal_holds(state, goal):
            surprised = False
            if path is None or cursor == len(path):
                state = world.step(int(self.rng.integers(len(world.effectors))))
                self.exploration_steps += 1
            else:
                state = world.step(path.effectors[cursor])
                surprised = (state[8], state[9], state[10]) != path.poses[cursor]
                self.surprises += surprised
                cursor += 1
            steps += 1
            now = world.elements()
            if (now != elements or surprised) and not world.goal_holds(state, goal):
                elements = now
                path, cursor = self.plan(state, replan=True), 0
        info = {name: getattr(self, name) - before[name] for name in _COUNTERS}
        info.update(planning_seconds=self.planning_seconds - seconds[0],
                    replanning_seconds=self.replanning_seconds - seconds[1])
        success = world.goal_holds(state, goal)
        if not success:
            info["failure"] = (str(self.last_failure) if path is None and self.last_failure
                               else f"step cap of {self.max_steps} reached following a plan")
        return TrialOutcome(steps, steps, success, info=info)


@dataclass(frozen=True)
class LatticePlanner(AgentFactory):
    """Builds a `LatticePlannerAgent` for a run (`TrialRun`'s `AgentFactory`)."""

    goal: Mapping[str, float] | None = None
    cell: float | None = None

    name = "planner:lattice"

    def supports(self, world: World) -> str | None:
        return (None if isinstance(world, Navigation) else
                "the lattice planner plans over the poses of a Navigation world")

    def __call__(self, world: Navigation, rng: np.random.Generator,
                 max_steps: int) -> LatticePlannerAgent:
        return LatticePlannerAgent(world, rng, max_steps, self.goal, self.cell)
