"""The shaping-transfer procedure: learned shaping carried to a test task, Konidaris & Barto
(2006), Figures 3, 4, 6 and 7 (`experiments/konidaris_barto_2006.toml`, `hierarl run FILE`).

A sequence of tasks, not one world learned trial after trial. Two kinds of cell:

* a *shaping run* (`ShapingCell`: a layout, a form of L, a fit, a seed index): for k = 1 ..
  max(`evaluate_after`), pick a task uniformly from a pool of `task_pool` random training tasks
  (`generate_rod_task`, `train_size`, the layout's beacons; each from its own seed stream),
  learn it from scratch with `SarsaLambda` (the paper's lambda 0.9, alpha 0.1, gamma 0.99,
  epsilon 0.01, initial values 0, +1000 at the goal) for `train_episodes` episodes, then fit L
  to the visited states' values (`LearnedShaping.fit_task`) by the run's fit. After k training
  tasks with k in `evaluate_after`, learn the test task from scratch with new states' values
  from L, frozen: its first episode's steps are the steps to first reach the goal (Figures 3
  and 6); after the last k it runs `test_episodes` episodes (Figures 4 and 7).
* a *uniform run* (`UniformCell`: a layout, an initial value, a seed index): the test task from
  scratch with every initial value `value` (the paper: 0 and 500) for `test_episodes`
  episodes, the baseline of both figures.

The fits, each a named configuration of `LearnedShaping` (reasons in `hierarl/shaping/learned.py`):
`least-squares` (default), ridge regression, on every task's pairs so far, of the learned
greedy policy's return from each visited training state from which it reaches the goal
(`greedy_values`; a task with no such state is not fitted, counted in `unfitted_tasks`),
clipped to the range of values fitted; `least-squares-unbounded`, the same unclipped (an
ablation); `konidaris-barto-2006`, the paper's words read literally: every visited state's
max-Q value, `epochs` passes of per-sample gradient descent with `step_size` from the previous
weights, unclipped.

The test task is one fixed `test_size` task (seed `test_task_seed`) for every run, as the
paper's Figure 2a is; the paper does not give its obstacles, start or rod length. `test_task`
(`TestTaskShape`) holds the generator's options for it: by default the random obstacles every
earlier measurement used (a cell then stores no `test_task`, so its id and records are those
it had before the option existed); `walls` and `gap` wall the target off behind gaps the rod
must turn to pass (`generate_rod_task`), the task of `experiments/konidaris_barto_2006_regime.toml`,
where uniform values take over 100,000 steps to first reach the goal as in the paper (why and
what else was screened: experiments/README.md).

The summary gives, per agent and k, the one-sided Mann-Whitney p-value of "steps to first reach
the goal after k training tasks are fewer than uniform 0's" (`p_below`; the paper reports
t-test p-values for the same comparison; the rank test because capped runs make the tails
heavy).

Seed streams are named (`seeds`) by the layout and seed index k, never by list positions:
pool task t is `(seed, layout, k, "training-task", t)`, chosen by `(.., "training-tasks")`,
the j-th one learned by `(.., "training", j)`, L fitted with `(.., "fit")`, the test task
after j training tasks learned by `(.., "test", j)` (j = 0: a uniform run). So every agent of
one layout and seed index meets the same training tasks and test draws (common random
numbers), and adding, removing or reordering a layout, form, fit or value leaves the other
cells' records unchanged. A cell's id is its own config: a uniform run's holds no training
field, and only the gradient fit's holds `step_size` and `epochs`.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from hierarl.activities.sarsa import SarsaLambda
from hierarl.domains.rod.world import N_BEACONS, RodPositioning, generate_rod_task, rod_walls
from hierarl.domains.spec import SpecModel as _Spec
from hierarl.errors import WorldError
from hierarl.experiments.document import Document, Table, TableCell, Text
from hierarl.experiments.procedures import CellModel, Procedure, Summary
from hierarl.experiments.seeds import SeedCount, entropy, generator
from hierarl.experiments.stats import mean_interval, p_below
from hierarl.experiments.trials import TrialRun
from hierarl.shaping.learned import LearnedShaping, greedy_values

__all__ = ["ShapingTransferSpec", "TestTaskShape", "ShapingCell", "UniformCell",
           "ShapingTransferProcedure", "SHAPING_TRANSFER"]

PositiveInt = Annotated[int, Field(ge=1)]
Layout = Literal["homing", "triangle"]
Form = Literal["linear", "quadratic"]
Fit = Literal["least-squares", "least-squares-unbounded", "konidaris-barto-2006"]


class TestTaskShape(_Spec):
    """The test task's options of `generate_rod_task` (its size and seed are the spec's
    `test_size` and `test_task_seed`). The defaults are the generator's own: random boxes,
    no walls."""

    n_obstacles: Optional[Annotated[int, Field(ge=0)]] = None  # None: test_size // 5
    walls: Annotated[int, Field(ge=0)] = 0
    gap: PositiveInt = 1


class ShapingTransferSpec(_Spec):
    """One learned-shaping transfer experiment (see the module docstring for the procedure)."""

    procedure: Literal["shaping-transfer"] = "shaping-transfer"
    name: str = "konidaris_barto_2006"
    layouts: list[Layout] = Field(default=["homing"], min_length=1)
    forms: list[Form] = Field(default=["linear"], min_length=1)
    fits: list[Fit] = Field(default=["least-squares"], min_length=1)
    train_size: Annotated[int, Field(ge=4)] = 10
    train_episodes: PositiveInt = 100
    task_pool: PositiveInt = 100
    test_size: Annotated[int, Field(ge=4)] = 40
    test_task_seed: int = 2006
    test_task: TestTaskShape = TestTaskShape()
    evaluate_after: list[PositiveInt] = Field(default=[1, 2, 3, 6], min_length=1)
    test_episodes: PositiveInt = 30
    uniform_values: list[float] = [0.0, 500.0]
    seeds: SeedCount = 20
    seed: Annotated[int, Field(ge=0)] = 0
    step_size: Annotated[float, Field(gt=0)] = 0.001
    epochs: PositiveInt = 1
    test_max_steps: PositiveInt = 3_000_000
    train_max_steps: PositiveInt = 1_000_000

    @model_validator(mode="after")
    def _sorted_unique(self) -> "ShapingTransferSpec":
        if sorted(set(self.evaluate_after)) != self.evaluate_after:
            raise ValueError(f"evaluate_after must be increasing without repeats, got "
                             f"{self.evaluate_after}")
        for field in ("layouts", "forms", "fits", "uniform_values"):
            given = getattr(self, field)
            if len(set(given)) != len(given):
                raise ValueError(f"{field} must not repeat an entry, got {given}")
        try:
            rod_walls(self.test_size, self.test_task.walls, self.test_task.gap)
        except WorldError as e:
            raise ValueError(f"test_task (walls {self.test_task.walls}, gap "
                             f"{self.test_task.gap}, test_size {self.test_size}): {e}") from None
        return self


def _agent(**fields) -> SarsaLambda:
    """The paper's learner (SarsaLambda's defaults) with the rod's +1000 at the goal."""
    return SarsaLambda(goal_reward=RodPositioning.goal_reward, **fields)


