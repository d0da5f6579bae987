"""Hierarchical planning: declared activities as planning operators, refined down to effectors."""

from __future__ import annotations

import re

import numpy as np
import pytest

from conftest import state_of, time_limit
from hierarl import (Activity, Delta, GripperBlock, Hierarchy, HierarchyError, Param,
                     PlanningError)
from hierarl.domains.gripper.obtain import obtain
from hierarl.planner import DifferenceTable
from hierarl.domains.gripper import gripper_table
from hierarl.planner.hierarchical import HierarchicalPlan, HierarchicalPlanner

TOP = {"Reach", "Grasp", "Arm(height=0)", "Arm(height=Maximize)"}
MOVES = {f"{x}{d}" for x in ("distance", "aperture", "arm_height") for d in ("-1", "+1")}


def planner_for(world, root=None, table=None, **kwargs):
    root = root if root is not None else obtain(world)
    return HierarchicalPlanner(Hierarchy(root, world),
                               table if table is not None else gripper_table(world), **kwargs)


def starts(world, n, seed=0):
    rng = np.random.default_rng(seed)
    return [world.reset(rng) for _ in range(n)]


def nodes(plan):
    """Every node of the plan tree with its depth, depth first."""
    stack = [(plan, 0)]
    while stack:
        node, depth = stack.pop()
        yield node, depth
        stack.extend((step, depth + 1) for step in reversed(node.steps))


# ----------------------------------------------------------------------------- optimality


@pytest.mark.parametrize("solid", [False, True])
@pytest.mark.parametrize("width", [0, 4, 10])
def test_the_flattened_plan_has_min_steps_and_runs_as_predicted(width, solid):
    world = GripperBlock(width, solid=solid)
    planner = planner_for(world)
    for start in starts(world, 25, seed=width):
        plan = planner.plan(start)
        assert plan.goal == {"gripping": 1, "block_elevation": 20}
        flat = plan.flatten()
        assert len(flat) == len(plan) == world.min_steps(start, plan.goal)
        state = world.set_state(start)
        for step in flat:
            state = world.step(world.effector(step.operator).index)
            assert state == step.predicted
        assert world.goal_holds(state, plan.goal) and state == plan.final


def test_a_table_derived_from_the_model_plans_as_well():
    world = GripperBlock(4, solid=True)
    planner = planner_for(world, table=DifferenceTable.from_model(world))
    for start in starts(world, 20, seed=7):
        assert len(planner.plan(start)) == world.min_steps(start, world.default_goal)


# ----------------------------------------------------------------------------- the hierarchy


def test_the_abstract_plan_uses_the_hierarchys_activity_names():
    world = GripperBlock(4)
    plan = planner_for(world).plan(state_of(world, aperture=7, gripping=-1, arm_height=3,
                                            distance=5))
    assert plan.activity == plan.operator == "Obtain"
    assert set(plan.operators) == TOP and plan.operators[-1] == "Arm(height=Maximize)"
    for node, depth in nodes(plan):
        if depth == 1:
            assert node.operator in TOP and node.activity in {"Reach", "Grasp", "Arm"}
        elif depth == 2:
            assert node.primitive and node.operator in MOVES and len(node) == 1
    assert [op for node, d in nodes(plan) if d == 2 for op in node.operators] \
        == plan.flatten().operators


def test_side_effects_known_to_the_table_are_the_steps_outcomes():
    """No goal in the hierarchy mentions `gripping` or `block_elevation`: Obtain's goal is
    reached only because refinement predicts the automatic grip and the lifted block."""
    world = GripperBlock(4)
    plan = planner_for(world).plan(state_of(world, aperture=7, gripping=-1, arm_height=3,
                                            distance=5))
    gripping, elevation = world.space.index("gripping"), world.space.index("block_elevation")
    *before, lift = plan.steps
    assert all("gripping" not in step.goal for step in plan.steps)
    assert before[-1].final[gripping] == 1 and before[-1].start[gripping] == -1
    assert lift.goal == {"arm_height": 20} and lift.final[elevation] == 20


