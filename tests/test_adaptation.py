"""A changed goal: the planner adapts at once, the hierarchy carries its Q functions over
(`experiments/goal_change.toml`, a trials spec with a change; and fetching after Obtain,
`hierarl.experiments.adaptation`)."""

from pathlib import Path

import numpy as np
import pytest

import hierarl as hr
from hierarl.examples import obtain
from hierarl.experiments.adaptation import fetch_goal_change
from hierarl.experiments.procedures import load_experiment, run_experiment
from hierarl.experiments.store import RunStore

GOAL_CHANGE = Path(__file__).resolve().parents[1] / "experiments" / "goal_change.toml"


def test_the_learned_planner_meets_a_new_goal_without_exploring(tmp_path):
    spec = load_experiment(GOAL_CHANGE, ["trials=340", "change.at=300", "seeds=1", "seed=1",
                                         'agents.q-hierarchy.spec.approximator=LinearLMS'])
    assert run_experiment(spec, tmp_path, backend="sequential").ok
    after = {r.config["label"]: [t for t in r.trials if t["phase"] == "after"]
             for r in RunStore(tmp_path).results()}
    assert all(len(t) == 40 for t in after.values())
    planner = [t["efficiency"] for t in after["planner:learned"]]
    assert np.mean(planner) == 1.0 and max(planner) == 1.0
    assert sum(t["info"]["exploration_steps"] for t in after["planner:learned"]) == 0
    assert all(t["goal"]["block_elevation"] == 10 for t in after["planner:learned"])
    q = [t["efficiency"] for t in after["q-hierarchy"]]
    assert np.mean(q) >= 1.0 and max(q) >= 1.0


def test_the_learned_planner_fetches_optimally_once_it_has_seen_a_block_carried():
    # seed 1: the table learned on Obtain has never seen a gripped block move
    result = fetch_goal_change(seed=1, train_trials=300, test_trials=20,
                               spec=hr.QSpec(approximator=hr.LinearLMS))
    assert result["goal"] == "fetch" and result["new_goal"] == {"gripping": 1, "block_position": 0}
    planner = result["agents"]["planner:learned"]
    assert planner["train_last_200"] == 1.0
    assert planner["test_exploration_steps"] > 0 and 0 < planner["test_explored_until"] < 20
    assert planner["test_after_exploration"] == 1.0
    q = result["agents"]["q-hierarchy"]
    assert set(q) == {"train_last_200", "test_first_50", "test_mean", "test_worst"}
    assert q["test_mean"] >= 1.0 and q["test_worst"] >= q["test_mean"]


@pytest.mark.slow
def test_fetch_goal_change_at_full_length():
    result = fetch_goal_change(seed=1)
    planner, q = result["agents"]["planner:learned"], result["agents"]["q-hierarchy"]
    assert planner["test_explored_until"] <= 10 and planner["test_after_exploration"] == 1.0
    assert q["test_mean"] > 1.0


def test_adopted_learners_are_the_trained_ones_for_every_activity():
    world = hr.GripperBlock()
    trained = hr.run_trials(world, obtain(world), trials=20, seed=0,
                            spec=hr.QSpec(approximator=hr.LinearLMS)).agent
    fresh = hr.PersistentExecutor(hr.Hierarchy(obtain(world, elevation=10), world),
                                  hr.QSpec(approximator=hr.LinearLMS), np.random.default_rng(0))
    taken = fresh.adopt_learners(trained)
    assert sorted(taken) == sorted(trained.nodes)
    assert all(fresh.nodes[n].learner is trained.nodes[n].learner for n in taken)


def test_a_learned_table_planner_becomes_optimal_on_held_out_starts():
    from hierarl.experiments.reproduction import learned_table_curve

    result = learned_table_curve(seed=2, held_out=30, max_trials=20)
    curve = result["curve"]
    assert result["solved_at"] is not None and result["solved_at"] <= 20_000
    assert curve[-1]["held_out_efficiency"] == 1.0
    assert all(a["exploration_steps"] <= b["exploration_steps"] for a, b in zip(curve, curve[1:]))
    assert all(c["held_out_efficiency"] >= 1.0 for c in curve)
