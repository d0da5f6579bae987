"""The lattice planner reaches the goal point and replans when an obstacle appears."""

import numpy as np
import pytest

from hierarl.errors import SpecError, WorldError
from hierarl.experiments import TrialRun
from hierarl.planner.lattice import LatticePlanner, LatticePlannerFactory
from hierarl.worlds import GripperBlock, Navigation
from hierarl.worlds.base import Element
from hierarl.worlds.navigation_obstacles import AppearingObstacles

WALL = Element("box", x=5.0, y=5.0, width=0.6, height=4.0)


def test_an_obstacle_appearing_on_the_path_is_replanned_around_and_the_goal_reached():
    world = AppearingObstacles("empty", goal=(9.0, 5.0), obstacles=[WALL], appears=3)
    world.reset(np.random.default_rng(0))
    agent = LatticePlanner(world, np.random.default_rng(0), max_steps=500)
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
    run = TrialRun(world, LatticePlannerFactory(), trials=5, seed=seed, max_steps=500)
    records = [run.step() for _ in range(5)]
    reached = [r for r in records if r["min_steps"] is not None]
    assert reached and all(r["success"] and r["efficiency"] == 1.0 for r in reached)
    assert run.config["agent"] == "planner:lattice"


def test_the_planner_refuses_a_world_that_is_not_navigation_and_bad_appears():
    with pytest.raises(SpecError, match="Navigation"):
        LatticePlanner(GripperBlock(), np.random.default_rng(0), 100)
    with pytest.raises(WorldError, match="appears"):
        AppearingObstacles("empty", obstacles=[WALL], appears=-1)


def test_a_world_with_obstacles_and_its_planner_pickle_and_plan_the_same():
    import pickle

    world = AppearingObstacles("random", seed=2, obstacles=[WALL], appears=0)
    start = world.reset(np.random.default_rng(1))
    copy = pickle.loads(pickle.dumps(world))
    assert copy.elements() == world.elements() and WALL in copy.elements()
    assert copy.min_steps(start, copy.default_goal) == world.min_steps(start, world.default_goal)