def test_each_activity_plans_with_its_own_effectors_only():
    world = GripperBlock(4)
    v, e = world.space, {x.name: x for x in world.effectors}
    own = {"distance": ("loc+1", "loc-1"), "aperture": ("aperture+1", "aperture-1"),
           "arm_height": ("arm+1", "arm-1")}
    moves = [Activity(f"{x}{d:+d}", goal={x: Delta(d)},
                      operators=[e[n] for n in own[x]]) for x in own for d in (-1, +1)]
    reach = Activity("Reach", goal={v.distance: 0}, operators=moves)
    grasp = Activity("Grasp", goal={v.aperture: 4}, operators=moves)
    arm = Activity("Arm", goal={v.arm_height: Param("height")},
                   operators=moves)
    root = Activity("Obtain", goal={v.gripping: 1, v.block_elevation: 20},
                    operators=[reach, grasp, arm.bind(height=0), arm.bind(height=20)])
    planner = planner_for(world, root)
    for start in starts(world, 10, seed=3):
        plan = planner.plan(start)
        assert len(plan) == world.min_steps(start, world.default_goal)
        for node, _ in nodes(plan):
            if node.primitive:
                variable = node.operator[:-2]
                assert set(node.operators) <= set(own[variable])


def test_a_changed_goal_is_planned_over_the_same_activities():
    world = GripperBlock(4)
    planner = planner_for(world)
    for start in starts(world, 10, seed=5):
        plan = planner.plan(start, {"gripping": 1})
        assert len(plan) == world.min_steps(start, {"gripping": 1})
        assert "Arm(height=Maximize)" not in plan.operators


def test_a_goal_that_already_holds_needs_no_steps():
    world = GripperBlock(4)
    held = state_of(world, aperture=4, gripping=1, arm_height=20, block_elevation=20)
    plan = planner_for(world).plan(held)
    assert len(plan) == 0 and plan.steps == [] and plan.final == held
    assert "(the goal already holds)" in plan.explain()


# ----------------------------------------------------------------------------- failures


def test_an_activity_whose_goal_cannot_be_reached_is_named():
    world = GripperBlock(4)
    v, e = world.space, {x.name: x for x in world.effectors}
    blind = Activity("Reach", goal={v.distance: 0},
                     operators=[e["aperture+1"], e["aperture-1"]])
    start = state_of(world, aperture=7, gripping=-1, arm_height=3, distance=5)
    with time_limit(10):
        with pytest.raises(PlanningError, match="activity 'Reach' cannot reach its goal "
                                                "distance = 0") as alone:
            planner_for(world, blind).plan(start)
        assert alone.value.difference.variable == "distance"
        root = Activity("Obtain", goal={v.gripping: 1, v.block_elevation: 20},
                        operators=[blind, Activity("Lift", goal={v.arm_height: 20},
                                                   operators=world.effectors)])
        with pytest.raises(PlanningError) as nested:
            planner_for(world, root).plan(start)
    message = str(nested.value)
    assert message.startswith("activity 'Obtain' cannot reach its goal")
    assert "Reach failed: activity 'Reach' cannot reach its goal distance = 0" in message
    assert nested.value.difference.variable == "gripping"


def test_a_goal_the_hierarchy_cannot_express_names_the_root_and_the_difference():
    """Obtain lifting to 10 keeps Lift = Arm(height=Maximize), which overshoots: the
    hierarchy's activities cannot stop the block at 10 (the flat planner can)."""
    world = GripperBlock(4)
    start = state_of(world, aperture=7, gripping=-1, arm_height=3, distance=5)
    with time_limit(10), pytest.raises(PlanningError, match="activity 'Obtain'") as error:
        planner_for(world, obtain(world, elevation=10)).plan(start)
    assert error.value.difference.variable == "block_elevation"
    assert error.value.goal == {"gripping": 1, "block_elevation": 10}


