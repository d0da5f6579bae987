"""Curricula on `PlanarArm` at an equal budget of transitions (the curriculum thesis, seed 002).

The thesis compares learning the target task directly with three curricula (increasing the
number of moving joints, decreasing the joint speed, starting closer to the target), at an
equal number of environment transitions, by periodic test episodes in the target task's
conditions. A curriculum is a sequence of tasks, not one world learned trial after trial, so it
does not fit `ExperimentSpec`: this module is its runner, driven by a `CurriculumSpec` in TOML
(`experiments/curriculum_arm.toml`) and the CLI (`hierarl curriculum SPEC --out DIR`). It
reuses the trial runner (one `TrialRun` per run, moved from sub-task to sub-task by
`TrialRun.retarget`, so the learner keeps everything it learned), the run store (one file per
run, resumable), joblib for runs in parallel, and the bootstrap intervals of `stats`.

One run (per curriculum, per run index):

1. The sub-tasks are the target arm with each stage's overrides (`speeds`, `locked`,
   `start_range`: the three curricula's knobs); the last stage is normally the target task
   itself (`{}`). Each stage gets an equal share, `budget // stages`, of the transitions (the
   last one the remainder); a trial that would cross its stage's share is cut at it.
2. The learner is `FlatQ` (tabular Q-learning over the 3^n combined actions, the thesis's
   "one output head per joint" flattened into one table), one Q table kept across stages.
3. Every `test_every` transitions (at the first trial boundary after it), and at the end, the
   learner is tested: a copy of it, retargeted to the target task, runs `test_episodes`
   episodes from fixed test starts, and is thrown away, so testing never changes what the
   learner knows. The copy acts as the learner would at that point (its current exploration
   rate, learning within the episode), the nearest a trial agent has to a greedy test.
   The test starts are drawn once per run index from `[seed, run]`, so every curriculum is
   tested on the same starts (common random numbers); the learner's own generator is
   `[seed, run, 1 + curriculum position]`.

Pushing (`push = {...}`, a `PushTask`; `experiments/curriculum_push.toml`): every sub-task is
an `ArmPush` (the same curricula's knobs, relative to its contact configuration) seen through
a `CellView` of the block's position, since FlatQ needs a discrete state; there is no oracle,
so the summary's oracle column says so.

Results: success rate and mean steps of the test episodes (failures counted at `max_steps`)
per test point, summarised over runs with 95 % bootstrap intervals, at the end of the budget
and averaged over every test point (how fast the learner got there).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
from joblib import Parallel, delayed
from pydantic import Field, model_validator

from hierarl.activities import FlatQ
from hierarl.errors import SpecError
from hierarl.experiments.rundir import write_atomic, writer_lock
from hierarl.experiments.spec import _Spec
from hierarl.experiments.stats import mean_interval
from hierarl.experiments.store import RunStore, RunWriter, run_id
from hierarl.experiments.trials import TrialRun
from hierarl.domains.arm.world import PlanarArm
from hierarl.domains.arm.push import ArmPush
from hierarl.worlds.cells import CellView

__all__ = ["CurriculumStage", "CurriculumSpec", "run_curriculum", "curriculum_run",
           "summarize_curriculum", "PushTask"]

PositiveInt = Annotated[int, Field(ge=1)]


class CurriculumStage(_Spec):
    """One sub-task: what differs from the target task (nothing: the target task itself)."""

    speeds: Optional[list[PositiveInt]] = None
    locked: Optional[list[Annotated[int, Field(ge=0)]]] = None
    start_range: Optional[PositiveInt] = None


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
    runs: PositiveInt = 10
    seed: int = 0
    push: Optional[PushTask] = None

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
                         target=self.target, radius=self.radius)

    def stage_world(self, stage: CurriculumStage) -> "PlanarArm | CellView":
        """A sub-task: the target task with the stage's overrides (`WorldError` if invalid)."""
        if self.push is not None:
            return self.push.world(self, stage)
        return PlanarArm(self.links, resolution=self.resolution, limit=self.limit,
                         target=self.target, radius=self.radius, speeds=stage.speeds,
                         locked=stage.locked or (), start_range=stage.start_range)


def _test(run: TrialRun, target: PlanarArm, starts: list[tuple], max_steps: int) -> dict:
    """Test episodes by a throw-away copy of the run's learner in the target task."""
    probe = copy.deepcopy(run, memo={id(run.records): []})  # the records are not needed
    probe.retarget(copy.deepcopy(target))
    agent = probe.agent
    agent.max_steps = max_steps
    trial = len(run.records)
    steps, successes = [], 0
    for start in starts:
        outcome = agent.run_trial(start, trial)
        successes += outcome.success
        steps.append(outcome.steps if outcome.success else max_steps)
    return {"success_rate": successes / len(starts), "mean_steps": float(np.mean(steps))}


