"""The learned-shaping transfer experiment of Konidaris & Barto (2006), Figures 3, 4, 6 and 7.

The experiment is a sequence of tasks, not one world learned trial after trial, so it does not
fit `ExperimentSpec` (one world, one agent, trials): this module is its runner, driven by a
`ShapingTransferSpec` in TOML (`experiments/konidaris_barto_2006.toml`) and the CLI
(`hierarl shaping SPEC --out DIR`). It reuses the run store (one run file per run, resumable),
the trial runner (`TrialRun` for every task), joblib for the runs in parallel, and the
bootstrap intervals of `hierarl.experiments.stats`.

One *shaping run* (per layout, per form of `L`, per fit, per run index):

1. Draw a pool of `task_pool` training tasks (`generate_rod_task`, `train_size`, the layout's
   beacons) from the run's generator; each task is generated when first chosen.
2. For k = 1 .. max(`evaluate_after`): pick a pool task uniformly, learn it from scratch with
   `SarsaLambda` (the paper's lambda 0.9, alpha 0.1, gamma 0.99, epsilon 0.01, uniform initial
   values 0, +1000 at the goal) for `train_episodes` episodes, then fit `L` to the visited
   states' values (`LearnedShaping.fit_task`) by each fit in `fits` (below). After k
   training tasks with k in
   `evaluate_after`, learn the test task from scratch with new states' values from `L`, frozen:
   the steps of its first episode are the steps to first reach the goal (Figures 3 and 6).
   After the last k the test task runs `test_episodes` episodes (Figures 4 and 7).
3. *Uniform runs*: the test task from scratch with every value `v` in `uniform_values`
   (the paper: 0 and 500), `test_episodes` episodes, the baseline of both figures.

The fits (`fits`), each a named configuration of `LearnedShaping` (reasons in
`hierarl/shaping/learned.py`):

* `least-squares` (default): ridge regression, on every task's pairs so far, of the learned
  greedy policy's return from each visited state of the training task from which that policy
  reaches the goal (`greedy_values`; a task with no such state is not fitted, and counted as
  `unfitted_tasks`), predictions clipped to the range of the values fitted.
* `least-squares-unbounded`: the same without the clip (an ablation).
* `konidaris-barto-2006`: the paper's words read literally: every visited state's max-Q value,
  `epochs` (default 1) passes of per-sample gradient descent with `step_size` (0.001) from the
  previous weights, unclipped.

The test task is one fixed `test_size` task (seed `test_task_seed`), the same for every run,
as the paper's Figure 2a is. The paper's text does not give its obstacles, start or rod
length; no reading of them we measured brings uniform initial values near the paper's
"over 100,000" steps (6 runs each on 40 x 40 tasks with 8, 16 or 24 obstacles, rods of 3 or
5 units, the generator's start or the pose farthest from the target: means of 9,000 to
47,000), so the generator is unchanged and the ratio to uniform values, not the step count,
is what is compared with the paper. Every random choice of a run comes from
`SeedSequence([seed, layout, form, fit, run])` (uniform runs: `[seed, layout, 100 + value
index, run]`), so results do not depend on the number of workers or the order runs finish in.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from joblib import Parallel, delayed
from pydantic import Field, model_validator

from hierarl.activities.sarsa import SarsaLambda
from hierarl.errors import SpecError
from hierarl.experiments.rundir import write_atomic, writer_lock
from hierarl.experiments.spec import _Spec
from hierarl.experiments.stats import mean_interval
from hierarl.experiments.store import RunStore, RunWriter, run_id
from hierarl.experiments.trials import TrialRun
from hierarl.shaping.learned import LearnedShaping, greedy_values
from hierarl.domains.rod.world import N_BEACONS, RodPositioning, generate_rod_task

__all__ = ["ShapingTransferSpec", "run_shaping_transfer", "summarize_shaping_transfer"]

PositiveInt = Annotated[int, Field(ge=1)]
Fit = Literal["least-squares", "least-squares-unbounded", "konidaris-barto-2006"]


class ShapingTransferSpec(_Spec):
    """One learned-shaping transfer experiment (see the module docstring for the procedure)."""

    name: str = "konidaris_barto_2006"
    layouts: list[Literal["homing", "triangle"]] = Field(default=["homing"], min_length=1)
    forms: list[Literal["linear", "quadratic"]] = Field(default=["linear"], min_length=1)
    fits: list[Fit] = Field(default=["least-squares"], min_length=1)
    train_size: Annotated[int, Field(ge=4)] = 10
    train_episodes: PositiveInt = 100
    task_pool: PositiveInt = 100
    test_size: Annotated[int, Field(ge=4)] = 40
    test_task_seed: int = 2006
    evaluate_after: list[PositiveInt] = Field(default=[1, 2, 3, 6], min_length=1)
    test_episodes: PositiveInt = 30
    uniform_values: list[float] = [0.0, 500.0]
    runs: PositiveInt = 20
    seed: int = 0
    step_size: Annotated[float, Field(gt=0)] = 0.001
    epochs: PositiveInt = 1
    test_max_steps: PositiveInt = 3_000_000
    train_max_steps: PositiveInt = 1_000_000

    @model_validator(mode="after")
    def _sorted_unique(self) -> "ShapingTransferSpec":
        if sorted(set(self.evaluate_after)) != self.evaluate_after:
            raise ValueError(f"evaluate_after must be increasing without repeats, got "
                             f"{self.evaluate_after}")
        return self


def _agent(**fields) -> SarsaLambda:
    """The paper's learner (SarsaLambda's defaults) with the rod's +1000 at the goal."""
    return SarsaLambda(goal_reward=RodPositioning.goal_reward, **fields)


