"""`GripperBlock`: the physics of its docstring, its start distribution, its oracle."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from hierarl import GripperBlock, WorldError

from _support import goal_distances

# state layout: (aperture, gripping, arm_height, distance, block_elevation)
A, G, H, D, Z = range(5)
TOWARD, AWAY, OPEN, CLOSE, UP, DOWN = "loc+1", "loc-1", "aperture+1", "aperture-1", "arm+1", "arm-1"


def S(a, g, h, d, z=0):
    return (a, g, h, d, z)


# ------------------------------------------------------------------------- an independent BFS


def bfs_steps(world, start, goal_values: dict) -> int | None:
    """Fewest steps from `start` to a state meeting `goal_values`, by forward BFS over the
    world's public `model` (written here so the oracle check does not rest on `base.py`)."""
    names = world.space.names
    idx = {n: names.index(n) for n in goal_values}

    def holds(s):
        return all(s[idx[n]] == v for n, v in goal_values.items())

    start = tuple(start)
    if holds(start):
        return 0
    seen, frontier = {start}, deque([(start, 0)])
    while frontier:
        s, depth = frontier.popleft()
        for e in world.effectors:
            t = world.model(s, e.name)
            if t in seen:
                continue
            if holds(t):
                return depth + 1
            seen.add(t)
            frontier.append((t, depth + 1))
    return None


# ------------------------------------------------------------------------------------- oracle


@pytest.mark.parametrize("solid", [False, True])
@pytest.mark.parametrize("elevation", [0, 7, 20])
@pytest.mark.parametrize("width", [2, 4, 6])
def test_min_steps_closed_form_equals_bfs_for_every_start_state(width, elevation, solid):
    world = GripperBlock(width, solid=solid)
    goal = {"gripping": 1, "block_elevation": elevation}
    starts = list(world.start_states())
    assert len(starts) == 25 * (11 - width) * 21
    mine = goal_distances(world, starts, [goal])[0]
    theirs = world.goal_distances(goal, starts)
    for s in starts:
        expected = mine[s]
        assert world.min_steps(s, goal) == expected, s
        assert theirs[s] == expected, s
    # and a sample by plain forward BFS from the start
    rng = np.random.default_rng(width * 100 + elevation + solid)
    for k in rng.choice(len(starts), size=4, replace=False):
        s = starts[k]
        assert bfs_steps(world, s, goal) == world.min_steps(s, goal)


@pytest.mark.parametrize("solid", [False, True])
def test_min_steps_from_narrow_starts_matches_bfs(solid):
    """Start apertures below the width (the agent must open first) and the solid rules that then
    block moving onto the block and descending onto it."""
    world = GripperBlock(4, solid=solid, start_aperture=(0, 10), start_distance=(1, 25))
    goal = {"gripping": 1, "block_elevation": 20}
    starts = list(world.start_states())
    mine = goal_distances(world, starts, [goal])[0]
    assert all(world.min_steps(s, goal) == mine[s] for s in starts)


@pytest.mark.parametrize("elevation", [0, 5, 20])
def test_min_steps_while_gripping_is_the_arm_travel(elevation):
    world = GripperBlock()
    goal = {"gripping": 1, "block_elevation": elevation}
    for h in (0, 5, 13, 20):
        s = S(4, 1, h, 0, h)
        assert world.min_steps(s, goal) == abs(h - elevation) == bfs_steps(world, s, goal)


@pytest.mark.parametrize("elevation", [0, 7])
def test_min_steps_at_the_grip_configuration_but_not_gripping(elevation):
    world = GripperBlock(4, start_distance=(0, 25))
    goal = {"gripping": 1, "block_elevation": elevation}
    s = S(4, -1, 0, 0, 0)
    assert s in set(world.start_states())
    assert world.min_steps(s, goal) == bfs_steps(world, s, goal) == elevation + 1


def test_other_goals_fall_back_to_search():
    world = GripperBlock()
    s = S(7, -1, 3, 9)
    assert world.min_steps(s, {"distance": 0}) == 9
    assert world.min_steps(s, {"aperture": 2, "arm_height": 10}) == 5 + 7
    assert world.min_steps(s, {"distance": 0, "arm_height": 0}) == bfs_steps(
        world, s, {"distance": 0, "arm_height": 0}) == 12


# ------------------------------------------------------------------------------------ physics


@pytest.mark.parametrize("solid", [False, True])
def test_each_effector_moves_its_variable_one_unit(solid):
    world = GripperBlock(solid=solid)
    s = S(6, -1, 5, 10)
    expected = {TOWARD: S(6, -1, 5, 9), AWAY: S(6, -1, 5, 11), OPEN: S(7, -1, 5, 10),
                CLOSE: S(5, -1, 5, 10), UP: S(6, -1, 6, 10), DOWN: S(6, -1, 4, 10)}
    for e, t in expected.items():
        assert world.model(s, e) == t, e


