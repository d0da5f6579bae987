"""Planning to goals on derived quantities: the rod's tip, the arm's end effector.

The planner regresses such a goal into the states where it holds (`World.goal_states`) and
plans by A* under `GoalRegion`'s bound; where its table is exact the plans must be as short as
the worlds' exact oracles (the rod's BFS, the arm's Chebyshev distance) say.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierarl.errors import PlanningError, WorldError
from hierarl.planner import DifferenceTable, GoalRegion, MeansEnds, PlannerAgent
from hierarl.domains import declared_table
from hierarl.domains.rod import generate_rod_task
from hierarl.worlds import GripperBlock, PlanarArm, RodPositioning


def _region(world, goal) -> GoalRegion:
    return GoalRegion(world.space, goal, world.goal_states(goal))


def _free_poses(world: RodPositioning) -> list[tuple]:
    return [s for s in world._states if world.pose_free(s)]


# -- the worlds' regressions ------------------------------------------------------------------

def test_rod_goal_states_are_exactly_the_poses_where_the_tip_touches_the_target():
    world = generate_rod_task(np.random.default_rng(3), 10)
    for goal in (world.default_goal, {"target_x": 5.0, "target_y": 6.5}):
        states = {tuple(r) for r in world.goal_states(goal).tolist()}
        assert states == {s for s in _free_poses(world) if world.goal_holds(s, goal)}
    with pytest.raises(WorldError, match="target_x"):
        world.goal_states({"x": 1})


def test_arm_goal_states_cover_every_configuration_within_the_radius_and_none_for_joint_goals():
    arm = PlanarArm((0.5, 0.4), resolution=20.0, limit=4, radius=0.12, target=(2, -1))
    goal = {"target_x": 0.3, "target_y": 0.5}
    states = {tuple(r) for r in arm.goal_states(goal).tolist()}
    every = [tuple(q) for q in arm._grid.tolist()]
    assert states == {q for q in every if arm.goal_holds(q, goal)}
    assert arm.goal_states(arm.joint_goal()) is None
    with pytest.raises(WorldError, match="joint angles"):
        arm.goal_states({"q7": 1})


def test_worlds_whose_goals_are_on_state_variables_enumerate_no_goal_states():
    assert GripperBlock().goal_states({"distance": 0}) is None


# -- the bound -------------------------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_the_region_bound_is_admissible_and_consistent_on_the_arm(seed):
    """Never above the oracle; one step lowers it by at most 1 (so A* is optimal)."""
    arm = PlanarArm((0.5, 0.4, 0.3), resolution=20.0, limit=6, radius=0.1, speeds=(1, 2, 1),
                    target=(2, -2, 1))
    rng = np.random.default_rng(seed)
    goal = {"target_x": float(rng.uniform(-0.8, 0.8)), "target_y": float(rng.uniform(-0.8, 0.8))}
    region = _region(arm, goal)
    steps = [declared_table(arm).step_sizes(v.name) for v in arm.space]
    q = tuple(int(v) for v in rng.integers(-6, 7, 3))
    h = region.lower_bound(q, steps)
    optimal = arm.min_steps(q, goal)
    assert optimal is None or h <= optimal  # unreachable: any bound is below infinity
    for e in arm.effectors:
        assert region.lower_bound(arm.model(q, e.index), steps) >= h - 1


def test_the_region_bound_is_the_chebyshev_oracle_on_the_arm_and_admissible_on_the_rod():
    arm = PlanarArm()
    steps = [declared_table(arm).step_sizes(v.name) for v in arm.space]
    region = _region(arm, arm.default_goal)
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = arm.reset(rng)
        assert region.lower_bound(q, steps) == arm.min_steps(q, arm.default_goal)
    rod = generate_rod_task(np.random.default_rng(1), 10)
    table = DifferenceTable.from_model(rod)
    steps = [table.step_sizes(v.name) for v in rod.space]
    region = _region(rod, rod.default_goal)
    depths = rod.goal_depths()
    for s in _free_poses(rod)[::7]:
        d = depths[rod._row(s)]
        if d >= 0:
            assert region.lower_bound(s, steps) <= d


# -- optimal plans ---------------------------------------------------------------------------

@settings(max_examples=12, deadline=None)
@given(task=st.integers(0, 10_000), size=st.sampled_from([8, 10, 12]),
       layout=st.sampled_from(["homing", "triangle"]))
def test_model_planner_reaches_generated_rod_tasks_in_the_bfs_oracles_steps(task, size, layout):
    world = generate_rod_task(np.random.default_rng(task), size, layout)
    agent = PlannerAgent.for_world(world, "model", np.random.default_rng(0))
    steps, success, info = agent.reach(world, world.start, world.default_goal)
    assert success and info["surprises"] == 0
    assert steps == world.min_steps(world.start, world.default_goal)


def test_model_planner_is_optimal_on_a_rod_task_from_every_sampled_start_and_to_other_points():
    world = generate_rod_task(np.random.default_rng(7), 10, n_obstacles=3)
    planner = MeansEnds(DifferenceTable.from_model(world))
    rng = np.random.default_rng(1)
    poses = _free_poses(world)
    for goal in (world.default_goal, {"target_x": 5.0, "target_y": 5.0}):
        region = _region(world, goal)
        for i in rng.choice(len(poses), 15, replace=False):
            start = poses[i]
            optimal = world.bfs_min_steps(start, goal)
            if optimal is None:
                continue
            plan = planner.plan(start, goal, region)
            assert len(plan) == optimal
            assert world.goal_holds(plan.final, goal)
            state = world.set_state(start)
            for step in plan:
                state = world.step(world.effector(step.operator).index)
                assert state == step.predicted


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), speeds=st.sampled_from([(1, 1, 1), (2, 1, 3)]),
       locked=st.sampled_from([(), (1,)]))
def test_declared_arm_planner_reaches_target_points_in_the_chebyshev_oracles_steps(seed, speeds,
                                                                                   locked):
    rng = np.random.default_rng(seed)
    target = tuple(int(v) for v in rng.integers(-12, 13, 3))
    arm = PlanarArm(target=target, speeds=speeds, locked=locked)
    start = arm.reset(rng)
    # a second point: the end effector of another configuration the locked joint allows
    other = tuple(target[j] if j in locked else int(v)
                  for j, v in enumerate(rng.integers(-12, 13, 3)))
    planner = MeansEnds(declared_table(arm))
    for goal in (arm.default_goal, dict(zip(("target_x", "target_y"), arm.end_effector(other)))):
        optimal = arm.min_steps(start, goal)
        if optimal is None:
            with pytest.raises(PlanningError):
                planner.plan(start, goal, _region(arm, goal))
            continue
        plan = planner.plan(start, goal, _region(arm, goal))
        assert len(plan) == optimal and arm.goal_holds(plan.final, goal)


def test_declared_arm_table_predicts_what_the_arm_does():
    for arm in (PlanarArm(), PlanarArm(speeds=(2, 3, 1), locked=(1,), limit=10)):
        table = declared_table(arm)
        rng = np.random.default_rng(0)
        for _ in range(300):
            q = tuple(int(v) for v in rng.integers(-arm.limit, arm.limit + 1, 3))
            for e in arm.effectors:
                assert table.predict(q, e.name) == arm.model(q, e.index)


def test_model_table_planner_on_a_small_arm_is_at_efficiency_one():
    arm = PlanarArm((0.5, 0.4), resolution=20.0, limit=6, radius=0.1, target=(2, -3))
    agent = PlannerAgent.for_world(arm, "model", np.random.default_rng(0))
    rng = np.random.default_rng(5)
    for _ in range(20):
        start = arm.reset(rng)
        steps, success, _ = agent.reach(arm, start, arm.default_goal)
        assert success and steps == arm.min_steps(start, arm.default_goal)


def test_a_region_plan_explains_itself_against_the_goal_state_it_chose():
    world = generate_rod_task(np.random.default_rng(0), 10)
    plan = MeansEnds(DifferenceTable.from_model(world)).plan(
        world.start, world.default_goal, _region(world, world.default_goal))
    text = plan.explain()
    final = world.space.as_dict(plan.final)
    assert plan.method == "search"
    assert "target_x" in text and f"x == {final['x']:g}" in text
    assert f"angle == {final['angle']:g}" in text


def test_region_plan_at_the_goal_is_empty():
    world = generate_rod_task(np.random.default_rng(0), 10)
    inside = tuple(world.goal_states(world.default_goal)[0].tolist())
    plan = MeansEnds(DifferenceTable.from_model(world)).plan(
        inside, world.default_goal, _region(world, world.default_goal))
    assert len(plan) == 0


# -- failures --------------------------------------------------------------------------------

def test_a_table_that_moves_nothing_fails_naming_the_variables():
    world = generate_rod_task(np.random.default_rng(0), 10)
    empty = DifferenceTable(world.space, [e.name for e in world.effectors])
    with pytest.raises(PlanningError, match=r"no operator in it changes \[.*'x'"):
        MeansEnds(empty).plan(world.start, world.default_goal,
                              _region(world, world.default_goal))


def test_an_unreachable_point_fails_clearly():
    arm = PlanarArm()
    far = {"target_x": 5.0, "target_y": 5.0}  # beyond the arm's 0.9 m reach
    with pytest.raises(PlanningError, match="no state of the world meets it"):
        MeansEnds(declared_table(arm)).plan(arm.target, far, _region(arm, far))


def test_a_goal_region_with_bad_rows_is_refused():
    arm = PlanarArm()
    with pytest.raises(PlanningError, match="rows of 3 values"):
        GoalRegion(arm.space, arm.default_goal, np.zeros((2, 2)))
    with pytest.raises(PlanningError, match="non-finite"):
        GoalRegion(arm.space, arm.default_goal, np.full((1, 3), np.nan))


def test_the_agent_says_when_a_world_cannot_regress_a_goal_off_its_variables():
    world = GripperBlock()
    agent = PlannerAgent.for_world(world, "declared", np.random.default_rng(0))
    with pytest.raises(PlanningError, match="does not enumerate the states"):
        agent.reach(world, world.reset(np.random.default_rng(0)), {"tip_x": 1.0})


def test_learned_planner_on_the_rod_is_seeded_and_reaches_the_goal():
    world = generate_rod_task(np.random.default_rng(0), 10)
    runs = []
    for _ in range(2):
        agent = PlannerAgent.for_world(world, "learned", np.random.default_rng(3))
        runs.append([agent.reach(world, world.start, world.default_goal, 3000)[:2]
                     for _ in range(3)])
    assert runs[0] == runs[1]
    assert all(success for _, success in runs[0][1:])