# the spec's fields each kind of cell holds (its id is its own config only)
_TEST = {"seed", "test_size", "test_task_seed", "test_task", "test_episodes", "test_max_steps"}
_TRAINING = {"train_size", "train_episodes", "task_pool", "evaluate_after", "train_max_steps"}
_GRADIENT = {"step_size", "epochs"}


@lru_cache(maxsize=4)
def _test_task(size: int, layout: str, seed: int, shape: TestTaskShape) -> RodPositioning:
    return generate_rod_task(np.random.default_rng(seed), size, layout,
                             **shape.model_dump(exclude_none=True))


class _TestRun(CellModel):
    """What both kinds of cell share: layout, test task, seed index; each names its `agent`."""

    layout: Layout
    index: int
    seed: int
    test_size: int
    test_task_seed: int
    test_task: TestTaskShape = TestTaskShape()
    test_episodes: int
    test_max_steps: int

    @property
    def label(self) -> str:
        return f"{self.layout}: {self.agent}"

    def stored_config(self) -> dict:
        """The cell's fields but its seed, and `test_task` only when it is not the default
        (so the cells of specs written before it existed keep their ids)."""
        drop = {"seed"} | ({"test_task"} if self.test_task == TestTaskShape() else set())
        return {"procedure": "shaping-transfer", **self.model_dump(mode="json", exclude=drop)}

    def _test(self, records: list[dict], agent: SarsaLambda, after: int,
              episodes: int) -> list[int | None]:
        """Learn the test task from scratch for `episodes` episodes after `after` training
        tasks, recording each episode; its steps (None: capped at `test_max_steps`)."""
        run = TrialRun(_test_task(self.test_size, self.layout, self.test_task_seed,
                                  self.test_task), agent,
                       episodes, entropy(self.seed, self.layout, self.index, "test", after),
                       max_steps=self.test_max_steps)
        steps: list[int | None] = []
        while not run.done:
            record = run.step()
            steps.append(record["steps"] if record["success"] else None)
            records.append({"after": after, "episode": len(steps) - 1, "steps": steps[-1]})
        return steps


