"""The curriculum procedure: curricula on `PlanarArm` at an equal budget of transitions
(the curriculum thesis, seed 002).

The thesis compares learning the target task directly with three curricula (increasing the
number of moving joints, decreasing the joint speed, starting closer to the target), at an
equal number of environment transitions, by periodic test episodes in the target task's
conditions. A cell is one run of one curriculum (`CurriculumCell`: the curriculum's name and
stages, the task, a seed index); `experiments/curriculum_arm.toml` and
`experiments/curriculum_push.toml` are its published specs (`hierarl run FILE`).

One run (per curriculum, per seed index):

1. The sub-tasks are the target arm with each stage's overrides (`speeds`, `locked`,
   `start_range`: the three curricula's knobs); the last stage is normally the target task
   itself (`{}`). Each stage gets an equal share, `budget // stages`, of the transitions (the
   last one the remainder); a trial that would cross its stage's share is cut at it.
2. The learner is `FlatQ` (tabular Q-learning over the 3^n combined actions, the thesis's
   "one output head per joint" flattened into one table), one Q table kept across stages.
3. Every `test_every` transitions (at the first trial boundary after it), and at the end, the
   learner is tested by the evaluation probe (`evaluation.probe`): a copy of it in the target
   task runs `test_episodes` greedy episodes with learning paused and is thrown away, so
   testing never changes what the learner knows (`test_learning = true`: the copy explores
   and learns within its episodes instead, as the learner would at that point).

Seed streams are named (`seeds`): the test starts are drawn from `(seed, k, "test-starts")`
and the learner from `(seed, k, "learner")` for seed index k, the same for every curriculum
(common random numbers), so adding, removing or reordering a curriculum leaves every other
curriculum's records unchanged.

Pushing (`push = {...}`, a `PushTask`; `experiments/curriculum_push.toml`): every sub-task is
an `ArmPush` (the same curricula's knobs, relative to its contact configuration) seen through
a `CellView` of the block's position, since FlatQ needs a discrete state; there is no oracle,
so the summary's oracle column says so.

The thesis's protocol (`experiments/curriculum_reach_thesis.toml`) is a set of options, each
defaulting to the tabular ablation above: `learner = "dqn-joints"` (`DQNJoints`, the thesis's
DQN with one head per joint; the increasing-joints curriculum unfreezes a joint's head when
its stage frees it), `start` (one fixed initial configuration, so a locked joint is held at its
*initial* angle), a stage's own `start` and `max_steps` (the closer-start curriculum's 5/20/50
steps), named rewards per curriculum (`reward`, `rewards`: `"sparse"` or `"shaped"`, with
fixed-length episodes), and tests every `test_every_episodes` training episodes. The tests'
mean undiscounted return is recorded where the learner reports one.

Summary: success rate and mean steps of the test episodes (failures counted at `max_steps`)
per test point, over seeds with 95 % bootstrap intervals, at the end of the budget and
averaged over every test point (how fast the learner got there).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from hierarl.activities import FlatQ
from hierarl.domains.arm.push import ArmPush
from hierarl.domains.arm.world import PlanarArm
from hierarl.domains.spec import SpecModel as _Spec
from hierarl.errors import SpecError, WorldError
from hierarl.experiments.document import Document, Table, TableCell, Text
from hierarl.experiments.evaluation import probe
from hierarl.experiments.procedures import CellModel, Procedure, Summary
from hierarl.baselines.dqn_joints import DQNJoints
from hierarl.experiments.seeds import SeedCount, entropy, generator
from hierarl.experiments.spec import DQNJointsSpec
from hierarl.experiments.stats import mean_interval
from hierarl.experiments.trials import TrialRun
from hierarl.worlds.cells import CellView

__all__ = ["CurriculumStage", "CurriculumSpec", "PushTask", "CurriculumCell",
           "CurriculumProcedure", "CURRICULUM", "curriculum_run"]

PositiveInt = Annotated[int, Field(ge=1)]


class CurriculumStage(_Spec):
    """One sub-task: what differs from the target task (nothing: the target task itself)."""

    speeds: Optional[list[PositiveInt]] = None
    locked: Optional[list[Annotated[int, Field(ge=0)]]] = None
    start_range: Optional[PositiveInt] = None
    start: Optional[list[int]] = None
    """A fixed initial configuration for this stage (the closer-start curriculum)."""
    max_steps: Optional[PositiveInt] = None
    """This stage's episode length (default: the spec's `max_steps`)."""


class PushTask(_Spec):
    """Pushing instead of reaching: `ArmPush` seen through a `CellView` (FlatQ needs cells).

    The arm fields of the spec are the pushing arm's (`target`, if given, is its contact
    configuration); `radius` is the success radius around `goal`.
    """

    block: list[float] = Field(default=[0.62, -0.1], min_length=2, max_length=2)
    goal: list[float] = Field(default=[0.62, 0.1], min_length=2, max_length=2)
    cells: dict[str, Annotated[list[float], Field(min_length=3, max_length=3)]] = Field(
        default={"block_x": [0.445, 0.795, 7], "block_y": [-0.175, 0.175, 7],
                 "block_angle": [-45.0, 45.0, 1]})

    def world(self, spec: "CurriculumSpec", stage: "CurriculumStage") -> CellView:
        """The pushing sub-task `stage` of `spec`, as FlatQ sees it."""
        cells = {k: (lo, hi, int(n) if float(n).is_integer() else n)  # CellView checks n
                 for k, (lo, hi, n) in self.cells.items()}
        return CellView(ArmPush(spec.links, resolution=spec.resolution, limit=spec.limit,
                                block=self.block, target=self.goal, radius=spec.radius,
                                contact=spec.target, speeds=stage.speeds,
                                locked=stage.locked or (), start_range=stage.start_range),
                        cells)


class CurriculumSpec(_Spec):
    """A curriculum comparison on one target arm (see the module docstring for the procedure)."""

    procedure: Literal["curriculum"] = "curriculum"
    name: str = "curriculum_arm"
    links: list[Annotated[float, Field(gt=0)]] = Field(default=[0.4, 0.3, 0.2], min_length=1)
    resolution: Annotated[float, Field(gt=0, le=90)] = 10.0
    limit: PositiveInt = 8
    target: Optional[list[int]] = None
    radius: Annotated[float, Field(gt=0)] = 0.05
    curricula: dict[str, list[CurriculumStage]] = Field(
        default={"none": [CurriculumStage()]}, min_length=1)
    budget: PositiveInt = 150_000
    test_every: PositiveInt = 10_000
    test_episodes: PositiveInt = 20
    max_steps: PositiveInt = 200
    initial_value: float = 0.0
    seeds: SeedCount = 10
    seed: Annotated[int, Field(ge=0)] = 0
    test_learning: bool = False
    push: Optional[PushTask] = None
    learner: Literal["flat", "dqn-joints"] = "flat"
    """The learner: tabular `FlatQ` (the ablation) or the thesis's `DQNJoints`."""
    dqn: DQNJointsSpec = DQNJointsSpec()
    """`DQNJoints`' settings (its `reward` is the curriculum's, below)."""
    start: Optional[list[int]] = None
    """One fixed initial configuration of every episode (None: drawn, `start_range`)."""
    reward: Literal["step-cost", "sparse", "shaped"] = "step-cost"
    """The reward of every curriculum not in `rewards`: FlatQ's step cost, or DQNJoints'."""
    rewards: dict[str, Literal["step-cost", "sparse", "shaped"]] = {}
    """The reward of a curriculum by name, where it differs from `reward`."""
    test_every_episodes: Optional[PositiveInt] = None
    """Test every this many training episodes instead of every `test_every` transitions."""

    def reward_of(self, curriculum: str) -> str:
        """The named reward `curriculum` is learned under."""
        return self.rewards.get(curriculum, self.reward)

    def learner_factory(self, curriculum: str) -> "FlatQ | DQNJoints":
        """The learner of one run of `curriculum`."""
        if self.learner == "flat":
            return FlatQ(initial_value=self.initial_value)
        return self.dqn.model_copy(update={"reward": self.reward_of(curriculum)}).build()

    @model_validator(mode="after")
    def _protocol(self) -> "CurriculumSpec":
        allowed = ("step-cost",) if self.learner == "flat" else ("sparse", "shaped")
        for name in [None, *self.rewards]:
            if name is not None and name not in self.curricula:
                raise ValueError(f"rewards.{name}: no such curriculum; valid curricula are "
                                 f"{sorted(self.curricula)}")
            chosen = self.reward if name is None else self.rewards[name]
            if chosen not in allowed:
                raise ValueError(f"{'reward' if name is None else 'rewards.' + name}: "
                                 f"{chosen!r} is not a reward of learner {self.learner!r}; "
                                 f"valid are {list(allowed)}")
        if self.push is not None and (self.start is not None or self.learner != "flat"):
            raise ValueError("push: the fixed start and the dqn-joints learner are for "
                             "reaching only (pushing is seen through cells, for FlatQ)")
        return self

    @model_validator(mode="after")
    def _stages(self) -> "CurriculumSpec":
        for name, stages in self.curricula.items():
            if not stages:
                raise ValueError(f"curricula.{name} has no stages; give at least the target "
                                 f"task, [{{}}]")
            if len(stages) > self.budget:
                raise ValueError(f"curricula.{name}: {len(stages)} stages cannot share a "
                                 f"budget of {self.budget} transitions")
        return self

    def target_world(self) -> "PlanarArm | CellView":
        """The target task."""
        if self.push is not None:
            return self.push.world(self, CurriculumStage())
        return PlanarArm(self.links, resolution=self.resolution, limit=self.limit,
                         target=self.target, radius=self.radius, start=self.start)

    def stage_world(self, stage: CurriculumStage) -> "PlanarArm | CellView":
        """A sub-task: the target task with the stage's overrides (`WorldError` if invalid)."""
        if self.push is not None:
            return self.push.world(self, stage)
        return PlanarArm(self.links, resolution=self.resolution, limit=self.limit,
                         target=self.target, radius=self.radius, speeds=stage.speeds,
                         locked=stage.locked or (), start_range=stage.start_range,
                         start=stage.start if stage.start is not None else (
                             self.start if stage.start_range is None else None))




