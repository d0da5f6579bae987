"""A changed goal: the planner adapts at once, the hierarchy carries its Q functions over
(`experiments/goal_change.toml` and `experiments/goal_change_fetch.toml`, trials specs with a
change), and a learned table generalises to held-out starts (`experiments/learned_table.toml`,
a trials spec with periodic tests)."""

from pathlib import Path

import numpy as np
import pytest

import hierarl as hr
from hierarl.examples import obtain
from hierarl.experiments.procedures import load_experiment, run_experiment, summarize
from hierarl.experiments.store import RunStore

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
GOAL_CHANGE = EXPERIMENTS / "goal_change.toml"


def _fetch(tmp_path, trials: int = 320, at: int = 300, *more: str) -> dict:
    """Each agent's records before and after the change to fetching (seed 1: the table learned
    on Obtain has never seen a gripped block move)."""
    spec = load_experiment(EXPERIMENTS / "goal_change_fetch.toml", [
        f"trials={trials}", f"change.at={at}", "seeds=1", "seed=1", *more])
    assert run_experiment(spec, tmp_path, backend="sequential").ok
    return {r.config["label"]: r.trials for r in RunStore(tmp_path).results()}


def _after_exploring(trials: list[dict]) -> tuple[int, list[float]]:
    """The trials up to the last that explored, and the efficiencies of those after it."""
    explored = [t["info"]["exploration_steps"] for t in trials]
    until = max((i + 1 for i, steps in enumerate(explored) if steps), default=0)
    return until, [t["efficiency"] for t in trials[until:]]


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


def test_the_learned_planner_fetches_optimally_once_it_has_seen_a_block_carried(tmp_path):
    runs = _fetch(tmp_path, 320, 300, "agents.q-hierarchy.spec.approximator=LinearLMS")
    planner = runs["planner:learned"]
    before = [t for t in planner if t["phase"] == "before"]
    after = [t for t in planner if t["phase"] == "after"]
    assert np.mean([t["efficiency"] for t in before[-200:]]) == 1.0
    assert all(t["goal"] == {"gripping": 1.0, "block_position": 0.0} for t in after)
    until, rest = _after_exploring(after)
    assert sum(t["info"]["exploration_steps"] for t in after) > 0 and 0 < until < 20
    assert rest and np.mean(rest) == 1.0
    q = [t["efficiency"] for t in runs["q-hierarchy"] if t["phase"] == "after"]
    assert len(q) == 20 and np.mean(q) >= 1.0 and max(q) >= np.mean(q)


@pytest.mark.slow
def test_fetch_goal_change_at_full_length(tmp_path):
    runs = _fetch(tmp_path, 2200, 2000)
    until, rest = _after_exploring([t for t in runs["planner:learned"]
                                    if t["phase"] == "after"])
    assert until <= 10 and np.mean(rest) == 1.0
    assert np.mean([t["efficiency"] for t in runs["q-hierarchy"] if t["phase"] == "after"]) > 1.0


def test_adopted_learners_are_the_trained_ones_for_every_activity():
    world = hr.GripperBlock()
    trained = hr.run_trials(world, obtain(world), trials=20, seed=0,
                            spec=hr.QSpec(approximator=hr.LinearLMS)).agent
    fresh = hr.PersistentExecutor(hr.Hierarchy(obtain(world, elevation=10), world),
                                  hr.QSpec(approximator=hr.LinearLMS), np.random.default_rng(0))
    taken = fresh.adopt_learners(trained)
    assert sorted(taken) == sorted(trained.nodes)
    assert all(fresh.nodes[n].learner is trained.nodes[n].learner for n in taken)


def test_a_learned_table_planner_becomes_optimal_on_held_out_starts(tmp_path):
    spec = load_experiment(EXPERIMENTS / "learned_table.toml",
                           ["seeds=1", "seed=2", "trials=20", "evaluate.episodes=30"])
    assert run_experiment(spec, tmp_path, backend="sequential").ok
    (record,) = RunStore(tmp_path).results()
    tests = [t["evaluation"] for t in record.trials]
    assert len(tests) == 20 and all(t["mean_efficiency"] >= 1.0 for t in tests)
    assert tests[-1]["mean_efficiency"] == 1.0
    (until,) = summarize(spec, tmp_path).data["evaluation"]["planner:learned"]["until_optimal"]
    assert until["trials"] is not None and until["exploration_steps"] <= 20_000
    assert until["exploration_steps"] <= until["steps"]