class UniformCell(_TestRun):
    """One uniform run: the test task with every initial value `value`."""

    value: float

    @property
    def agent(self) -> str:
        return f"uniform {self.value:g}"

    def execute(self, records: list[dict], keep: bool = False) -> tuple[dict, None]:
        steps = self._test(records, _agent(initial_value=float(self.value)), 0,
                           self.test_episodes)
        return {"first_steps": {"0": steps[0]}, "curve": steps}, None


class ShapingCell(_TestRun):
    """One shaping run: training tasks, L fitted by `fit` after each, the test task shaped by L
    after each count in `evaluate_after`."""

    form: Form
    fit: Fit
    train_size: int
    train_episodes: int
    task_pool: int
    evaluate_after: list[int]
    train_max_steps: int
    step_size: Optional[float] = None  # the gradient fit's only (`_GRADIENT`)
    epochs: Optional[int] = None

    @classmethod
    def of(cls, spec: ShapingTransferSpec, layout: str, form: str, fit: str,
           index: int) -> "ShapingCell":
        own = _TEST | _TRAINING | (_GRADIENT if fit == "konidaris-barto-2006" else set())
        return cls(layout=layout, form=form, fit=fit, index=index,
                   **spec.model_dump(include=own))

    @property
    def agent(self) -> str:
        return f"learned {self.form} ({self.fit})"

    def shaping(self) -> LearnedShaping:
        """L, unfitted, as this run's fit configures it."""
        if self.fit.startswith("least-squares"):
            return LearnedShaping(N_BEACONS, self.form, bounded=self.fit == "least-squares")
        return LearnedShaping(N_BEACONS, self.form, fit="gradient", step_size=self.step_size,
                              epochs=self.epochs, bounded=False)

    def execute(self, records: list[dict], keep: bool = False) -> tuple[dict, None]:
        names = (self.seed, self.layout, self.index)
        choose, fit_rng = generator(*names, "training-tasks"), generator(*names, "fit")
        shaping, last = self.shaping(), self.evaluate_after[-1]
        first, curve, trained_on, unfitted = {}, [], [], 0
        for k in range(1, last + 1):
            t = int(choose.integers(self.task_pool))  # pool task t: the same task every time
            task = generate_rod_task(generator(*names, "training-task", t), self.train_size,
                                     self.layout)
            trained_on.append(t)
            run = TrialRun(task, _agent(), self.train_episodes,
                           entropy(*names, "training", k), max_steps=self.train_max_steps)
            while not run.done:
                run.step()
            states, values = run.agent.visited()
            if self.fit != "konidaris-barto-2006":  # the greedy policy's returns instead
                states, values = greedy_values(task, run.agent.values, states,
                                               gamma=run.agent.spec.gamma,
                                               step_reward=RodPositioning.step_reward,
                                               goal_reward=RodPositioning.goal_reward)
            if states:
                shaping.fit_task(task, states, values, fit_rng)
            else:
                unfitted += 1
            if k in self.evaluate_after:
                steps = self._test(records, _agent(initializer=shaping.initializer()), k,
                                   self.test_episodes if k == last else 1)
                first[str(k)] = steps[0]
                curve = steps
        return {"first_steps": first, "curve": curve, "weights": shaping.weights.tolist(),
                "value_range": shaping.value_range, "training_tasks": trained_on,
                "unfitted_tasks": unfitted}, None