@pytest.mark.parametrize("solid", [False, True])
@pytest.mark.parametrize("state, effector", [
    (S(6, -1, 5, 0), TOWARD),     # distance already 0
    (S(6, -1, 5, 25), AWAY),      # distance at 25
    (S(10, -1, 5, 10), OPEN),     # aperture at 10
    (S(0, -1, 5, 10), CLOSE),     # aperture at 0
    (S(6, -1, 20, 10), UP),       # arm at 20
    (S(6, -1, 0, 10), DOWN),      # arm at 0
])
def test_moves_past_a_bound_are_no_ops(state, effector, solid):
    assert GripperBlock(solid=solid).model(state, effector) == state


@pytest.mark.parametrize("before, effector", [
    (S(5, -1, 0, 0), CLOSE),      # close onto the width at the block
    (S(3, -1, 0, 0), OPEN),       # open onto the width at the block
    (S(4, -1, 0, 1), TOWARD),     # arrive at the block with the right aperture
    (S(4, -1, 1, 0), DOWN),       # lower onto the block with the right aperture
])
def test_grip_is_automatic(before, effector):
    assert GripperBlock(4).model(before, effector) == S(4, 1, 0, 0, 0)


@pytest.mark.parametrize("before, effector", [
    (S(5, -1, 1, 0), CLOSE),      # arm not at the floor
    (S(5, -1, 0, 1), CLOSE),      # not at the block
    (S(6, -1, 0, 0), CLOSE),      # aperture not yet the width
])
def test_no_grip_unless_distance_arm_and_aperture_all_fit(before, effector):
    after = GripperBlock(4).model(before, effector)
    assert after[G] == -1 and after[Z] == 0


def test_block_moves_with_the_arm_while_gripped():
    world = GripperBlock(4)
    s = S(4, 1, 0, 0, 0)
    for h in range(1, 21):
        s = world.model(s, UP)
        assert s == S(4, 1, h, 0, h)
    assert world.model(s, UP) == s  # at the top
    s = world.model(s, DOWN)
    assert s == S(4, 1, 19, 0, 19)


@pytest.mark.parametrize("effector", [TOWARD, AWAY, CLOSE])
def test_moving_and_closing_are_no_ops_while_gripping(effector):
    world = GripperBlock(4)
    for h in (0, 8):
        s = S(4, 1, h, 0, h)
        assert world.model(s, effector) == s


def test_opening_releases_and_the_block_drops():
    world = GripperBlock(4)
    assert world.model(S(4, 1, 9, 0, 9), OPEN) == S(5, -1, 9, 0, 0)
    assert world.model(S(4, 1, 0, 0, 0), OPEN) == S(5, -1, 0, 0, 0)
    # once released the block stays on the floor when the arm moves
    assert world.model(S(5, -1, 9, 0, 0), DOWN) == S(5, -1, 8, 0, 0)


@pytest.mark.parametrize("solid, expected", [(True, S(3, -1, 0, 0)), (False, S(2, -1, 0, 0))])
def test_solid_block_stops_the_jaws_closing_below_its_width(solid, expected):
    assert GripperBlock(4, solid=solid).model(S(3, -1, 0, 0), CLOSE) == expected


@pytest.mark.parametrize("solid", [False, True])
def test_closing_below_the_width_away_from_the_block_is_allowed(solid):
    world = GripperBlock(4, solid=solid)
    assert world.model(S(4, -1, 0, 3), CLOSE) == S(3, -1, 0, 3)   # not at the block
    assert world.model(S(4, -1, 2, 0), CLOSE) == S(3, -1, 2, 0)   # above the block


@pytest.mark.parametrize("solid, expected", [(True, S(3, -1, 0, 1)), (False, S(3, -1, 0, 0))])
def test_solid_block_cannot_be_moved_onto_with_a_narrow_aperture(solid, expected):
    assert GripperBlock(4, solid=solid).model(S(3, -1, 0, 1), TOWARD) == expected


def test_solid_block_can_be_moved_onto_with_a_wide_aperture():
    assert GripperBlock(4, solid=True).model(S(6, -1, 0, 1), TOWARD) == S(6, -1, 0, 0)


@pytest.mark.parametrize("solid, expected", [(True, S(3, -1, 1, 0)), (False, S(3, -1, 0, 0))])
def test_solid_block_stops_the_arm_descending_onto_it_with_a_narrow_aperture(solid, expected):
    assert GripperBlock(4, solid=solid).model(S(3, -1, 1, 0), DOWN) == expected


