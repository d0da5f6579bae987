"""`PlannerAgent`: plan, execute, monitor, replan, the paper's proposed alternative to a policy.

The agent acts in a real world through `set_state` / `step` only, as the Q-learners do, and
feeds every transition it makes to its difference table (`observe`), the same stream a learner
sees. **Execution monitoring**: after each step the observed state is compared with the state
the plan predicted; a surprise has already updated the table, and the agent replans from where
it is. A changed goal is just another call: the table carries over, nothing is relearned.

**When there is no plan** (an empty or incomplete table, or a goal the table says is out of
reach) the agent explores: it applies an effector drawn from its generator and observes the
result, in runs: the effector is repeated for a run length drawn from a geometric distribution
with mean `explore_run` (temporally extended exploration, as in Dabney et al.'s epsilon-z-greedy).
A one-step random walk rarely reaches the corner of the gripper's state space where the grip
happens (median about 11,500 steps from a random start to the first grip, over 40 seeds); runs
of mean length 10 sweep a variable to its bound and back (median about 1,500). It tries to
plan again whenever the table has changed (`table.version`), since the same table gives the same
answer, and abandons the run as soon as there is a plan. Every exploration step is a primitive
step of the trial, so it counts against efficiency like any other.

**With a plan library** (`library=PlanLibrary()`, off by default) the agent asks it before
planning, from the start and after every surprise, and keeps in it every plan of its own that
it executed to the goal without a surprise (a library plan is kept already); `library_hits`
counts the plans it reused.

**Hooks for a subclass** (`PlanLearnedAgent`): `_act_unplanned` may take a step where the agent
has no plan (its induced policy), `_reached` sees each plan executed to the goal, and
`counters` names what `reach` reports per trial.

Modes (`for_world`, and the factory `Planner(mode)`): `declared` (the table the world's
domain declares, `hierarl.domains.declared_table`), `model` (derived from the world's model by probing its reachable states) and
`learned` (an empty table, learned while acting).

As a trial agent (`Planner(mode)` builds one for a `TrialRun`) every trial plans toward the
agent's goal (default: the world's default goal), and its table persists across trials as a Q
function does; `reach` is the one-shot call for any world, start and goal.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal, Mapping, Sequence

import numpy as np

from hierarl.agent import AgentFactory, GoalAgent, TrialOutcome
from hierarl.errors import PlanningError, SpecError
from hierarl.planner.library import PlanLibrary
from hierarl.planner.means_ends import MeansEnds
from hierarl.planner.plan import Plan
from hierarl.planner.region import GoalRegion
from hierarl.planner.table import DifferenceTable
from hierarl.worlds.base import Effector, State, World

__all__ = ["Planner", "PlannerAgent", "MODES"]

MODES = ("declared", "model", "learned")
"""Where a `PlannerAgent`'s table comes from."""

_COUNTERS = ("plans", "replans", "surprises", "failed_plans", "exploration_steps",
             "library_hits")