@lru_cache(maxsize=4)
def _test_task(size: int, layout: str, seed: int) -> RodPositioning:
    return generate_rod_task(np.random.default_rng(seed), size, layout)


def _episodes(world: RodPositioning, agent: SarsaLambda, episodes: int, seed: list[int],
              max_steps: int) -> TrialRun:
    run = TrialRun(world, agent, episodes, seed, max_steps=max_steps)
    while not run.done:
        run.step()
    return run


def _shaping(spec: ShapingTransferSpec, form: str, fit: str) -> LearnedShaping:
    if fit.startswith("least-squares"):
        return LearnedShaping(N_BEACONS, form, bounded=fit == "least-squares")
    return LearnedShaping(N_BEACONS, form, fit="gradient", step_size=spec.step_size,
                          epochs=spec.epochs, bounded=False)


def _training_pairs(task: RodPositioning, run: TrialRun, fit: str) -> tuple[list, np.ndarray]:
    """The states and values `fit` regresses (see the module docstring)."""
    states, values = run.agent.visited()
    if fit == "konidaris-barto-2006":
        return states, values
    agent = run.agent.spec
    return greedy_values(task, run.agent.values, states, gamma=agent.gamma,
                         step_reward=RodPositioning.step_reward,
                         goal_reward=RodPositioning.goal_reward)


def _shaping_run(spec: ShapingTransferSpec, layout: str, form: str, fit: str, index: int) -> dict:
    li, fi, ti = spec.layouts.index(layout), spec.forms.index(form), spec.fits.index(fit)
    seed = [spec.seed, li, fi, ti, index]
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    pool_seeds = np.random.SeedSequence(seed + [1]).spawn(spec.task_pool)
    pool: dict[int, RodPositioning] = {}
    test = _test_task(spec.test_size, layout, spec.test_task_seed)
    shaping = _shaping(spec, form, fit)
    first, curve, trained_on, unfitted = {}, [], [], 0
    for k in range(1, spec.evaluate_after[-1] + 1):
        t = int(rng.integers(spec.task_pool))
        if t not in pool:
            pool[t] = generate_rod_task(np.random.default_rng(pool_seeds[t]), spec.train_size,
                                        layout)
        task = pool[t]
        trained_on.append(t)
        run = _episodes(task, _agent(), spec.train_episodes, seed + [2, k],
                        spec.train_max_steps)
        states, values = _training_pairs(task, run, fit)
        if states:
            shaping.fit_task(task, states, values, rng)
        else:
            unfitted += 1
        if k in spec.evaluate_after:
            episodes = spec.test_episodes if k == spec.evaluate_after[-1] else 1
            trial = _episodes(test, _agent(initializer=shaping.initializer()), episodes,
                              seed + [3, k], spec.test_max_steps)
            steps = [r["steps"] if r["success"] else None for r in trial.records]
            first[str(k)] = steps[0]
            if k == spec.evaluate_after[-1]:
                curve = steps
    return {"first_steps": first, "curve": curve, "weights": shaping.weights.tolist(),
            "value_range": shaping.value_range, "training_tasks": trained_on,
            "unfitted_tasks": unfitted}


def _uniform_run(spec: ShapingTransferSpec, layout: str, value: float, index: int) -> dict:
    seed = [spec.seed, spec.layouts.index(layout), 100 + spec.uniform_values.index(value), index]
    test = _test_task(spec.test_size, layout, spec.test_task_seed)
    trial = _episodes(test, _agent(initial_value=float(value)), spec.test_episodes, seed,
                      spec.test_max_steps)
    steps = [r["steps"] if r["success"] else None for r in trial.records]
    return {"first_steps": {"0": steps[0]}, "curve": steps}