def curriculum_run(spec: CurriculumSpec, curriculum: str, index: int) -> dict:
    """One run of `curriculum` (seed index `index`): its test curve and stage boundaries."""
    if curriculum not in spec.curricula:
        raise SpecError(f"curriculum {curriculum!r} is not in the spec; valid curricula are "
                        f"{sorted(spec.curricula)}")
    return CurriculumCell.of(spec, curriculum, index).execute([], False)[0]


class CurriculumCell(CellModel):
    """One run of one curriculum: the task (`spec` without its other curricula), this
    curriculum's name and stages, and the seed index."""

    task: CurriculumSpec
    curriculum: str
    index: int

    @classmethod
    def of(cls, spec: CurriculumSpec, curriculum: str, index: int) -> "CurriculumCell":
        task = spec.model_copy(update={"curricula": {curriculum: spec.curricula[curriculum]},
                                       "name": "", "seeds": 1,
                                       "reward": spec.reward_of(curriculum), "rewards": {}})
        return cls(task=task, curriculum=curriculum, index=index)

    @property
    def label(self) -> str:
        return self.curriculum

    @property
    def seed(self) -> int:
        return self.task.seed

    def stored_config(self) -> dict:
        return {"procedure": "curriculum", "task": _task_config(self.task),
                "curriculum": self.curriculum, "run": self.index}

    def execute(self, records: list[dict], keep: bool = False) -> tuple[dict, None]:
        spec, k = self.task, self.index
        stages = [spec.stage_world(s) for s in spec.curricula[self.curriculum]]
        target = spec.target_world()
        start_rng = generator(spec.seed, k, "test-starts")
        starts = [target.reset(start_rng) for _ in range(spec.test_episodes)]
        optimal = [target.min_steps(s, target.default_goal) for s in starts]
        plan = spec.curricula[self.curriculum]
        run = TrialRun(stages[0], spec.learner_factory(self.curriculum), trials=spec.budget,
                       seed=entropy(spec.seed, k, "learner"), max_steps=spec.max_steps,
                       config={"curriculum": self.curriculum})
        ties = generator(spec.seed, k, "test-ties")

        def test(stage: int) -> None:
            records.append({"transitions": used, "stage": stage, **probe(
                run.agent, target, starts, max_steps=spec.max_steps, rng=ties,
                trial=len(run.records), learn=spec.test_learning)})

        share = spec.budget // len(stages)
        every = spec.test_every_episodes or spec.test_every
        used, next_test, boundaries = 0, 0, []
        for s, world in enumerate(stages):
            if s:
                run.retarget(world)
            end = spec.budget if s == len(stages) - 1 else share * (s + 1)
            while used < end:
                if (len(run.records) if spec.test_every_episodes else used) >= next_test:
                    test(s)
                    next_test += every
                run.agent.max_steps = min(plan[s].max_steps or spec.max_steps, end - used)
                used += run.step()["steps"]
            boundaries.append(used)
        test(len(stages) - 1)
        return {"curve": list(records), "stage_ends": boundaries, "trials": len(run.records),
                "test_min_steps_mean": None if None in optimal else float(np.mean(optimal))}, None