class PlannerAgent(GoalAgent):
    """A means-ends planner acting in a world with execution monitoring and replanning.

    Parameters
    ----------
    table : DifferenceTable
        The agent's model; it keeps learning from every step the agent takes.
    rng : numpy.random.Generator
        Draws exploration effectors.
    mode : str
        A label for records (`for_world` sets it).
    max_expansions : int
        The planner's bound per plan (`MeansEnds`).
    explore_run : float
        Mean length of an exploration run (1: a fresh effector every step).
    library : PlanLibrary, optional
        Plans to reuse, and where to keep the agent's plans that reached the goal.
    world, goal, max_steps : optional
        The task of its trials as a trial agent (`run_trial`): the world, the goal (default:
        the world's default goal) and the step cap.

    Counters over the agent's life: `plans`, `replans` (plans made after a surprise),
    `surprises`, `failed_plans`, `exploration_steps`, `library_hits` (plans taken from the
    library, counted in `plans` too), `planning_seconds`, `replanning_seconds` (both include
    library lookups).
    """

    def __init__(self, table: DifferenceTable, rng: np.random.Generator, *,
                 mode: str = "declared", max_expansions: int = 20_000,
                 explore_run: float = 10.0, library: PlanLibrary | None = None,
                 world: World | None = None, goal: Mapping[str, float] | None = None,
                 max_steps: int = 1000):
        if not explore_run >= 1:
            raise SpecError(f"explore_run is a mean run length and must be >= 1, got {explore_run!r}")
        self.table, self.rng, self.mode = table, rng, mode
        self.explore_run = float(explore_run)
        self._run: tuple[int, int] = (0, 0)  # (effector index, steps left in the run)
        self.planner = MeansEnds(table, max_expansions=max_expansions)
        self.library = library
        self.plans = self.replans = self.surprises = self.failed_plans = self.library_hits = 0
        self.exploration_steps = 0
        self.planning_seconds = self.replanning_seconds = 0.0
        self.last_error: PlanningError | None = None
        self._regions: dict = {}  # the last goal region, kept while world and goal stay
        self.max_steps = max_steps
        if world is not None:
            self._set_task(world, goal)

    @classmethod
    def for_world(cls, world: World, mode: Literal["declared", "model", "learned"],
                  rng: np.random.Generator, *,
                  preconditions: Literal["intersection", "tree"] = "intersection",
                  max_expansions: int = 20_000, explore_run: float = 10.0,
                  library: PlanLibrary | None = None, goal: Mapping[str, float] | None = None,
                  max_steps: int = 1000, **own) -> "PlannerAgent":
        """An agent for `world` whose table is declared, derived from the model, or empty;
        its trials (`run_trial`) reach `goal` (default: the world's default goal); `own`
        holds a subclass's own settings."""
        if mode == "declared":
            from hierarl.domains import declared_table  # the registry, not a world module

            table = declared_table(world)
        elif mode == "model":
            table = DifferenceTable.from_model(world, preconditions=preconditions)
        elif mode == "learned":
            table = DifferenceTable(world.space, [e.name for e in world.effectors],
                                    preconditions=preconditions)
        else:
            raise SpecError(f"planner mode {mode!r} is unknown; valid modes are {list(MODES)}")
        return cls(table, rng, mode=mode, max_expansions=max_expansions, explore_run=explore_run,
                   library=library, world=world, goal=goal, max_steps=max_steps, **own)

    def __repr__(self) -> str:
        return (f"PlannerAgent({self.table!r}, rng, mode={self.mode!r}, "
                f"max_expansions={self.planner.max_expansions}, explore_run={self.explore_run:g}"
                + (f", library={self.library!r})" if self.library is not None else ")"))

    def plan(self, state: Sequence[float], goal: Mapping[str, float], *,
             replan: bool = False, region: GoalRegion | None = None) -> Plan | None:
        """A plan from `state`, from the library if it has one, else from the planner (toward
        `region`, for a goal on a derived quantity); timed and counted; None (and
        `last_error`) if there is none."""
        t0 = time.perf_counter()
        plan = (self.library.lookup(state, goal, self.table)
                if self.library is not None and region is None else None)
        if plan is not None:
            self.library_hits += 1
        else:
            try:
                plan = self.planner.plan(state, goal, region)
            except PlanningError as error:
                self.failed_plans += 1
                self.last_error = error
        elapsed = time.perf_counter() - t0
        self.planning_seconds += elapsed
        if plan is not None:
            self.plans += 1
            if replan:
                self.replans += 1
                self.replanning_seconds += elapsed
        return plan

    def run_trial(self, start: Sequence[float], trial: int) -> TrialOutcome:
        """One trial of the agent's task from `start` (`reach` toward its goal)."""
        steps, success, info = self.reach(self.world, start, self.goal, self.max_steps)
        return TrialOutcome(steps, steps, success, info=info)

    def reach(self, world: World, start: Sequence[float], goal: Mapping[str, float],
              max_steps: int = 1000) -> tuple[int, bool, dict]:
        """Reach `goal` from `start` in `world`: (primitive steps, success, info).

        `info` holds this trial's counts (`plans`, `replans`, `surprises`, `failed_plans`,
        `exploration_steps`, `library_hits`), its planning and replanning time, and the first
        plan's length.
        """
        before = {name: getattr(self, name) for name in self.counters}
        seconds = (self.planning_seconds, self.replanning_seconds)
        region = self._region(world, goal)
        state = world.set_state(start)
        plan: Plan | None = None
        first_length = None
        cursor = steps = 0
        failed_at: int | None = None  # table version at which planning last failed
        surprised = False
        while steps < max_steps and not world.goal_holds(state, goal):
            if plan is None or cursor == len(plan):
                plan = None
                exploring = failed_at == self.table.version  # the table cannot plan yet
                acted = (None if surprised or exploring
                         else self._act_unplanned(world, state, goal))
                if acted is not None:
                    state, surprised = acted
                    steps += 1
                    continue
                if self.table.version != failed_at:
                    plan = self.plan(state, goal, replan=surprised, region=region)
                    cursor, surprised = 0, False
                    failed_at = None if plan is not None else self.table.version
                    if plan is not None:
                        self._run = (0, 0)
                    if plan is not None and first_length is None:
                        first_length = len(plan)
                if plan is None:
                    effector = self._explore(world)
                    post = world.step(effector.index)
                    self.table.observe(state, effector.name, post)
                    self.exploration_steps += 1
                    steps += 1
                    state = post
                    continue
            step = plan[cursor]
            cursor += 1
            post = world.step(world.effector(step.operator).index)
            steps += 1
            self.table.observe(state, step.operator, post)
            if post != step.predicted:
                self.surprises += 1
                plan, surprised = None, True
            state = post
        if plan is not None and cursor == len(plan) and world.goal_holds(state, goal):
            self._reached(plan, region)
        info = {name: getattr(self, name) - before[name] for name in self.counters}
        info.update(planning_seconds=self.planning_seconds - seconds[0],
                    replanning_seconds=self.replanning_seconds - seconds[1],
                    first_plan_length=first_length)
        return steps, world.goal_holds(state, goal), info

    counters: tuple[str, ...] = _COUNTERS
    """The lifetime counters whose per-trial differences `reach` reports in its info (a
    subclass adds its own)."""

    def _act_unplanned(self, world: World, state: State,
                       goal: Mapping[str, float]) -> tuple[State, bool] | None:
        """A chance to act without a plan where the agent has none (before it plans; never
        right after a surprise, nor while it explores because the table cannot plan): None, or (the state reached, whether the step failed
        and must be followed by a replan) after one step in `world`, observed into the
        table. The planner itself always plans."""
        return None

    def _reached(self, plan: Plan, region: GoalRegion | None) -> None:
        """`plan` was executed to its end without a surprise and the goal holds: keep it in
        the library (a library plan is kept already; a plan toward a region is not kept)."""
        if self.library is not None and region is None and plan.method != "library":
            self.library.store(plan)

    def _region(self, world: World, goal: Mapping[str, float]) -> GoalRegion | None:
        """None for a goal on the table's variables; for one on a derived quantity, the
        states where it holds (`World.goal_states`), or `PlanningError` if the world cannot
        say."""
        if all(name in self.table.space for name in goal):
            return None
        key = (world, tuple(sorted(goal.items())))
        if self._regions.get("key") == key:  # the same world and goal as last trial
            return self._regions["region"]
        states = world.goal_states(goal)
        if states is None:
            raise PlanningError(f"goal {dict(goal)} is not on the state variables "
                                f"{self.table.space.names}, and {world.name} does not "
                                f"enumerate the states where it holds (World.goal_states)",
                                goal=goal)
        region = GoalRegion(self.table.space, goal, states)
        self._regions = {"key": key, "region": region}
        return region

    def _explore(self, world: World) -> Effector:
        """The next exploration effector: the current run's, or a new run's."""
        index, left = self._run
        if left <= 0:
            index = int(self.rng.integers(len(world.effectors)))
            left = 1 if self.explore_run == 1 else int(self.rng.geometric(1 / self.explore_run))
        self._run = (index, left - 1)
        return world.effectors[index]


