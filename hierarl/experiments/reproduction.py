"""Reproductions of published results, each measured by one function (and `hierarl reproduce`).

`utgoff_cohen_1998` reproduces Figure 3 of Utgoff & Cohen (1998) -- the Obtain hierarchy on the
gripper/block world, 2,000 trials, mean efficiency per block of 50, "settles in fairly quickly to
an efficiency of approximately 2.0" -- and measures beside it the improved default and the paper's
first (stepwise) control design, on the same seeds.

Runs go in parallel through joblib; each is seeded by its seed alone, so the numbers do not
depend on the number of jobs or the order runs finish in.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from joblib import Parallel, delayed

from hierarl.activities import QSpec
from hierarl.examples import obtain
from hierarl.experiments.trials import run_trials
from hierarl.worlds import GripperBlock

__all__ = ["UTGOFF_COHEN_CONFIGS", "utgoff_cohen_1998", "summarize", "learned_table_curve"]

UTGOFF_COHEN_CONFIGS: dict[str, tuple[Callable[[], QSpec], str]] = {
    "paper": (QSpec.utgoff_cohen_1998, "persistent"),
    "default": (QSpec, "persistent"),
    "paper-stepwise": (QSpec.utgoff_cohen_1998, "stepwise"),
}
"""Configuration name -> (spec factory, executor)."""


def _one(config: str, seed: int, trials: int, block: int) -> dict:
    spec, executor = UTGOFF_COHEN_CONFIGS[config]
    world = GripperBlock()
    summary = run_trials(world, obtain(world), trials, seed, spec=spec(),
                         executor=executor).summary(block)
    return {"config": config, "seed": seed, "last_blocks_mean": summary["last_blocks_mean"],
            "blocks": summary["blocks"], "failures_after_500": summary["failures_after_settled"],
            "primitive_steps": summary["primitive_steps"],
            "steps_per_second": summary["steps_per_second"]}


def utgoff_cohen_1998(seeds: int = 5, trials: int = 2000, block: int = 50, jobs: int = 2,
                      configs: list[str] | None = None) -> list[dict]:
    """One record per (configuration, seed): block means, last-10-block mean, failures."""
    names = configs or list(UTGOFF_COHEN_CONFIGS)
    return Parallel(n_jobs=jobs)(
        delayed(_one)(c, s, trials, block) for c in names for s in range(seeds))


def summarize(runs: list[dict]) -> list[dict]:
    """Per configuration: mean and per-seed last-10-block means, first block, failures."""
    rows = []
    for config in dict.fromkeys(r["config"] for r in runs):
        rs = [r for r in runs if r["config"] == config]
        rows.append({
            "config": config,
            "seeds": len(rs),
            "last_blocks_mean": float(np.mean([r["last_blocks_mean"] for r in rs])),
            "per_seed": [r["last_blocks_mean"] for r in rs],
            "first_block": float(np.mean([r["blocks"][0] for r in rs])),
            "falls": all(r["blocks"][0] > r["last_blocks_mean"] for r in rs),
            "failures_after_500": sum(r["failures_after_500"] for r in rs),
        })
    return rows


def learned_table_curve(seed: int, held_out: int = 100, max_trials: int = 100,
                        max_steps: int = 1000) -> dict:
    """How many exploration steps a learned-table planner needs before it plans optimally.

    A `planner:learned` agent runs training trials (exploring whenever its table cannot yet
    produce a plan, every step counted); after each trial a copy of it is measured, without
    touching the original, on `held_out` start states drawn from a separate generator. The
    curve pairs the exploration steps so far with the held-out mean efficiency; `solved_at` is
    the exploration count at which the held-out mean first reached 1.0 (None if it never did
    within `max_trials`).
    """
    import copy

    from hierarl.planner import Planner
    from hierarl.experiments.trials import TrialRun

    world = GripperBlock()
    starts_rng = np.random.default_rng([seed, 99])
    tests = [world.reset(starts_rng) for _ in range(held_out)]
    goal = world.default_goal
    optimal = [world.min_steps(s, goal) for s in tests]
    run = TrialRun(world, Planner("learned"), max_trials, seed, max_steps=max_steps)
    curve, solved_at = [], None
    while not run.done and solved_at is None:
        run.step()
        probe = copy.deepcopy(run.agent)
        steps = [probe.reach(world, s, goal, max_steps)[0] for s in tests]
        mean = float(np.mean([k / m for k, m in zip(steps, optimal)]))
        explored = run.agent.exploration_steps
        curve.append({"trial": len(run.records), "exploration_steps": explored,
                      "held_out_efficiency": mean})
        if mean == 1.0:
            solved_at = explored
    return {"seed": seed, "solved_at": solved_at, "curve": curve}