_PROTOCOL_FIELDS = {"learner", "dqn", "start", "reward", "rewards", "test_every_episodes"}
_STAGE_FIELDS = {"start", "max_steps"}


def _task_config(task: CurriculumSpec) -> dict:
    """The task as stored (and hashed into the run id), without the thesis-protocol options
    left at their defaults: a spec written before they existed keeps its run ids, so its
    stores resume."""
    data = task.model_dump(mode="json")
    for name in _PROTOCOL_FIELDS:
        if getattr(task, name) == CurriculumSpec.model_fields[name].get_default(
                call_default_factory=True):
            del data[name]
    for stages in data["curricula"].values():
        for stage in stages:
            for name in _STAGE_FIELDS:
                if stage[name] is None:
                    del stage[name]
    return data


class CurriculumProcedure(Procedure):
    """`CurriculumSpec` -> one `CurriculumCell` per curriculum x seed index."""

    name = "curriculum"
    spec_model = CurriculumSpec

    def cells(self, spec: CurriculumSpec) -> list[CurriculumCell]:
        for name, stages in spec.curricula.items():  # a bad stage fails here, not in a worker
            for k, stage in enumerate(stages):
                try:
                    spec.stage_world(stage)
                except WorldError as error:
                    raise WorldError(f"curricula.{name}[{k}]: {error}") from error
        return [CurriculumCell.of(spec, c, k) for c in spec.curricula for k in range(spec.seeds)]

    def summarize(self, spec: CurriculumSpec, out: Path) -> Summary:
        """Per curriculum: success rate and mean test steps at the end of the budget and
        averaged over the test points (95 % bootstrap CI over seeds), and the mean curve."""
        groups: dict[str, list[dict]] = {}
        for cell, summary in self.finished(spec, out):
            groups.setdefault(cell.curriculum, []).append(summary)
        data = {name: _entry(groups[name], spec.seed) for name in spec.curricula if name in groups}
        return Summary(self.document(spec, data), data)

    def document(self, spec: CurriculumSpec, data: dict) -> Document:
        return _document(spec, data)


