"""Adaptation: what happens when the goal changes after learning.

Utgoff & Cohen's argument is that "to have a planner construct a plan to achieve the goal of [a
new] activity, we need only change the goal", whereas a learned policy has to be re-tinkered or
relearned. `goal_change` measures it: a Q hierarchy and a learned-table planner are trained on
the paper's goal (grip, lift as high as possible), then both are measured on a new goal (by
default: lift only to 10) from the same start states -- the planner with the table it learned,
the hierarchy with the Q functions it learned (goal-parameterized, so they answer for the new
goal; they go on learning, as they would in use).
"""

from __future__ import annotations

import numpy as np

from hierarl.activities import PersistentExecutor, QSpec
from hierarl.activities.hierarchy import Hierarchy
from hierarl.examples import obtain
from hierarl.experiments.agents import PlannerFactory
from hierarl.experiments.trials import TrialRun
from hierarl.worlds import GripperBlock

__all__ = ["goal_change"]


def _measure(world, trained, trials: int, seed: int) -> list[float]:
    """Efficiencies of `trained` (a TrialAgent) over `trials` test trials from fresh starts."""
    test = TrialRun(world, lambda w, rng, max_steps: trained, trials, seed + 10_000)
    while not test.done:
        test.step()
    return [r["efficiency"] for r in test.records]


def goal_change(seed: int = 0, train_trials: int = 2000, test_trials: int = 200,
                elevation: float = 10, spec: QSpec | None = None) -> dict:
    """Train on {gripping: 1, block_elevation: Maximize}, test on elevation `elevation`.

    Returns per agent the mean efficiency over the last 200 training trials and over the
    first 50 and all test trials, and the planner's exploration and replanning on the test.
    """
    world = GripperBlock()
    spec = spec or QSpec()
    results = {}

    q_train = TrialRun(world, obtain(world), train_trials, seed, spec=spec)
    planner_train = TrialRun(world, PlannerFactory("learned"), train_trials, seed)
    for run in (q_train, planner_train):
        while not run.done:
            run.step()

    new_goal = {"gripping": 1, "block_elevation": float(elevation)}
    q_test = PersistentExecutor(Hierarchy(obtain(world, elevation=elevation), world), spec,
                                np.random.default_rng([seed, 1]))
    q_test.adopt_learners(q_train.executor)
    planner = planner_train.executor
    planner.goal = new_goal
    explored_before = planner.agent.exploration_steps

    for name, train, agent in (("q-hierarchy", q_train, q_test), ("planner:learned", planner_train, planner)):
        train_eff = [r["efficiency"] for r in train.records]
        test_eff = _measure(world, agent, test_trials, seed)
        results[name] = {"train_last_200": float(np.mean(train_eff[-200:])),
                         "test_first_50": float(np.mean(test_eff[:50])),
                         "test_mean": float(np.mean(test_eff)),
                         "test_worst": float(np.max(test_eff))}
    results["planner:learned"]["test_exploration_steps"] = (
        planner.agent.exploration_steps - explored_before)
    return {"seed": seed, "new_goal": new_goal, "agents": results}