def _jobs(spec: ShapingTransferSpec) -> list[tuple[dict, tuple]]:
    jobs = []
    for layout in spec.layouts:
        for value in spec.uniform_values:
            for i in range(spec.runs):
                jobs.append(({"layout": layout, "agent": f"uniform {value:g}", "run": i},
                             (_uniform_run, layout, value, i)))
        for form in spec.forms:
            for fit in spec.fits:
                for i in range(spec.runs):
                    jobs.append(({"layout": layout, "agent": f"learned {form} ({fit})", "run": i},
                                 (_shaping_run, layout, form, fit, i)))
    return jobs


def _execute(spec: ShapingTransferSpec, store_dir: str, label: dict, job: tuple) -> None:
    fn, *args = job
    config = {"experiment": spec.model_dump(), **label}
    rid = run_id(config, spec.seed)
    with RunWriter(store_dir, rid, config, spec.seed) as writer:
        result = fn(spec, *args)
        writer.write_trials([{"episode": e, "steps": s} for e, s in enumerate(result["curve"])])
        writer.finish(result)


def run_shaping_transfer(spec: ShapingTransferSpec, out: "str | Path", *, n_jobs: int = 2,
                         resume: bool = True) -> dict:
    """Run every job of `spec` not already complete in the store `out`, then summarise."""
    out = Path(out)
    with writer_lock(out, "hierarl shaping"):  # one writer per store
        store = RunStore(out)
        todo = []
        for label, job in _jobs(spec):
            rid = run_id({"experiment": spec.model_dump(), **label}, spec.seed)
            if not (resume and store.complete(rid)):
                todo.append((label, job))
        Parallel(n_jobs=n_jobs, backend="loky")(
            delayed(_execute)(spec, str(out), label, job) for label, job in todo)
        summary = summarize_shaping_transfer(spec, out)
        write_atomic(out / "summary.json", json.dumps(summary, indent=1))
        write_atomic(out / "summary.md", _markdown(spec, summary))
        return summary


def summarize_shaping_transfer(spec: ShapingTransferSpec, out: "str | Path") -> dict:
    """Mean steps (95 % bootstrap CI over runs) to first reach the goal per training count, and
    the per-episode curve of the last count, per layout and agent; runs that never reached the
    goal within `test_max_steps` are counted at the cap and reported."""
    store = RunStore(out)
    groups: dict[tuple[str, str], list[dict]] = {}
    for record in store.results():
        if record.status != "complete" or record.config.get("experiment") != spec.model_dump():
            continue
        groups.setdefault((record.config["layout"], record.config["agent"]), []).append(
            record.summary)
    if not groups:
        raise SpecError(f"no complete run of {spec.name!r} in {out}")
    summary: dict = {}
    for (layout, agent), results in sorted(groups.items()):
        cap = spec.test_max_steps
        counts = sorted({k for r in results for k in r["first_steps"]}, key=int)
        first = {}
        for k in counts:
            raw = [r["first_steps"][k] for r in results]
            first[k] = {**mean_interval([cap if s is None else s for s in raw], spec.seed),
                        "failed": sum(s is None for s in raw)}
        curve = np.array([[cap if s is None else s for s in r["curve"]] for r in results],
                         dtype=float)
        summary.setdefault(layout, {})[agent] = {
            "first_steps": first,
            "curve_mean": curve.mean(axis=0).tolist(),
            "last5_mean": mean_interval(curve[:, -5:].mean(axis=1).tolist(), spec.seed),
        }
    return summary


def _markdown(spec: ShapingTransferSpec, summary: dict) -> str:
    lines = [f"# {spec.name}", "",
             f"Steps to first reach the goal in the {spec.test_size}x{spec.test_size} test task "
             f"(mean over runs, 95 % bootstrap CI, median), after k {spec.train_size}x"
             f"{spec.train_size} training tasks; the last column is the mean steps per episode "
             f"over the last 5 of {spec.test_episodes} test episodes (after k = "
             f"{spec.evaluate_after[-1]} for learned agents).", "",
             "| layout | agent | k | runs | mean [95 % CI] | median | failed | late episodes |",
             "|---|---|---|---|---|---|---|---|"]
    for layout, agents in summary.items():
        for agent, s in agents.items():
            for k, f in s["first_steps"].items():
                late = s["last5_mean"]
                late_cell = (f"{late['mean']:.0f} [{late['low']:.0f}, {late['high']:.0f}]"
                             if k == list(s["first_steps"])[-1] else "")
                lines.append(f"| {layout} | {agent} | {k} | {f['n']} | {f['mean']:,.0f} "
                             f"[{f['low']:,.0f}, {f['high']:,.0f}] | {f['median']:,.0f} | "
                             f"{f['failed']} | {late_cell} |")
    return "\n".join(lines) + "\n"
