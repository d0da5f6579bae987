"""How many exploration steps a planner with an initially empty difference table needs before
it plans optimally on held-out start states (`learned_table_curve`).

A trials spec measures efficiency on each trial's own start while the agent learns; this asks
a different question -- how well the table generalises to starts it has not met -- so it has a
runner of its own. (The Utgoff & Cohen reproduction that used to be here is the published
spec `experiments/utgoff_cohen_1998.toml`, its stepwise control as the agent `paper-stepwise`.)
"""

from __future__ import annotations

import numpy as np

from hierarl.worlds import GripperBlock

__all__ = ["learned_table_curve"]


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