def curriculum_run(spec: CurriculumSpec, curriculum: str, index: int) -> dict:
    """One run of `curriculum` (run number `index`): its test curve and stage boundaries."""
    if curriculum not in spec.curricula:
        raise SpecError(f"curriculum {curriculum!r} is not in the spec; valid curricula are "
                        f"{sorted(spec.curricula)}")
    stages = [spec.stage_world(s) for s in spec.curricula[curriculum]]
    target = spec.target_world()
    position = list(spec.curricula).index(curriculum)
    start_rng = np.random.default_rng([spec.seed, index])
    starts = [target.reset(start_rng) for _ in range(spec.test_episodes)]
    optimal = [target.min_steps(s, target.default_goal) for s in starts]
    run = TrialRun(stages[0], FlatQ(initial_value=spec.initial_value), trials=spec.budget, seed=[spec.seed, index, 1 + position],
                   max_steps=spec.max_steps, config={"curriculum": curriculum})
    share = spec.budget // len(stages)
    used, next_test, curve, boundaries = 0, 0, [], []
    for k, world in enumerate(stages):
        if k:
            run.retarget(world)
        end = spec.budget if k == len(stages) - 1 else share * (k + 1)
        while used < end:
            if used >= next_test:
                curve.append({"transitions": used, "stage": k,
                              **_test(run, target, starts, spec.max_steps)})
                next_test += spec.test_every
            run.agent.max_steps = min(spec.max_steps, end - used)
            used += run.step()["steps"]
        boundaries.append(used)
    curve.append({"transitions": used, "stage": len(stages) - 1,
                  **_test(run, target, starts, spec.max_steps)})
    return {"curve": curve, "stage_ends": boundaries, "trials": len(run.records),
            "test_min_steps_mean": None if None in optimal else float(np.mean(optimal))}


def _execute(spec: CurriculumSpec, store_dir: str, curriculum: str, index: int) -> None:
    config = {"experiment": spec.model_dump(), "curriculum": curriculum, "run": index}
    with RunWriter(store_dir, run_id(config, spec.seed), config, spec.seed) as writer:
        result = curriculum_run(spec, curriculum, index)
        writer.write_trials(result["curve"])
        writer.finish(result)


def run_curriculum(spec: CurriculumSpec, out: "str | Path", *, n_jobs: int = 2,
                   resume: bool = True) -> dict:
    """Run every run of `spec` not already complete in the store `out`, then summarise."""
    for stages in spec.curricula.values():  # a bad stage fails here, not in a worker
        for stage in stages:
            spec.stage_world(stage)
    out = Path(out)
    with writer_lock(out, "hierarl curriculum"):  # one writer per store
        store = RunStore(out)
        todo = [(c, i) for c in spec.curricula for i in range(spec.runs)
                if not (resume and store.complete(run_id(
                    {"experiment": spec.model_dump(), "curriculum": c, "run": i}, spec.seed)))]
        Parallel(n_jobs=n_jobs, backend="loky")(
            delayed(_execute)(spec, str(out), c, i) for c, i in todo)
        summary = summarize_curriculum(spec, out)
        write_atomic(out / "summary.json", json.dumps(summary, indent=1))
        write_atomic(out / "summary.md", _markdown(spec, summary))
        return summary


def summarize_curriculum(spec: CurriculumSpec, out: "str | Path") -> dict:
    """Per curriculum: success rate and mean test steps at the end of the budget and averaged
    over the test points (95 % bootstrap CI over runs), and the mean curve."""
    groups: dict[str, list[dict]] = {}
    for record in RunStore(out).results():
        if record.status == "complete" and record.config.get("experiment") == spec.model_dump():
            groups.setdefault(record.config["curriculum"], []).append(record.summary)
    if not groups:
        raise SpecError(f"no complete run of {spec.name!r} in {out}")
    summary = {}
    for name in spec.curricula:
        runs = groups.get(name, [])
        if not runs:
            continue
        entry = {}
        for key in ("success_rate", "mean_steps"):
            entry[f"final_{key}"] = mean_interval([r["curve"][-1][key] for r in runs], spec.seed)
            entry[f"average_{key}"] = mean_interval([np.mean([p[key] for p in r["curve"]])
                                                for r in runs], spec.seed)
        points = min(len(r["curve"]) for r in runs)
        entry["curve"] = [{"transitions": runs[0]["curve"][j]["transitions"],
                           "success_rate": float(np.mean([r["curve"][j]["success_rate"]
                                                          for r in runs])),
                           "mean_steps": float(np.mean([r["curve"][j]["mean_steps"]
                                                        for r in runs]))}
                          for j in range(points)]
        optimal = [r["test_min_steps_mean"] for r in runs]
        entry["test_min_steps_mean"] = None if None in optimal else float(np.mean(optimal))
        summary[name] = entry
    return summary


def _markdown(spec: CurriculumSpec, summary: dict) -> str:
    def cell(i: dict, fmt: str) -> str:
        return f"{i['mean']:{fmt}} [{i['low']:{fmt}}, {i['high']:{fmt}}]"

    lines = [f"# {spec.name}", "",
             f"FlatQ on a {len(spec.links)}-link arm"
             f"{' pushing a block (ArmPush, cells of its position)' if spec.push else ''}, "
             f"{spec.budget:,} transitions per run "
             f"shared equally by each curriculum's stages; {spec.test_episodes} test episodes "
             f"in the target task every {spec.test_every:,} transitions (steps capped at "
             f"{spec.max_steps}, a failure counted at the cap). Mean over runs [95 % bootstrap "
             f"CI].", "",
             "| curriculum | runs | success at the end | steps at the end | mean success over "
             "the run | mean steps over the run | oracle steps |",
             "|---|---|---|---|---|---|---|"]
    for name, s in summary.items():
        lines.append(f"| {name} | {s['final_success_rate']['n']} | "
                     f"{cell(s['final_success_rate'], '.2f')} | {cell(s['final_mean_steps'], '.1f')} | "
                     f"{cell(s['average_success_rate'], '.2f')} | "
                     f"{cell(s['average_mean_steps'], '.1f')} | "
                     + ("none (pushing)" if s["test_min_steps_mean"] is None
                        else f"{s['test_min_steps_mean']:.1f}") + " |")
    return "\n".join(lines) + "\n"
