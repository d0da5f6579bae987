"""State as a list of elements: the obstructed gripper, element kinds, the element-aware agent."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hierarl.errors import SpecError, WorldError
from hierarl.planner import PlannerAgent
from hierarl.domains.gripper import gripper_table
from hierarl.planner.elements import (KINDS, OBSTRUCTION, ElementAwareAgent, Guard,
                                      with_elements)
from hierarl.domains.gripper.world import GripperBlock
from hierarl.worlds import Element, ObstructedGripper

GOAL = {"gripping": 1, "block_elevation": 20}
START = (7, -1, 3, 20, 0)  # beyond the barrier, arm below it
TOWARD, AWAY = 0, 1


def _world(**schedule) -> ObstructedGripper:
    return ObstructedGripper(at=12, height=8, **schedule)


def _state_after(world, start, steps: int):
    """Where an element-aware agent is after `steps` steps of a trial in `world`."""
    agent = ElementAwareAgent(gripper_table(world), np.random.default_rng(0))
    agent.reach(world, start, GOAL, max_steps=steps)
    return world.state


# -- the world ----------------------------------------------------------------------------
def test_barrier_blocks_crossing_below_its_height():
    w = _world()
    assert w.elements() == [Element("obstruction", at=12, height=8)]
    w.set_state((4, -1, 7, 13, 0))
    assert w.step(TOWARD) == (4, -1, 7, 13, 0)          # blocked onto it
    w.set_state((4, -1, 8, 13, 0))
    assert w.step(TOWARD) == (4, -1, 8, 12, 0)          # carried over
    w.set_state((4, -1, 0, 12, 0))
    assert w.step(AWAY) == (4, -1, 0, 12, 0)            # blocked back past it
    assert w.step(TOWARD) == (4, -1, 0, 11, 0)          # elsewhere the track is free
    w.set_state((4, -1, 0, 14, 0))
    assert w.step(TOWARD) == (4, -1, 0, 13, 0)


def test_schedule_and_clock():
    w = _world(appears=2, disappears=4)
    w.set_state((4, -1, 0, 15, 0))
    seen = []
    for _ in range(5):
        seen.append(bool(w.elements()))
        w.step(TOWARD)
    assert seen == [False, False, True, True, False]
    assert w.state == (4, -1, 0, 12, 0)  # 15 -> 14 -> 13, blocked twice, 13 -> 12
    w.set_state((4, -1, 0, 14, 0))       # a new trial restarts the clock
    assert w.elements() == []
    assert not _world(appears=None).elements()


def test_repr_and_validation():
    w = _world(appears=3)
    assert repr(w) == ("ObstructedGripper(block_width=4, solid=False, start_distance=(1, 25), "
                       "start_aperture=(4, 10), start_arm=(0, 20), at=12, height=8, appears=3, "
                       "disappears=None)")
    assert repr(Element("obstruction", at=12, height=8)) == "Element('obstruction', at=12, height=8)"
    for bad in ({"at": 25}, {"height": 0}, {"appears": 3, "disappears": 3},
                {"appears": None, "disappears": 5}):
        with pytest.raises(WorldError):
            ObstructedGripper(**bad)


@pytest.mark.parametrize("solid", [False, True])
def test_min_steps_matches_bfs_with_the_barrier(solid):
    w = ObstructedGripper(at=12, height=8, solid=solid)
    goal = {"gripping": 1, "block_elevation": 2}
    for a, h, d in itertools.product((0, 4, 10), (0, 7, 8, 20), (1, 12, 13, 14, 25)):
        s = (a, -1, h, d, 0)
        assert w.min_steps(s, goal) == w.bfs_min_steps(s, goal), s
    assert w.min_steps((4, -1, 0, 20, 0), GOAL) == GripperBlock().min_steps(
        (4, -1, 0, 20, 0), GOAL) + 16


# -- element kinds ------------------------------------------------------------------------
def test_with_elements_guards_the_moves_and_leaves_the_base_alone():
    w = _world()
    base = gripper_table(w)
    size = len(base)
    model = with_elements(base, KINDS, w.elements())
    assert len(base) == size
    for s in [(4, -1, 7, 13, 0), (4, -1, 8, 13, 0), (4, -1, 0, 12, 0), (4, -1, 0, 20, 0)]:
        for op in ("loc+1", "loc-1"):
            assert model.predict(s, op) == w.model(s, op), (s, op)
    assert base.predict((4, -1, 7, 13, 0), "loc+1") == (4, -1, 7, 12, 0)
    assert repr(OBSTRUCTION) == "ElementKind('obstruction', _obstruction_guards)"


def test_with_elements_errors():
    base = gripper_table(_world())
    with pytest.raises(SpecError, match="known kinds"):
        with_elements(base, KINDS, [Element("second_block", at=3)])
    with pytest.raises(SpecError, match="must be an"):
        Guard("loc+1", "distance >= 3", ())


# -- agents -------------------------------------------------------------------------------
@pytest.mark.parametrize("appears", [0, 4, 9])
def test_aware_agent_replans_once_and_is_optimal_from_the_appearance(appears):
    w = _world(appears=appears)
    agent = ElementAwareAgent(gripper_table(w), np.random.default_rng(0))
    steps, ok, info = agent.reach(w, START, GOAL)
    at_appearance = _state_after(_world(appears=None), START, appears)
    assert ok and info["surprises"] == 0
    assert steps == appears + _world().min_steps(at_appearance, GOAL)
    assert info["element_changes"] == 1
    assert info["element_replans"] == (1 if appears else 0)


def test_unaware_agent_is_surprised_over_and_over():
    """The plain planner learns the barrier one blocked state at a time ("lethargic
    replanning"): it gets there, but with a surprise and a replan for every blocked move."""
    w = _world(appears=4)
    steps, ok, info = PlannerAgent(gripper_table(w), np.random.default_rng(0)).reach(
        w, START, GOAL)
    aware, _, _ = ElementAwareAgent(gripper_table(w), np.random.default_rng(0)).reach(
        w, START, GOAL)
    assert ok and info["surprises"] > 10 and info["replans"] == info["surprises"]
    assert steps > 2 * aware


def test_agent_returns_to_the_plain_plan_when_the_element_goes():
    w = _world(appears=4, disappears=12)
    agent = ElementAwareAgent(gripper_table(w), np.random.default_rng(0))
    steps, ok, info = agent.reach(w, START, GOAL)
    assert ok and info["element_changes"] == 2 and info["element_replans"] == 2
    assert agent.table is agent.base
    at_removal = _state_after(_world(appears=4, disappears=12), START, 12)
    assert steps == 12 + GripperBlock().min_steps(at_removal, GOAL)


def test_plans_over_the_elements_present_are_optimal():
    """By search: GPS's largest-difference-first would lower the arm before the barrier."""
    w = _world()
    agent = ElementAwareAgent(gripper_table(w), np.random.default_rng(0))
    for a, h, d in itertools.product((4, 7, 10), range(0, 21, 4), range(1, 26, 4)):
        s = (a, -1, h, d, 0)
        steps, ok, info = agent.reach(w, s, GOAL)
        assert ok and info["surprises"] == 0 and steps == w.min_steps(s, GOAL), s


def test_a_recurring_element_keeps_its_model_and_a_plain_world_plans_plainly():
    w = _world()
    agent = ElementAwareAgent(gripper_table(w), np.random.default_rng(0))
    agent.reach(w, START, GOAL)
    model = agent.table
    agent.reach(_world(appears=None), START, GOAL)
    assert agent.table is agent.base
    agent.reach(w, START, GOAL)
    assert agent.table is model and agent.element_changes == 3
    plain = GripperBlock()      # no elements(): the base model, optimal
    steps, success, _ = agent.reach(plain, START, GOAL)
    assert success and steps == plain.min_steps(START, GOAL) and agent.table is agent.base