class ShapingTransferProcedure(Procedure):
    """`ShapingTransferSpec` -> per layout, one `UniformCell` per uniform value x seed index and
    one `ShapingCell` per form x fit x seed index."""

    name = "shaping-transfer"
    spec_model = ShapingTransferSpec

    def cells(self, spec: ShapingTransferSpec) -> list[_TestRun]:
        cells: list[_TestRun] = []
        for layout in spec.layouts:
            cells += [UniformCell(layout=layout, value=v, index=k,
                                  **spec.model_dump(include=_TEST))
                      for v in spec.uniform_values for k in range(spec.seeds)]
            cells += [ShapingCell.of(spec, layout, form, fit, k) for form in spec.forms
                      for fit in spec.fits for k in range(spec.seeds)]
        return cells

    def summarize(self, spec: ShapingTransferSpec, out: Path) -> Summary:
        """Mean steps (95 % bootstrap CI over seeds) to first reach the goal per training count,
        and the per-episode curve of the last count, per layout and agent; runs that never
        reached the goal within `test_max_steps` are counted at the cap and reported. With
        uniform 0 runs, each learned agent's count also has `p_below` (module docstring)."""
        groups: dict[tuple[str, str], list[dict]] = {(c.layout, c.agent): []
                                                     for c in self.cells(spec)}
        for cell, summary in self.finished(spec, out):
            groups[cell.layout, cell.agent].append(summary)
        data: dict = {}
        for (layout, agent), runs in groups.items():
            if runs:
                data.setdefault(layout, {})[agent] = _entry(runs, spec.test_max_steps, spec.seed)
        for layout, agents in data.items():
            uniform = groups.get((layout, _BASELINE), [])
            for agent, entry in agents.items():
                if uniform and agent.startswith("learned"):
                    entry["p_below"] = _p_below(groups[layout, agent], uniform,
                                                spec.test_max_steps)
        return Summary(self.document(spec, data), data)

    def document(self, spec: ShapingTransferSpec, data: dict) -> Document:
        return _document(spec, data)


_BASELINE = "uniform 0"
"""The agent each learned agent's p-values compare with (the paper's Figures 3 and 6)."""


def _first(runs: list[dict], k: str, cap: int) -> list[float]:
    """Each run's steps to first reach the goal after `k` training tasks, a capped one at `cap`."""
    return [cap if r["first_steps"][k] is None else r["first_steps"][k] for r in runs]


def _p_below(runs: list[dict], uniform: list[dict], cap: int) -> dict[str, float]:
    """Per training count, `p_below` of these runs' first-reach steps against uniform 0's."""
    base = _first(uniform, "0", cap)
    counts = sorted({k for r in runs for k in r["first_steps"]}, key=int)
    return {k: p_below(_first(runs, k, cap), base) for k in counts}


def _entry(runs: list[dict], cap: int, seed: int) -> dict:
    """One agent's numbers over its runs, a capped episode counted at `cap`."""
    counts = sorted({k for r in runs for k in r["first_steps"]}, key=int)
    first = {}
    for k in counts:
        first[k] = {**mean_interval(_first(runs, k, cap), seed),
                    "failed": sum(r["first_steps"][k] is None for r in runs)}
    curve = np.array([[cap if s is None else s for s in r["curve"]] for r in runs], dtype=float)
    return {"first_steps": first, "curve_mean": curve.mean(axis=0).tolist(),
            "last5_mean": mean_interval(curve[:, -5:].mean(axis=1).tolist(), seed)}


def _document(spec: ShapingTransferSpec, data: dict) -> Document:
    tested = any("p_below" in s for agents in data.values() for s in agents.values())
    intro = (f"Steps to first reach the goal in the {spec.test_size}x{spec.test_size} test task "
             f"after k {spec.train_size}x{spec.train_size} training tasks (k = 0: uniform initial "
             f"values), mean over seeds [95 % bootstrap CI] and median; an episode capped at "
             f"{spec.test_max_steps:,} steps counts the cap, and as failed. Late episodes: mean "
             f"steps per episode over the last 5 of {spec.test_episodes} (after the last k)."
             + (f" p: one-sided Mann-Whitney U test of fewer steps than {_BASELINE}'s (the "
                f"paper: t-test, p < 0.01 after one task)." if tested else ""))
    table = Table(f"{spec.name}: the test task (Figures 3 and 6: steps to first reach the goal; "
                  f"4 and 7: late episodes)",
                  ["layout", "agent", "k", "seeds", "mean [95 % CI]", "median", "failed",
                   "late episodes"] + ([f"p (< {_BASELINE})"] if tested else []))
    for layout, agents in data.items():
        for agent, s in agents.items():
            last, late = list(s["first_steps"])[-1], s["last5_mean"]
            for k, f in s["first_steps"].items():
                key = f"{layout}.{agent}.{k}"
                p = s.get("p_below", {}).get(k)
                table.rows.append([
                    layout, agent, k, str(f["n"]),
                    TableCell.interval(f, ",.0f", f"{key}.mean"),
                    TableCell(f"{f['median']:,.0f}", f"{key}.median"),
                    TableCell(str(f["failed"]), f"{key}.failed"),
                    TableCell.interval(late, ",.0f", f"{layout}.{agent}.late") if k == last else ""]
                    + ([TableCell(f"{p:.2g}", f"{key}.p") if p is not None else ""]
                       if tested else []))
    return Document(spec.name, [Text("h1", spec.name), Text("p", intro), table])


SHAPING_TRANSFER = ShapingTransferProcedure()