def test_solid_arm_can_descend_onto_the_block_with_a_wide_aperture():
    world = GripperBlock(4, solid=True)
    assert world.model(S(6, -1, 1, 0), DOWN) == S(6, -1, 0, 0)
    assert world.model(S(4, -1, 1, 0), DOWN) == S(4, 1, 0, 0, 0)   # and grips


def test_step_applies_the_model_and_model_is_pure(world):
    world.set_state(S(6, -1, 5, 10))
    predicted = world.model(world.state, CLOSE)
    assert world.state == S(6, -1, 5, 10)       # model did not move the world
    assert world.step(world.effector(CLOSE).index) == predicted == world.state
    assert world.model(world.state, world.effector(TOWARD)) == world.model(world.state, 0)


# --------------------------------------------------------------------------------- effectors


def test_effectors_are_the_six_of_table_1(world):
    assert [e.name for e in world.effectors] == [TOWARD, AWAY, OPEN, CLOSE, UP, DOWN]
    assert [e.index for e in world.effectors] == list(range(6))
    for e in world.effectors:
        assert world.effector(e.name) is world.effector(e.index) is world.effector(e)


@pytest.mark.parametrize("bad", ["jump", "loc+2", 6, -1])
def test_unknown_effector_lists_the_valid_ones(world, bad):
    for call in (lambda: world.effector(bad), lambda: world.model(S(6, -1, 5, 10), bad)):
        with pytest.raises(WorldError) as e:
            call()
        msg = str(e.value)
        assert repr(bad) in msg
        assert all(repr(e.name) in msg for e in world.effectors)


# ------------------------------------------------------------------------- start distribution


def _draws(world, seed, n):
    rng = np.random.default_rng(seed)
    return [world.reset(rng) for _ in range(n)]


def test_reset_respects_the_documented_ranges(world):
    draws = np.array(_draws(world, 0, 3000))
    assert set(draws[:, G]) == {-1} and set(draws[:, Z]) == {0}
    # default ranges: distance 1..25, aperture width..10, arm 0..20 -- each value attained
    assert set(draws[:, D]) == set(range(1, 26))
    assert set(draws[:, A]) == set(range(world.block_width, 11))
    assert set(draws[:, H]) == set(range(0, 21))
    assert world.state == tuple(draws[-1])


def test_reset_is_roughly_uniform_over_distance(world):
    d = np.array(_draws(world, 1, 25_000))[:, D]
    counts = np.bincount(d.astype(int), minlength=26)[1:]
    assert counts.min() > 0.8 * 1000 and counts.max() < 1.2 * 1000


def test_reset_respects_custom_ranges():
    world = GripperBlock(6, start_distance=(3, 5), start_aperture=(7, 8), start_arm=(2, 2))
    draws = np.array(_draws(world, 2, 500))
    assert set(draws[:, D]) == {3, 4, 5}
    assert set(draws[:, A]) == {7, 8}
    assert set(draws[:, H]) == {2}
    assert set(map(tuple, draws)) <= set(world.start_states())
    assert len(list(world.start_states())) == 3 * 2 * 1


def test_default_start_aperture_follows_the_block_width():
    draws = np.array(_draws(GripperBlock(7), 3, 500))
    assert set(draws[:, A]) == {7, 8, 9, 10}


def test_reset_is_reproducible_from_a_seed(world):
    assert _draws(world, 42, 50) == _draws(GripperBlock(), 42, 50)
    assert _draws(world, 42, 50) != _draws(world, 43, 50)


def test_draws_lie_in_start_states(world):
    support = set(world.start_states())
    assert all(s in support for s in _draws(world, 4, 500))


# ------------------------------------------------------------------------------ constructor


@pytest.mark.parametrize("kwargs, field", [
    ({"block_width": 11}, "block_width"),
    ({"block_width": -1}, "block_width"),
    ({"start_distance": (5, 2)}, "start_distance"),
    ({"start_distance": (0, 26)}, "start_distance"),
    ({"start_aperture": (0, 11)}, "start_aperture"),
    ({"start_aperture": (6, 3)}, "start_aperture"),
    ({"start_arm": (-1, 3)}, "start_arm"),
    ({"start_arm": (0, 21)}, "start_arm"),
])
def test_bad_constructor_arguments_name_the_field(kwargs, field):
    with pytest.raises(WorldError) as e:
        GripperBlock(**kwargs)
    assert field in str(e.value)


def test_set_state_validates(world):
    with pytest.raises(WorldError, match="aperture"):
        world.set_state(S(11, -1, 0, 3))
    with pytest.raises(WorldError):
        world.set_state((4, -1, 0))


def test_default_goal_and_repr(world):
    assert world.default_goal == {"gripping": 1, "block_elevation": 20}
    assert repr(GripperBlock(6, solid=True)).startswith("GripperBlock(block_width=6, solid=True")
