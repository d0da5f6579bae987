"""The evaluation protocol: a probe tests a copy and never changes the learner, and periodic
evaluation in a trials experiment records its tests beside the learning records."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from hierarl.activities import FlatQ
from hierarl.domains import make_world
from hierarl.errors import SpecError
from hierarl.experiments.engine import execute
from hierarl.experiments.evaluation import probe
from hierarl.experiments.spec import ExperimentSpec, expand
from hierarl.experiments.trials import TrialRun


def _trained(trials: int = 60) -> TrialRun:
    run = TrialRun(make_world("gripper"), FlatQ(), trials, seed=3)
    run.run()
    return run


def test_a_greedy_probe_leaves_the_learner_exactly_as_it_was():
    run = _trained()
    world = run.world
    starts = [world.reset(np.random.default_rng(k)) for k in range(5)]
    table, seen = run.agent.q.copy(), bytes(run.agent.seen)
    state = copy.deepcopy(run.agent.rng.bit_generator.state)
    result = probe(run.agent, world, starts, max_steps=200, rng=np.random.default_rng(0))
    assert result["test"] == "greedy" and 0.0 <= result["success_rate"] <= 1.0
    assert 0 < result["mean_steps"] <= 200
    assert np.array_equal(run.agent.q, table) and bytes(run.agent.seen) == seen
    assert run.agent.rng.bit_generator.state == state


def test_a_greedy_probe_of_a_learned_table_follows_its_argmax():
    """After learning, the greedy test succeeds at least as often as the learner's own
    exploring trials did at the end of its run."""
    run = _trained(400)
    world = run.world
    starts = [world.reset(np.random.default_rng(k)) for k in range(20)]
    greedy = probe(run.agent, world, starts, max_steps=1000, rng=np.random.default_rng(0))
    assert greedy["success_rate"] >= np.mean([r["success"] for r in run.records[-50:]])


def test_an_agent_without_a_greedy_mode_is_refused_unless_learning_is_allowed():
    from hierarl.activities import HierarchicalQ
    from hierarl.examples import obtain

    world = make_world("gripper")
    run = TrialRun(world, HierarchicalQ(obtain), 5, seed=0)
    run.run()
    starts = [world.reset(np.random.default_rng(0))]
    with pytest.raises(SpecError, match="learn=True"):
        probe(run.agent, world, starts, max_steps=100, rng=np.random.default_rng(0))
    before = copy.deepcopy(run.agent.rng.bit_generator.state)
    result = probe(run.agent, world, starts, max_steps=100, rng=np.random.default_rng(0),
                   learn=True)
    assert result["test"] == "learning" and run.agent.rng.bit_generator.state == before


def _spec(**evaluate) -> ExperimentSpec:
    return ExperimentSpec.model_validate({
        "name": "evaluated", "world": {"kind": "gripper"}, "trials": 40, "max_steps": 300,
        "agents": {"flat": {"kind": "flat"}}, **({"evaluate": evaluate} if evaluate else {})})


def test_periodic_evaluation_is_recorded_beside_unchanged_learning_records():
    (plain,) = expand(_spec())
    (tested,) = expand(_spec(every=10, episodes=3))
    a, b = execute(plain), execute(tested)
    assert not a.failed and not b.failed
    evaluated = [r["trial"] for r in b.records if "evaluation" in r]
    assert evaluated == [9, 19, 29, 39]
    assert all(0.0 <= r["evaluation"]["success_rate"] <= 1.0 for r in b.records
               if "evaluation" in r)
    strip = [{k: v for k, v in r.items() if k not in ("evaluation", "wall_seconds")}
             for r in b.records]
    assert strip == [{k: v for k, v in r.items() if k != "wall_seconds"} for r in a.records]
    assert plain.run_id != tested.run_id


def test_a_hierarchy_evaluated_greedily_fails_with_the_reason_and_keeps_its_trials():
    spec = ExperimentSpec.model_validate({
        "name": "h", "world": {"kind": "gripper"}, "trials": 20,
        "agents": {"q": {"kind": "hierarchy", "name": "obtain"}},
        "evaluate": {"every": 10, "episodes": 2}})
    outcome = execute(expand(spec)[0])
    assert outcome.failed and "learn=True" in outcome.error and len(outcome.records) == 10
