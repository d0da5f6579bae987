"""The pose-lattice oracle: its paths are executable in exactly the steps it reports."""

import math

import numpy as np
import pytest

from hierarl.errors import PlanningError, WorldError
from hierarl.worlds import Navigation
from hierarl.worlds.base import Element
from hierarl.domains.navigation.lattice import PoseLattice


def _execute(world, start, effectors):
    world.set_state(start)
    states = [world.step(e) for e in effectors]
    return states


@pytest.mark.parametrize("seed", range(6))
def test_the_lattice_path_reaches_the_goal_in_exactly_min_steps_on_random_arenas(seed):
    rng = np.random.default_rng(seed)
    world = Navigation("random", seed=seed, n_obstacles=int(rng.integers(3, 10)))
    goal = world.default_goal
    for _ in range(4):
        start = world.reset(rng)
        path = PoseLattice(world).search(start, goal)
        if path is None:  # a start walled in by obstacles; then so is the oracle
            assert world.min_steps(start, goal) is None
            continue
        assert world.min_steps(start, goal) == len(path)
        states = _execute(world, start, path.effectors)
        assert [(s[8], s[9], s[10]) for s in states] == list(path.poses)
        assert not any(world.goal_holds(s, goal) for s in [start, *states[:-1]])
        assert world.goal_holds(states[-1], goal) if states else world.goal_holds(start, goal)


def test_no_path_is_shorter_than_the_straight_line_bound():
    world = Navigation("empty")
    start = world.set_pose(1.0, 1.0, 45.0)
    steps = world.min_steps(start, world.default_goal)
    gap = math.hypot(9 - 1, 9 - 1) - world.goal_radius
    assert math.ceil(gap / world.step_length) <= steps <= math.ceil(gap / world.step_length) + 1


def test_an_obstacle_on_the_straight_line_lengthens_the_path_and_the_path_avoids_it():
    world = Navigation("empty")
    start = world.set_pose(1.0, 5.0, 0.0)
    goal = {"x": 9.0, "y": 5.0}
    free = world.min_steps(start, goal)
    world.add_obstacle(Element("box", x=5.0, y=5.0, width=1.0, height=3.0))
    path = PoseLattice(world).search(start, goal)
    assert len(path) > free
    states = _execute(world, start, path.effectors)
    assert world.goal_holds(states[-1], goal)


def test_a_start_in_the_goal_is_zero_steps_and_other_goals_have_no_oracle():
    world = Navigation("empty", goal=(5.0, 5.0))
    start = world.set_pose(5.1, 5.0, 0.0)
    assert world.min_steps(start, world.default_goal) == 0
    assert world.min_steps(start, {"heading": 90.0}) is None
    with pytest.raises(WorldError, match="x and y only"):
        PoseLattice(world).search(start, {"heading": 90.0})


def test_a_walled_in_goal_is_none_and_the_bound_is_a_planning_error():
    world = Navigation("loop", goal=(5.0, 5.0))  # inside the inner walled block
    start = world.set_pose(1.0, 1.0, 0.0)
    with pytest.raises(PlanningError, match="expanded more than 50"):
        PoseLattice(world, max_expanded=50).search(start, world.default_goal)
    assert world.min_steps(start, world.default_goal) is None


@pytest.mark.parametrize("cell", [0, -1.0, float("nan"), "a"])
def test_a_bad_cell_is_refused_by_name(cell):
    with pytest.raises(WorldError, match="cell"):
        PoseLattice(Navigation("empty"), cell=cell)