@dataclass(frozen=True)
class Planner(AgentFactory):
    """Builds a `PlannerAgent` for a run: `TrialRun(world, Planner("learned"), trials, seed)`;
    `goal` (default: the world's default goal) is what every trial plans toward."""

    mode: Literal[MODES] = "learned"
    goal: Mapping[str, float] | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise SpecError(f"planner mode {self.mode!r} is unknown; valid modes are {list(MODES)}")

    @property
    def name(self) -> str:
        return f"planner:{self.mode}"

    def supports(self, world: World) -> str | None:
        continuous = [v.name for v in world.space if not v.discrete]
        if continuous:  # a table predicts exact successors, which a continuous world lacks
            return (f"the means-ends planner's difference table is over discrete variables; "
                    f"{world.name} has continuous variables {continuous}")
        if self.goal is None and world.default_goal is None:
            return "it has no default_goal to plan toward; give the planner a goal"
        if self.mode == "declared":
            from hierarl.domains import declared_tables

            if world.name not in declared_tables():
                return (f"it declares no difference table; worlds with one are "
                        f"{sorted(declared_tables())} (or use mode 'model' or 'learned')")
        elif self.mode == "model" and world.start_states() is None:
            return (f"mode 'model' derives the table from the states reachable from the "
                    f"world's start_states(), which {world.name} does not enumerate")
        return None

    def __call__(self, world: World, rng: np.random.Generator, max_steps: int) -> PlannerAgent:
        return PlannerAgent.for_world(world, self.mode, rng, goal=self.goal, max_steps=max_steps)