def _entry(runs: list[dict], seed: int) -> dict:
    entry = {}
    keys = ("success_rate", "mean_steps") + (
        ("mean_return",) if all("mean_return" in p for r in runs for p in r["curve"]) else ())
    for key in keys:
        entry[f"final_{key}"] = mean_interval([r["curve"][-1][key] for r in runs], seed)
        entry[f"average_{key}"] = mean_interval([np.mean([p[key] for p in r["curve"]])
                                                 for r in runs], seed)
    points = min(len(r["curve"]) for r in runs)
    entry["curve"] = [{"transitions": runs[0]["curve"][j]["transitions"],
                       "success_rate": float(np.mean([r["curve"][j]["success_rate"]
                                                      for r in runs])),
                       "mean_steps": float(np.mean([r["curve"][j]["mean_steps"] for r in runs]))}
                      for j in range(points)]
    optimal = [r["test_min_steps_mean"] for r in runs]
    entry["test_min_steps_mean"] = None if None in optimal else float(np.mean(optimal))
    return entry


def _document(spec: CurriculumSpec, summary: dict) -> Document:
    how = "greedy, learning paused" if not spec.test_learning else "exploring and learning"
    learner = "FlatQ" if spec.learner == "flat" else "DQNJoints (one head per joint)"
    every = (f"{spec.test_every_episodes:,} training episodes" if spec.test_every_episodes
             else f"{spec.test_every:,} transitions")
    intro = (f"{learner} on a {len(spec.links)}-link arm"
             f"{' pushing a block (ArmPush, cells of its position)' if spec.push else ''}, "
             f"{spec.budget:,} transitions per run shared equally by each curriculum's stages; "
             f"{spec.test_episodes} test episodes ({how}) in the target task every "
             f"{every} (steps capped at {spec.max_steps}, a failure "
             f"counted at the cap). Mean over seeds [95 % bootstrap CI].")
    table = Table(f"{spec.name}: test episodes in the target task",
                  ["curriculum", "seeds", "success at the end", "steps at the end",
                   "mean success over the run", "mean steps over the run", "oracle steps"])
    for name, s in summary.items():
        table.rows.append([name, str(s["final_success_rate"]["n"]),
                           TableCell.interval(s["final_success_rate"], ".2f", f"{name}.final_success_rate"),
                           TableCell.interval(s["final_mean_steps"], ".1f", f"{name}.final_mean_steps"),
                           TableCell.interval(s["average_success_rate"], ".2f", f"{name}.average_success_rate"),
                           TableCell.interval(s["average_mean_steps"], ".1f", f"{name}.average_mean_steps"),
                           "none (pushing)" if s["test_min_steps_mean"] is None
                           else f"{s['test_min_steps_mean']:.1f}"])
    blocks = [Text("h1", spec.name), Text("p", intro), table]
    if any("final_mean_return" in s for s in summary.values()):
        returns = Table(f"{spec.name}: undiscounted return of the test episodes",
                        ["curriculum", "reward", "return at the end", "mean return over the run"])
        for name, s in summary.items():
            if "final_mean_return" in s:
                returns.rows.append([name, spec.reward_of(name),
                                     TableCell.interval(s["final_mean_return"], ".3f", f"{name}.final_mean_return"),
                                     TableCell.interval(s["average_mean_return"], ".3f",
                                          f"{name}.average_mean_return")])
        blocks.append(returns)
    return Document(spec.name, blocks)


CURRICULUM = CurriculumProcedure()