def test_an_exhausted_bound_is_a_planning_error_in_bounded_time():
    world = GripperBlock(4)
    with time_limit(10), pytest.raises(PlanningError, match="max_expansions=3 ran out"):
        planner_for(world, max_expansions=3).plan(state_of(world, aperture=7, arm_height=3,
                                                           gripping=-1, distance=5))


def test_malformed_hierarchies_and_tables_are_rejected():
    world = GripperBlock(4)
    v = world.space
    reach = Activity("Reach", goal={v.distance: 0}, operators=world.effectors)
    mixed = Activity("Obtain", goal={v.gripping: 1}, operators=[reach, world.effectors[0]])
    with pytest.raises(HierarchyError, match="'Obtain' mixes effectors and activities"):
        planner_for(world, mixed)
    partial = DifferenceTable(world.space, ["loc+1", "loc-1"])
    with pytest.raises(HierarchyError, match=r"no entry for.*\['loc\+1', 'loc-1'\]"):
        planner_for(world, reach, table=partial)


# ----------------------------------------------------------------------------- explanations


def test_the_explanation_lists_the_abstract_steps_as_a_tree():
    world = GripperBlock(4)
    plan = planner_for(world).plan(state_of(world, aperture=7, gripping=-1, arm_height=3,
                                            distance=5))
    lines = plan.explain().splitlines()
    assert lines[0] == ("hierarchical plan of 31 steps for Obtain: gripping = 1, "
                        "block_elevation = 20")
    assert lines[2:] == [
        "  Obtain -> gripping = 1, block_elevation = 20 (steps 1-31)",
        "    Reach -> distance = 0 (steps 1-5)",
        "      distance-1 x5 -> distance = 0: loc+1 each (steps 1-5)",
        "    Grasp -> aperture = 4 (steps 6-8)",
        "      aperture-1 x3 -> aperture = 4: aperture-1 each (steps 6-8)",
        "    Arm(height=0) -> arm_height = 0 (steps 9-11), also gripping -1 -> 1",
        "      arm_height-1 x3 -> arm_height = 0: arm-1 each (steps 9-11), also gripping -1 -> 1",
        "    Arm(height=Maximize) -> arm_height = 20 (steps 12-31), also block_elevation 0 -> 20",
        "      arm_height+1 x20 -> arm_height = 20: arm+1 each (steps 12-31), also "
        "block_elevation 0 -> 20",
    ]


def test_the_flattened_plan_explains_every_step_through_the_hierarchy():
    world = GripperBlock(4, solid=True)
    plan = planner_for(world).plan(state_of(world, aperture=9, gripping=-1, arm_height=6,
                                            distance=12))
    flat = plan.flatten()
    text = flat.explain()
    assert flat.method == "hierarchical" and text.startswith(f"plan of {len(plan)} steps")
    for label in TOP:
        assert f"for {label} (to reduce " in text
    covered = set()
    for first, last in re.findall(r"\(steps? (\d+)(?:-(\d+))?,", text):
        covered |= set(range(int(first), int(last or first) + 1))
    assert covered == set(range(1, len(flat) + 1))
    assert flat.to_dict()["length"] == len(plan)


def test_reprs_read_like_constructor_calls():
    world = GripperBlock(4)
    planner = planner_for(world)
    assert repr(planner).startswith("HierarchicalPlanner(Hierarchy('Obtain', GripperBlock(")
    assert repr(planner).endswith(", max_expansions=20000)")
    plan = planner.plan(state_of(world, aperture=4, gripping=-1, arm_height=0, distance=2))
    assert isinstance(plan, HierarchicalPlan)
    assert repr(plan) == ("HierarchicalPlan(space, 'Obtain', 'Obtain', start=(4, -1, 0, 2, 0), "
                          "goal={'gripping': 1.0, 'block_elevation': 20}, "
                          "refinement=['Reach', 'Arm(height=Maximize)'])")
