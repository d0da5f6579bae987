"""Adaptation to a new task the trained one does not contain: fetch the block after Obtain.

Utgoff & Cohen's argument is that "to have a planner construct a plan to achieve the goal of [a
new] activity, we need only change the goal", whereas a learned policy has to be re-tinkered or
relearned. A goal the trained hierarchy answers for (lift only to 10) is a trials spec with a
`change`, `experiments/goal_change.toml`. This module is the case a spec cannot express yet:
both agents are trained in `FetchGripper` on Obtain's goal (the planner plans toward it, not
toward the world's default fetch goal, which a spec's planner entry cannot be told), then
tested on bringing the block back to the start. No Obtain activity is about the block's place,
so the hierarchy gets a new root (`fetch`) over the trained children and new carry activities,
learned from scratch; the planner gets the new goal and learns how a gripped block moves while
acting (its exploration on the test is reported).
"""

from __future__ import annotations

import numpy as np

from hierarl.activities import HierarchicalQ, PersistentExecutor, QSpec
from hierarl.activities.hierarchy import Hierarchy
from hierarl.agent import Trained
from hierarl.domains.gripper.fetch_hierarchy import fetch
from hierarl.examples import obtain
from hierarl.experiments.trials import TrialRun
from hierarl.planner import Planner
from hierarl.worlds import FetchGripper

__all__ = ["fetch_goal_change"]


def _measure(world, trained, trials: int, seed: int) -> list[dict]:
    """The records of `trained` (an Agent) over `trials` test trials from fresh starts."""
    test = TrialRun(world, Trained(trained), trials, seed + 10_000)
    while not test.done:
        test.step()
    return test.records


def _exploration(records: list[dict]) -> dict:
    """A planner's exploration over test `records`: its steps, the number of trials up to the
    last that explored, and the mean efficiency of the trials after it (None: there are none)."""
    explored = [r["info"]["exploration_steps"] for r in records]
    until = max((i + 1 for i, steps in enumerate(explored) if steps), default=0)
    after = [r["efficiency"] for r in records[until:]]
    return {"test_exploration_steps": sum(explored), "test_explored_until": until,
            "test_after_exploration": float(np.mean(after)) if after else None}


def fetch_goal_change(seed: int = 0, train_trials: int = 2000, test_trials: int = 200,
                      spec: QSpec | None = None) -> dict:
    """Train on {gripping: 1, block_elevation: Maximize} in `FetchGripper`, test on its
    default goal (the block back at the start).

    Returns per agent the mean efficiency over the last 200 training trials and over the
    first 50 and all test trials, and the planner's exploration on the test: its steps, and
    the test trials after the last that explored, with their mean efficiency.
    """
    world = FetchGripper()
    spec = spec or QSpec()
    # the planner plans toward Obtain's goal, Maximize resolved
    trained_goal = {"gripping": 1, "block_elevation": world.space.block_elevation.high}
    q_train = TrialRun(world, HierarchicalQ(obtain(world), spec), train_trials, seed)
    planner_train = TrialRun(world, Planner("learned", trained_goal), train_trials, seed)
    for run in (q_train, planner_train):
        while not run.done:
            run.step()

    new_goal = dict(world.default_goal)
    q_test = PersistentExecutor(Hierarchy(fetch(world), world), spec,
                                np.random.default_rng([seed, 1]))
    q_test.adopt_learners(q_train.agent)
    planner = planner_train.agent
    planner.retarget(world, new_goal)

    results = {}
    for name, train, agent in (("q-hierarchy", q_train, q_test),
                               ("planner:learned", planner_train, planner)):
        train_eff = [r["efficiency"] for r in train.records]
        test = _measure(world, agent, test_trials, seed)
        test_eff = [r["efficiency"] for r in test]
        results[name] = {"train_last_200": float(np.mean(train_eff[-200:])),
                         "test_first_50": float(np.mean(test_eff[:50])),
                         "test_mean": float(np.mean(test_eff)),
                         "test_worst": float(np.max(test_eff))}
        if agent is planner:
            results[name].update(_exploration(test))
    return {"seed": seed, "goal": "fetch", "new_goal": new_goal, "agents": results}
