"""The plan library: skeletons of plans that worked, reused where their key applies, verified
in the table's model, counted; and the agent that consults it."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import time_limit
from hierarl import GripperBlock
from hierarl.errors import SpecError
from hierarl.planner import DifferenceTable, Effect, MeansEnds, PlanLibrary, PlannerAgent, Skeleton
from hierarl.domains.gripper import gripper_effects, gripper_table

LIFT = {"gripping": 1, "block_elevation": 20}
START = (7, -1, 12, 20, 0)  # far away, arm up, aperture wide: every macro has work to do


def library_of(world, *starts, planner=None):
    planner = planner or MeansEnds(gripper_table(world))
    library = PlanLibrary()
    for start in starts:
        library.store(planner.plan(start, LIFT))
    return library


def wrong_aperture_table(world):
    """The declared table with `aperture-1` closing by two: wrong, and odd gaps overshoot."""
    effects = gripper_effects(world)
    effects["aperture-1"][0] = Effect("aperture", delta=-2,
                                      conditions=("gripping == -1", "aperture >= 1"))
    return DifferenceTable(world.space, [e.name for e in world.effectors], effects)


def test_a_skeleton_is_macros_under_its_goal_and_abstracted_start():
    world = GripperBlock(4)
    skeleton = Skeleton.from_plan(MeansEnds(gripper_table(world)).plan(START, LIFT))
    assert str(skeleton) == (
        "from aperture > 4, arm_height <= 19, arm_height > 0, block_elevation < 20, "
        "distance > 1, gripping == -1, gripping < 1: loc+1 until distance <= 1; arm-1 until "
        "arm_height == 0; aperture-1 until aperture == 4; loc+1 until gripping == 1; arm+1 "
        "until block_elevation == 20")
    assert skeleton.goal == (("block_elevation", 20), ("gripping", 1))
    assert [m.repeats for m in skeleton.macros] == [None] * 5
    assert repr(skeleton.macros[0]).startswith("Macro('loc+1', Precondition(")


@pytest.mark.parametrize("width, solid", [(4, False), (2, True), (0, False)])
def test_one_plan_serves_every_start_with_its_key_optimally(width, solid):
    world = GripperBlock(width, solid=solid)
    table = gripper_table(world)
    library = library_of(world, START)
    same_key = {s for s in world.start_states() if s[3] > 1 and s[0] > width and 0 < s[2] < 20}
    hits = set()
    for start in world.start_states():
        plan = library.lookup(start, LIFT, table)
        if plan is not None:
            hits.add(start)
            assert plan.method == "library" and plan.start == start
            assert len(plan) == world.min_steps(start, LIFT), start
            assert world.goal_holds(plan.final, LIFT)
    assert hits == same_key
    assert (library.lookups, library.hits, library.rejections) == (
        len(list(world.start_states())), len(same_key), 0)


def test_a_reused_plan_works_in_the_world_and_explains_itself_from_its_own_start():
    world = GripperBlock(4)
    start = (9, -1, 3, 5, 0)
    plan = library_of(world, START).lookup(start, LIFT, gripper_table(world))
    state = world.set_state(start)
    for step in plan:
        state = world.step(world.effector(step.operator).index)
        assert state == step.predicted
    assert world.goal_holds(state, LIFT)
    text = plan.explain()
    assert "plan of 33 steps (library)" in text
    assert "distance 5 -> <= 1: loc+1 x4 (steps 1-4, reaches 1)" in text
    assert "for arm+1 (to reduce block_elevation 0 -> 20)" in text
    assert "goal: gripping == 1, block_elevation == 20" in text


def test_another_key_or_goal_misses_without_trying_anything():
    world = GripperBlock(4)
    table = gripper_table(world)
    library = library_of(world, START)
    assert library.lookup((7, -1, 0, 20, 0), LIFT, table) is None  # arm already down
    assert library.lookup((4, -1, 12, 20, 0), LIFT, table) is None  # aperture already right
    assert library.lookup(START, {"gripping": 1, "block_elevation": 10}, table) is None
    assert (library.lookups, library.hits, library.rejections) == (3, 0, 0)


def test_a_search_plan_keeps_its_detours_as_literal_repeats_and_is_reused_optimally():
    world = GripperBlock(4)
    table = gripper_table(world)
    shallow = MeansEnds(table, max_depth=1)  # means-ends analysis fails: the A* backbone plans
    plan = shallow.plan((8, -1, 5, 7, 0), LIFT)
    assert plan.method == "search"
    library = PlanLibrary()
    library.store(plan)
    (skeleton,) = library
    assert any(m.repeats is not None for m in skeleton.macros)
    reused = [p for p in (library.lookup(s, LIFT, table) for s in world.start_states()) if p]
    assert len(reused) > 1000
    assert all(len(p) == world.min_steps(p.start, LIFT) for p in reused)


def test_store_keeps_each_skeleton_once_newest_first():
    world = GripperBlock(4)
    planner = MeansEnds(gripper_table(world))
    library = PlanLibrary()
    table = planner.table
    assert library.store(planner.plan(START, LIFT))
    assert not library.store(planner.plan((8, -1, 5, 10, 0), LIFT))  # the same skeleton
    assert library.lookup((9, -1, 3, 5, 0), LIFT, table).operators[0] == "loc+1"
    # the same key, the macros in another order (the aperture's difference is the largest)
    assert library.store(planner.plan((9, -1, 3, 5, 0), LIFT))
    assert library.lookup((9, -1, 3, 5, 0), LIFT, table).operators[0] == "aperture-1"
    assert library.store(planner.plan((4, -1, 3, 5, 0), LIFT))  # aperture right: another key
    assert not library.store(planner.plan((4, 1, 20, 0, 20), LIFT))  # the goal holds: no steps
    assert library.stores == len(library) == 3
    assert repr(library) == "PlanLibrary(max_predictions=10000)"


def test_a_skeleton_the_table_no_longer_supports_is_rejected():
    world = GripperBlock(4)
    library = library_of(world, START)
    wrong = wrong_aperture_table(world)
    assert library.lookup((7, -1, 3, 5, 0), LIFT, wrong) is None  # 7 -> 5 -> 3 never meets 4
    assert library.lookup((8, -1, 3, 5, 0), LIFT, wrong) is not None  # 8 -> 6 -> 4 does
    assert (library.lookups, library.hits, library.rejections) == (2, 1, 1)


def test_the_search_for_a_plan_in_the_library_is_bounded():
    world = GripperBlock(4)
    table = gripper_table(world)
    library = PlanLibrary(max_predictions=10)
    library.store(MeansEnds(table).plan(START, LIFT))
    assert library.lookup(START, LIFT, table) is None and library.rejections == 1
    with pytest.raises(SpecError, match="max_predictions"):
        PlanLibrary(max_predictions=0)


# ----------------------------------------------------------------------------- the agent


def test_the_agent_reuses_what_worked_and_counts_it():
    world = GripperBlock(4)
    library = PlanLibrary()
    agent = PlannerAgent.for_world(world, "declared", np.random.default_rng(0), library=library)
    assert repr(agent).endswith(", library=PlanLibrary(max_predictions=10000))")
    steps, success, info = agent.reach(world, START, LIFT)
    assert success and info["library_hits"] == 0 and library.stores == 1
    for start in [(9, -1, 3, 5, 0), (10, -1, 19, 25, 0), (5, -1, 1, 2, 0)]:
        steps, success, info = agent.reach(world, start, LIFT)
        assert success and steps == world.min_steps(start, LIFT)
        assert info["library_hits"] == info["plans"] == 1
    assert library.stores == 1 and agent.library_hits == library.hits == 3  # none stored again
    steps, success, info = agent.reach(world, (4, -1, 0, 9, 0), LIFT)  # another key
    assert success and info["library_hits"] == 0 and library.stores == 2


def test_without_a_library_nothing_changes():
    world = GripperBlock(4)
    agent = PlannerAgent.for_world(world, "declared", np.random.default_rng(0))
    assert agent.library is None and "library" not in repr(agent)
    for start in [START, (9, -1, 3, 5, 0)]:
        steps, success, info = agent.reach(world, start, LIFT)
        assert success and steps == world.min_steps(start, LIFT) and info["library_hits"] == 0


def test_a_rejected_skeleton_falls_back_to_planning_and_the_trial_succeeds():
    world = GripperBlock(4)
    library = library_of(world, START)
    agent = PlannerAgent(wrong_aperture_table(world), np.random.default_rng(0), library=library)
    with time_limit(10):
        steps, success, info = agent.reach(world, (7, -1, 3, 5, 0), LIFT, max_steps=200)
    assert success
    assert library.rejections >= 1 and info["plans"] > info["library_hits"]
    assert info["surprises"] >= 1  # the planner's own plan, by the wrong table, was monitored


def test_a_learning_agent_with_a_library_is_deterministic():
    def run():
        world = GripperBlock(4)
        library = PlanLibrary()
        agent = PlannerAgent.for_world(world, "learned", np.random.default_rng(5),
                                       max_expansions=5000, library=library)
        starts = np.random.default_rng(6)
        infos = [agent.reach(world, world.reset(starts), LIFT, max_steps=20_000)[:2]
                 for _ in range(8)]
        return infos, [str(s) for s in library], (library.stores, library.hits)

    with time_limit(25):
        first, second = run(), run()
    assert first == second
    assert first[2][0] >= 1
