"""The lattice planner reaches the goal point and replans when an obstacle appears."""

import numpy as np
import pytest

from hierarl.errors import SpecError, WorldError
from hierarl.experiments import TrialRun
from hierarl.domains.navigation.planner import LatticePlannerAgent, LatticePlanner
from hierarl.worlds import GripperBlock, Navigation
from hierarl.worlds.base import Element
from hierarl.domains.navigation.obstacles import AppearingObstacles

WALL = Element("box", x=5.0, y=5.0, width=0.6, height=4.0)


def test_an_obstacle_appearing_on_the_path_is_replanned_around_and_the_goal_reached():
    world = AppearingObstacles("empty", goal=(9.0, 5.0), obstacles=[WALL], appears=3)
    world.reset(np.random.default_rng(0))
    agent = LatticePlannerAgent(world, np.random.default_rng(0), max_steps=500)
    start = world.set_pose(1.0, 5.0, 0.0)
    outcome = agent.run_trial(start, 0)
    assert outcome.success
    assert outcome.info["plans"] == 2 and outcome.info["replans"] == 1
    assert WALL in world.elements()
    free = Navigation("empty", goal=(9.0, 5.0))
    assert outcome.steps > free.min_steps(start, free.default_goal)


def test_the_oracle_of_appearing_obstacles_counts_them_from_the_start():
    world = AppearingObstacles("empty", goal=(9.0, 5.0), obstacles=[WALL], appears=3)
    world.reset(np.random.default_rng(0))
    start = world.set_pose(1.0, 5.0, 0.0)
    assert WALL not in world.elements()
    walled = Navigation("empty", goal=(9.0, 5.0))
    walled.add_obstacle(WALL)
    assert world.min_steps(start, world.default_goal) == walled.min_steps(start, walled.default_goal)
    assert WALL not in world.elements()


@pytest.mark.parametrize("seed", range(3))
def test_in_a_trial_run_every_trial_reaches_the_goal_at_the_oracle_length(seed):
    world = Navigation("random", n_obstacles=6, seed=seed)
    run = TrialRun(world, LatticePlanner(), trials=5, seed=seed, max_steps=500)
    records = [run.step() for _ in range(5)]
    reached = [r for r in records if r["min_steps"] is not None]
    assert reached and all(r["success"] and r["efficiency"] == 1.0 for r in reached)
    assert run.config["agent"] == "planner:lattice"


def test_the_planner_refuses_a_world_that_is_not_navigation_and_bad_appears():
    with pytest.raises(SpecError, match="Navigation"):
        LatticePlannerAgent(GripperBlock(), np.random.default_rng(0), 100)
    with pytest.raises(WorldError, match="appears"):
        AppearingObstacles("empty", obstacles=[WALL], appears=-1)


def test_a_world_with_obstacles_and_its_planner_pickle_and_plan_the_same():
    import pickle

    world = AppearingObstacles("random", seed=2, obstacles=[WALL], appears=0)
    start = world.reset(np.random.default_rng(1))
    copy = pickle.loads(pickle.dumps(world))
    assert copy.elements() == world.elements() and WALL in copy.elements()
    assert copy.min_steps(start, copy.default_goal) == world.min_steps(start, world.default_goal)


def test_a_robot_an_obstacle_appears_on_backs_out_and_never_enters_another_shape():
    world = Navigation("empty")
    world.set_pose(5.0, 5.0, 0.0)
    disc = world.add_obstacle(Element("disc", x=5.3, y=5.0, radius=0.4))   # on the robot
    assert not world.clear_at(5.0, 5.0)
    blocked = world.step(0)                                                   # into the disc
    assert blocked[11] == 1 and blocked[8:10] == (5.0, 5.0)
    assert world.step(3)[11] == 1                      # heading 60: still closer, blocked
    state = world.step(3)                              # heading 120: away from it
    assert state[11] == 0
    disc_gap = lambda s: np.hypot(s[8] - disc.x, s[9] - disc.y) - disc.radius
    assert disc_gap(state) > disc_gap(blocked)
    world.add_obstacle(Element("box", x=float(state[8]), y=float(state[9]) - 0.55, width=2.0,
                               height=0.4))                                   # a second one
    for effector in np.random.default_rng(0).integers(0, 5, 200):
        before = world.state
        after = world.step(int(effector))
        if not world.clear_at(before[8], before[9]):
            continue
        assert world.clear_at(after[8], after[9])         # once free, never inside again


def test_the_planner_backs_out_when_an_obstacle_appears_on_the_robot_and_reaches_the_goal():
    on_robot = Element("disc", x=3.0, y=5.2, radius=0.5)
    world = AppearingObstacles("empty", goal=(9.0, 5.0), obstacles=[on_robot], appears=10)
    world.reset(np.random.default_rng(0))
    agent = LatticePlannerAgent(world, np.random.default_rng(0), max_steps=500)
    outcome = agent.run_trial(world.set_pose(1.0, 5.0, 0.0), 0)     # at (3, 5) after 10 steps
    assert outcome.success and outcome.info["replans"] == 1
    assert outcome.info["failed_plans"] == 0 and "failure" not in outcome.info


def test_a_walled_in_robot_fails_its_trial_with_the_planning_error_recorded():
    pen = [Element("box", x=x, y=y, width=w, height=h) for x, y, w, h in
           ((4.0, 5.0, 0.2, 2.4), (6.0, 5.0, 0.2, 2.4), (5.0, 4.0, 2.4, 0.2), (5.0, 6.0, 2.4, 0.2))]
    world = AppearingObstacles("empty", goal=(9.0, 9.0), obstacles=pen, appears=2)
    world.reset(np.random.default_rng(0))
    agent = LatticePlannerAgent(world, np.random.default_rng(0), max_steps=40)
    outcome = agent.run_trial(world.set_pose(4.6, 5.0, 0.0), 0)
    assert not outcome.success and outcome.steps == 40
    assert outcome.info["failed_plans"] == 1 and outcome.info["exploration_steps"] == 38
    assert outcome.info["failure"].startswith("no lattice path from pose")
