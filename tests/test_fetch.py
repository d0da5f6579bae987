"""`FetchGripper`: the gripper's physics plus carrying, its oracle, the planner and the Fetch
hierarchy on it."""

from __future__ import annotations

import numpy as np
import pytest

import hierarl as hr
from hierarl.examples import obtain
from hierarl.domains.gripper.fetch_hierarchy import fetch
from hierarl.planner import Planner
from hierarl.planner import DifferenceTable, PlannerAgent
from hierarl.domains import declared_table
from hierarl.planner.table import _reachable
from hierarl.domains import world_class
from hierarl.worlds import FetchGripper, GripperBlock

from _support import goal_distances

# state layout: the gripper's five, then the block's place on the line
A, G, H, D, B = 0, 1, 2, 3, 5
TOWARD, AWAY, OPEN, CLOSE, UP, DOWN = "loc+1", "loc-1", "aperture+1", "aperture-1", "arm+1", "arm-1"
FETCH = {"gripping": 1, "block_position": 0}
GOALS = [FETCH, {"gripping": 1, "block_elevation": 20}, {"gripping": 1, "block_elevation": 7},
         {"gripping": 1, "block_position": 9, "block_elevation": 3}]


def S(a, g, h, d, z=0, b=None):
    """A state; the block's place defaults to the distance (the agent at its start point)."""
    return (a, g, h, d, z, d if b is None else b)


def states_of(world, n, rng) -> list[tuple]:
    """`n` states the world can reach, drawn uniformly from each kind: not gripping (any
    aperture, arm, distance and place, the block on the floor, but not in the grip
    configuration, which grips at once), and gripping (the aperture at the width, at the
    block, the block at the arm's height, anywhere on the line)."""
    out = []
    while len(out) < n:
        a, h, d, b = (int(x) for x in rng.integers(0, [11, 21, 26, 26]))
        if rng.random() < 0.2:
            out.append((world.block_width, 1, h, 0, h, b))
        elif not (a == world.block_width and h == 0 and d == 0):
            out.append((a, -1, h, d, 0, b))
    return out


# ------------------------------------------------------------------------------------- oracle


@pytest.mark.slow
@pytest.mark.parametrize("width, solid", [(4, False), (2, True)])
def test_min_steps_closed_form_equals_bfs_for_every_start_state(width, solid):
    """The whole space (about 157,000 reachable states): some 20 s a width."""
    world = FetchGripper(width, solid=solid)
    starts = list(world.start_states())
    assert len(starts) == 25 * (11 - width) * 21
    for goal, dist in zip(GOALS, goal_distances(world, starts, GOALS)):
        assert all(world.min_steps(s, goal) == dist[s] for s in starts), goal


def test_fetching_from_a_start_takes_twice_the_distance_plus_grasp_and_lower():
    world = FetchGripper(4)
    for s in world.start_states():
        assert world.min_steps(s, FETCH) == 2 * s[D] + abs(s[A] - 4) + s[H]


@pytest.mark.parametrize("width, solid", [(2, False), (4, True), (7, False)])
def test_min_steps_equals_the_worlds_own_bfs_from_every_reduced_start_state(width, solid):
    world = FetchGripper(width, solid=solid, start_distance=(0, 3), start_aperture=(0, 10),
                         start_arm=(0, 2))
    for s in world.start_states():
        for goal in (FETCH, {"gripping": 1, "block_elevation": 2},
                     {"gripping": 1, "block_position": 4, "block_elevation": 1}):
            assert world.min_steps(s, goal) == world.bfs_min_steps(s, goal), (s, goal)


def test_min_steps_while_gripping_is_the_carry_plus_the_arm_travel():
    world = FetchGripper(4)
    for h, b in [(0, 0), (2, 5), (20, 3)]:
        s = S(4, 1, h, 0, h, b)
        for goal in GOALS:
            assert world.min_steps(s, goal) == world.bfs_min_steps(s, goal)
        assert world.min_steps(s, FETCH) == b


def test_other_goals_fall_back_to_search():
    world = FetchGripper(4)
    s = S(7, -1, 3, 9)
    # not asking for the grip: fetching it the same way is still the fastest
    assert world.min_steps(s, {"block_position": 0}) == 9 + 3 + 3 + 9
    assert world.min_steps(s, {"block_position": 9, "distance": 0}) == 9


def test_obtain_is_the_grippers_task_unchanged():
    fetch_world, gripper = FetchGripper(4), GripperBlock(4)
    for goal in GOALS[1:3]:
        assert all(fetch_world.min_steps(s + (s[D],), goal) == gripper.min_steps(s, goal)
                   for s in gripper.start_states())
    rng_f, rng_g = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(200):
        start = gripper.reset(rng_g)
        assert fetch_world.reset(rng_f) == start + (start[D],)


# ------------------------------------------------------------------------------------ physics


@pytest.mark.parametrize("solid", [False, True])
def test_the_first_five_variables_follow_the_gripper_exactly(solid):
    """Carrying changes only the block's place: on the gripper's variables every step is the
    gripper's."""
    world, gripper = FetchGripper(3, solid=solid), GripperBlock(3, solid=solid)
    for s in states_of(world, 3000, np.random.default_rng(0)):
        for e in world.effectors:
            assert world.model(s, e.index)[:5] == gripper.model(s[:5], e.index), (s, e)


