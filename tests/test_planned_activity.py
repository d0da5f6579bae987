"""A plan-learned activity inside a Q hierarchy (`Activity(..., learner=Plans())`, or
`HierarchicalQ(learners=...)`): it plans over its own operators with a table it learns, acts
from its induced policy, keeps the persistence contract of a child, records how it chose its
steps per trial, and leaves the rest of the tree as declared."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from hierarl.activities import (Activity, HierarchicalQ, Hierarchy, PersistentExecutor, QSpec,
                                StepwiseExecutor)
from hierarl.checks import check_agent_factory
from hierarl.domains.gripper import GripperBlock
from hierarl.domains.gripper.obtain import obtain
from hierarl.errors import HierarchyError, SpecError
from hierarl.experiments.spec import HierarchySpec
from hierarl.experiments.trials import TrialRun
from hierarl.planner import Plans
from hierarl.planner.planned_activity import PlannedActivity

COUNTS = ("applications", "policy_steps", "planned_steps", "exploration_steps")


def _run(trials: int, seed: int = 0, max_steps: int = 1000, **learners) -> TrialRun:
    run = TrialRun(GripperBlock(), HierarchicalQ(obtain, learners=learners), trials, seed,
                   max_steps=max_steps)
    while not run.done:
        run.step()
    return run


@pytest.fixture(scope="module")
def reach_planned() -> TrialRun:
    return _run(60, Reach=Plans())


def test_only_the_named_activity_is_plan_learned_and_the_others_stay_q_learners(reach_planned):
    nodes = reach_planned.agent.nodes
    assert isinstance(nodes["Reach"].control, PlannedActivity) and nodes["Reach"].learner is None
    for name, node in nodes.items():
        if name != "Reach":
            assert node.control is None and node.learner is not None
    # its table is over its own operators (the six intended-change activities), learned
    table = nodes["Reach"].control.table
    assert set(table.operators) == {op.name for op in nodes["Reach"].ops}
    assert len(table) > 0


def test_one_failure_of_a_child_leaves_the_activitys_table_predicting_its_effect(reach_planned):
    """A plan-learned activity's operators are children still learning: one application that
    did nothing (a child out of patience) must not except that state from the effect its
    other applications showed, or its planner would never apply the child there again (the
    Reach-Grasp-Arm trap, `table._CONFIRMED`); the same failure twice in a row does."""
    table = pickle.loads(pickle.dumps(reach_planned.agent.nodes["Reach"].control.table))
    state = (10.0, -1.0, 5.0, 7.0, 0.0)  # aperture, gripping, arm, distance 7, elevation
    moved = table.predict(state, "distance-1")
    assert moved[3] == 6.0  # what its applications of the child showed
    table.observe(state, "distance-1", state)  # the child gave up without moving
    assert table.predict(state, "distance-1") == moved
    table.observe(state, "distance-1", state)
    assert table.predict(state, "distance-1") == state


def test_each_trial_records_how_the_planned_activity_chose_its_steps(reach_planned):
    for record in reach_planned.records:
        info = record["info"]["activities"]["Reach"]
        assert info["reached"] <= info["invocations"] == record["invocations"].get("Reach", 0)
        assert info["applications"] == (info["policy_steps"] + info["planned_steps"]
                                        + info["exploration_steps"])
        assert min(info[k] for k in COUNTS) >= 0
    late = reach_planned.records[-20:]
    # it learned: its goal is reached when invoked, and the induced policy acts
    assert sum(r["info"]["activities"]["Reach"]["reached"] for r in late) >= \
        0.9 * sum(r["info"]["activities"]["Reach"]["invocations"] for r in late)
    assert sum(r["info"]["activities"]["Reach"]["policy_steps"] for r in late) > 0


def test_the_q_parent_learns_over_the_plan_learned_child(reach_planned):
    obtain_node = reach_planned.agent.nodes["Obtain"]
    reach = [op.name for op in obtain_node.ops].index("Reach")
    state = (10, -1, 0, 12, 0)  # far from the block: reaching it is the progress to make
    goal = obtain_node.goal(state, {})
    q = obtain_node.learner.values(obtain_node.mapped.map(state, goal))
    assert q[reach] != 0.0


def test_a_planned_child_returns_after_patience_applications_without_progress():
    world = GripperBlock()
    v = world.space
    # its operators cannot change the distance: it can never make progress
    stuck = Activity("Stuck", {v.distance: 0}, [world.effector("aperture+1"),
                                                 world.effector("aperture-1")], learner=Plans())
    root = Activity("Root", {v.distance: 0}, [stuck, world.effector("loc+1")])
    spec = QSpec()
    run = TrialRun(world, HierarchicalQ(root, spec), 5, 0, max_steps=200)
    while not run.done:
        run.step()
    invoked = 0
    for record in run.records:
        info = record["info"]["activities"]["Stuck"]
        invoked += info["invocations"]
        assert info["applications"] <= spec.patience * info["invocations"]
        assert info["reached"] == 0
    assert invoked > 0


def test_a_whole_tree_can_be_plan_learned_and_its_trials_keep_the_caps():
    run = _run(3, max_steps=150, **{"*": Plans()})
    assert all(node.control is not None and node.learner is None
               for node in run.agent.nodes.values())
    for record in run.records:
        assert record["steps"] <= 150
        assert set(record["info"]["activities"]) == set(run.agent.nodes)


def test_records_are_deterministic_under_a_seed():
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rs]
    first, again, other = (_run(8, seed=s, Reach=Plans()) for s in (3, 3, 4))
    assert strip(first.records) == strip(again.records)
    assert strip(first.records) != strip(other.records)


def test_declared_on_the_activity_or_named_by_the_factory_is_the_same_agent():
    def planned_reach(world):
        root = obtain(world)
        reach = next(op for op in root.operators if getattr(op, "name", "") == "Reach")
        reach.learner = Plans()
        return root

    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rs]
    declared = TrialRun(GripperBlock(), HierarchicalQ(planned_reach), 8, 1, max_steps=1000)
    named = TrialRun(GripperBlock(), HierarchicalQ(obtain, learners={"Reach": Plans()}), 8, 1,
                     max_steps=1000)
    for run in (declared, named):
        while not run.done:
            run.step()
    assert strip(declared.records) == strip(named.records)


def test_a_retargeted_run_keeps_what_the_planned_activity_learned():
    run = _run(10, Reach=Plans())
    table = run.agent.nodes["Reach"].control.table
    taken = run.retarget(GripperBlock(), {"gripping": 1, "block_elevation": 10})
    assert "Reach" in taken and run.agent.nodes["Reach"].control.table is table


def test_bad_declarations_are_errors_naming_what_is_wrong():
    world = GripperBlock()
    with pytest.raises(HierarchyError, match="learner"):
        Activity("A", {world.space.distance: 0}, world.effectors, learner="plans")
    for bad, word in (({"purity": 0}, "purity"), ({"explore_run": 0.5}, "explore_run"),
                      ({"max_expansions": 0}, "max_expansions")):
        with pytest.raises(SpecError, match=word):
            Plans(**bad)
    hierarchy = Hierarchy(obtain(world), world)
    with pytest.raises(SpecError, match="persistent"):
        StepwiseExecutor(hierarchy, QSpec(), np.random.default_rng(0), learners={"Reach": Plans()})
    with pytest.raises(SpecError, match="Nowhere"):
        PersistentExecutor(hierarchy, QSpec(), np.random.default_rng(0),
                           learners={"Nowhere": Plans()})
    assert "Nowhere" in HierarchicalQ(obtain, learners={"Nowhere": Plans()}).supports(world)
    assert "persistent" in HierarchicalQ(obtain, control="stepwise",
                                         learners={"Reach": Plans()}).supports(world)


def test_the_spec_names_the_planned_activities_and_leaves_other_run_ids_alone():
    spec = HierarchySpec(name="obtain", plans=["Reach", "Grasp"])
    assert spec.factory().learners == {"Reach": Plans(), "Grasp": Plans()}
    assert HierarchySpec(name="obtain", plans=["*"]).factory().learners == {"*": Plans()}
    assert "plans" not in HierarchySpec(name="obtain").model_dump(exclude_none=True)


def test_a_hierarchy_with_a_plan_learned_activity_meets_the_agent_contract():
    factory = HierarchicalQ(obtain, learners={"Reach": Plans()})
    assert check_agent_factory(factory, GripperBlock(), trials=3, max_steps=200) is None
