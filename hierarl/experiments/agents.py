"""Every kind of agent a trial run can measure, found by one name.

A name is a hierarchy from `hierarl.examples.AGENTS` (run by an executor under a `QSpec`), a
planner (`planner:declared`, `planner:model`, `planner:learned`), or a user's own hierarchy
builder (`package.module:function` or `file.py:function`, called with the world). All of them
run through the same `TrialRun`, on the same start states, into the same records.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from hierarl.activities import Activity, TrialOutcome
from hierarl.errors import SpecError
from hierarl.examples import AGENTS
from hierarl.planner import MODES, PlannerAgent
from hierarl.worlds.base import World

__all__ = ["PlannerFactory", "PlannerTrials", "load_agent", "agent_names"]


class PlannerTrials:
    """A `PlannerAgent` as a trial agent: every trial plans (and explores, and replans) toward
    `goal` (default: the world's default goal); its table persists across trials, as a Q
    function does. Changing the goal is assigning `goal`: nothing else needs to change."""

    def __init__(self, world: World, mode: str, rng: np.random.Generator, max_steps: int,
                 goal: Mapping[str, float] | None = None):
        goal = goal if goal is not None else getattr(world, "default_goal", None)
        if goal is None:
            raise SpecError(f"{world.name} has no default_goal for the planner to reach; "
                            f"give the planner a goal")
        self.world, self.max_steps, self.goal = world, max_steps, dict(goal)
        self.agent = PlannerAgent.for_world(world, mode, rng)

    def root_goal(self, state: tuple) -> dict[str, float]:
        return dict(self.goal)

    def run_trial(self, start: tuple, trial: int) -> TrialOutcome:
        steps, success, info = self.agent.run_trial(self.world, start, self.goal, self.max_steps)
        return TrialOutcome(steps, steps, success, info=info)


@dataclass(frozen=True)
class PlannerFactory:
    """Builds `PlannerTrials` for a run: `TrialRun(world, PlannerFactory("learned"), ...)`;
    `goal` (default: the world's default goal) is what every trial plans toward."""

    mode: str
    goal: Mapping[str, float] | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise SpecError(f"planner mode {self.mode!r} is unknown; valid modes are {list(MODES)}")

    @property
    def name(self) -> str:
        return f"planner:{self.mode}"

    def __call__(self, world: World, rng: np.random.Generator, max_steps: int) -> PlannerTrials:
        return PlannerTrials(world, self.mode, rng, max_steps, self.goal)


def agent_names() -> list[str]:
    """The built-in agent names, for help texts and error messages."""
    return sorted(AGENTS) + [f"planner:{m}" for m in MODES]


def load_agent(name: str, world: World) -> "Activity | PlannerFactory":
    """The agent `name` for `world`: a root `Activity` or a `PlannerFactory`.

    `SpecError` names the agent and the valid ones.
    """
    if name in AGENTS:
        return AGENTS[name](world)
    if name.startswith("planner:"):
        return PlannerFactory(name.split(":", 1)[1])
    if ":" not in name:
        raise SpecError(f"unknown agent {name!r}; valid agents are {agent_names()}, "
                        f"'package.module:function' or 'file.py:function'")
    return _load_builder(name)(world)


def _load_builder(name: str) -> Callable[[World], Activity]:
    where, attr = name.rsplit(":", 1)
    try:
        if where.endswith(".py"):
            if not Path(where).is_file():
                raise FileNotFoundError(f"no such file {where!r}")
            spec = importlib.util.spec_from_file_location(Path(where).stem, where)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(where)
    except (ImportError, FileNotFoundError) as exc:
        raise SpecError(f"agent {name!r}: cannot load {where!r} ({exc})") from None
    builder = getattr(module, attr, None)
    if not callable(builder):
        raise SpecError(f"agent {name!r}: {where!r} has no function {attr!r}")
    return builder