def test_moves_while_gripping_carry_the_block():
    world = FetchGripper(4)
    s = S(4, 1, 6, 0, 6, 10)
    assert world.model(s, TOWARD) == S(4, 1, 6, 0, 6, 11)
    assert world.model(s, AWAY) == S(4, 1, 6, 0, 6, 9)
    assert world.model(S(4, 1, 0, 0, 0, 0), AWAY) == S(4, 1, 0, 0, 0, 0)     # at the start
    assert world.model(S(4, 1, 0, 0, 0, 25), TOWARD) == S(4, 1, 0, 0, 0, 25)  # at the end


def test_the_block_moves_only_while_gripped():
    world = FetchGripper(4)
    for s in states_of(world, 3000, np.random.default_rng(1)):
        for e in world.effectors:
            t = world.model(s, e.index)
            if t[B] != s[B]:
                assert s[G] == 1 and e.name in (TOWARD, AWAY) and t[D] == 0


def test_a_released_block_stays_where_it_was_carried():
    world = FetchGripper(4)
    world.set_state(S(4, -1, 0, 1))          # one step from the block at 1
    world.step(world.effector(TOWARD).index)  # arrive and grip
    assert world.state == S(4, 1, 0, 0, 0, 1)
    world.step(world.effector(AWAY).index)    # carry it to the start
    assert world.state == S(4, 1, 0, 0, 0, 0) and world.goal_holds(world.state, FETCH)
    world.step(world.effector(OPEN).index)    # release
    world.step(world.effector(AWAY).index)    # and walk away, behind the start
    assert world.state == S(5, -1, 0, 1, 0, 0)


def test_world_is_registered_with_its_goal_space_and_repr():
    world = world_class("fetch")()
    assert isinstance(world, FetchGripper) and world.name == "fetch"
    assert world.space.names == GripperBlock().space.names + ["block_position"]
    assert world.default_goal == FETCH
    assert world.state == tuple(world.space.low) and len(world.state) == 6
    assert repr(FetchGripper(6, solid=True)).startswith("FetchGripper(block_width=6, solid=True")
    with pytest.raises(hr.WorldError, match="block_width"):
        FetchGripper(11)


# ------------------------------------------------------------------------------------ planner


@pytest.mark.parametrize("solid", [False, True])
def test_the_declared_table_predicts_the_model(solid):
    world = FetchGripper(4, solid=solid)
    declared = declared_table(world)
    for s in states_of(world, 4000, np.random.default_rng(2)):
        for e in world.effectors:
            assert declared.predict(s, e.name) == world.model(s, e.index), (s, e)


@pytest.fixture(scope="module")
def model_table():
    """Derived from the model over every reachable state: some 5 s, so its tests are slow."""
    return DifferenceTable.from_model(FetchGripper(4))


@pytest.mark.slow
def test_the_derived_table_predicts_the_model_on_every_reachable_state(model_table):
    world = FetchGripper(4)
    states = _reachable(world, world.start_states())
    assert all(model_table.predict(s, e.name) == world.model(s, e.index)
               for s in states for e in world.effectors)


@pytest.mark.parametrize("solid", [False, True])
def test_the_declared_planner_fetches_with_efficiency_one_from_every_start_state(solid):
    world = FetchGripper(4, solid=solid, start_arm=(0, 2))
    agent = Planner("declared")(world, np.random.default_rng(0), 1000)
    assert agent.goal == FETCH
    for trial, start in enumerate(world.start_states()):
        outcome = agent.run_trial(start, trial)
        assert outcome.success and outcome.steps == world.min_steps(start, FETCH), start
    assert agent.exploration_steps == 0 and agent.surprises == 0


@pytest.mark.slow
def test_the_model_planner_fetches_optimally_too(model_table):
    world = FetchGripper(4)
    agent = PlannerAgent(model_table, np.random.default_rng(0), mode="model")
    for start in world.start_states():
        steps, success, info = agent.reach(world, start, FETCH)
        assert success and steps == world.min_steps(start, FETCH), start
        assert info["exploration_steps"] == 0


def test_a_planner_factory_goal_overrides_the_worlds():
    world = FetchGripper(4)
    lift = {"gripping": 1, "block_elevation": 20}
    run = hr.run_trials(world, Planner("declared", lift), trials=5, seed=0)
    assert run.agent.goal == lift
    for r in run.records:
        start = tuple(r["start"].values())
        assert r["min_steps"] == world.min_steps(start, lift) != world.min_steps(start, FETCH)
        assert r["efficiency"] == 1.0


# ---------------------------------------------------------------------------------- hierarchy


def test_fetch_hierarchy_adopts_every_obtain_learner_it_shares():
    world = FetchGripper(4)
    spec = hr.QSpec(approximator=hr.LinearLMS)
    trained = hr.run_trials(world, obtain(world), trials=10, seed=0, spec=spec).agent
    fresh = hr.PersistentExecutor(hr.Hierarchy(fetch(world), world), spec,
                                  np.random.default_rng(0))
    taken = fresh.adopt_learners(trained)
    assert sorted(taken) == sorted(set(trained.nodes) - {"Obtain"})
    assert sorted(set(fresh.nodes) - set(taken)) == ["Carry", "Fetch", "block_position+1",
                                                      "block_position-1"]
    assert fresh.root_goal(S(5, -1, 3, 8)) == {"gripping": 1, "block_position": 0}
