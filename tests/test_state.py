"""State variables, state spaces and the mapped (overshoot/undershoot) state."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierarl import GripperBlock, HierarchyError, MappedState, StateSpace, StateVar, WorldError

# ------------------------------------------------------------------------------ strategies


@st.composite
def problems(draw, discrete: bool | None = None):
    """A random space, an ordered subset of goal variables, an in-bounds state and goal.

    Discrete problems have integer bounds and values; continuous ones floats. The goal value of
    a variable is, with some probability, exactly the state's value (so goals do get achieved).
    """
    if discrete is None:
        discrete = draw(st.booleans())
    n = draw(st.integers(1, 6))
    variables, state = [], []
    for i in range(n):
        if discrete:
            low = draw(st.integers(-30, 30))
            high = low + draw(st.integers(1, 40))
            x = draw(st.integers(low, high))
        else:
            low = draw(st.floats(-1e3, 1e3, allow_nan=False))
            high = low + draw(st.floats(0.5, 1e3, allow_nan=False))
            x = draw(st.floats(low, high, allow_nan=False))
        variables.append(StateVar(f"v{i}", low, high, discrete=discrete))
        state.append(x)
    goal_idx = draw(st.permutations(range(n)).flatmap(
        lambda p: st.integers(1, n).map(lambda k: tuple(p[:k]))))
    goal = []
    for i in goal_idx:
        v = variables[i]
        if draw(st.booleans()):
            goal.append(state[i])
        elif discrete:
            goal.append(draw(st.integers(int(v.low), int(v.high))))
        else:
            goal.append(draw(st.floats(v.low, v.high, allow_nan=False)))
    return StateSpace(variables), goal_idx, tuple(state), tuple(goal)


def _pairs(space, goal_idx, x):
    """(over, under) feature pairs of a mapped vector `x`, in goal-variable order."""
    n_other = len(space) - len(goal_idx)
    return [(x[n_other + 2 * j], x[n_other + 2 * j + 1]) for j in range(len(goal_idx))]


# --------------------------------------------------------------------- MappedState properties


@settings(max_examples=300, deadline=None)
@given(problems())
def test_goal_pairs_are_nonnegative_and_at_most_one_is_nonzero(problem):
    space, goal_idx, state, goal = problem
    m = MappedState(space, [space.variables[i] for i in goal_idx], scaled=False)
    x = m.map(state, goal)
    for (over, under), i, g in zip(_pairs(space, goal_idx, x), goal_idx, goal):
        assert over >= 0 and under >= 0
        assert over == 0 or under == 0
        # the pair encodes the signed difference: over - under == s - g
        assert over - under == pytest.approx(state[i] - g, abs=1e-9)


@settings(max_examples=300, deadline=None)
@given(problems())
def test_distance_is_the_sum_of_the_pair_values(problem):
    space, goal_idx, state, goal = problem
    m = MappedState(space, [space.variables[i].name for i in goal_idx], scaled=False)
    x = m.map(state, goal)
    pair_sum = sum(o + u for o, u in _pairs(space, goal_idx, x))
    assert m.distance(state, goal) == pytest.approx(pair_sum, rel=1e-12, abs=1e-9)
    assert m.distance(state, goal) >= 0


@settings(max_examples=300, deadline=None)
@given(problems(discrete=True))
def test_distance_is_zero_exactly_when_the_goal_holds(problem):
    space, goal_idx, state, goal = problem
    m = MappedState(space, [space.variables[i] for i in goal_idx])
    holds = all(state[i] == g for i, g in zip(goal_idx, goal))
    assert (m.distance(state, goal) == 0) == holds
    assert m.achieved(state, goal) == holds


@settings(max_examples=200, deadline=None)
@given(problems(discrete=False))
def test_achieved_means_distance_within_tolerance(problem):
    space, goal_idx, state, goal = problem
    m = MappedState(space, [space.variables[i] for i in goal_idx], tolerance=1e-6)
    assert m.achieved(state, goal) == (m.distance(state, goal) <= 1e-6)
    # a goal equal to the state itself always holds
    at_state = tuple(state[i] for i in goal_idx)
    assert m.distance(state, at_state) == 0
    assert m.achieved(state, at_state)


@settings(max_examples=300, deadline=None)
@given(problems())
def test_non_goal_variables_pass_through_in_space_order(problem):
    space, goal_idx, state, goal = problem
    m = MappedState(space, [space.variables[i] for i in goal_idx], scaled=False)
    x = m.map(state, goal)
    others = [state[i] for i in range(len(space)) if i not in goal_idx]
    assert list(x[:len(others)]) == pytest.approx(others)


@settings(max_examples=300, deadline=None)
@given(problems())
def test_scaled_features_lie_in_the_unit_interval(problem):
    space, goal_idx, state, goal = problem
    m = MappedState(space, [space.variables[i] for i in goal_idx], scaled=True)
    x = m.map(state, goal)
    eps = 1e-9
    assert np.all(x >= -eps) and np.all(x <= 1 + eps)
    # goal pairs are the raw pairs divided by the variable's span
    raw = MappedState(space, [space.variables[i] for i in goal_idx], scaled=False).map(state, goal)
    for (so, su), (ro, ru), i in zip(_pairs(space, goal_idx, x), _pairs(space, goal_idx, raw),
                                     goal_idx):
        span = space.variables[i].span
        assert so == pytest.approx(ro / span, abs=1e-9)
        assert su == pytest.approx(ru / span, abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(problems())
def test_feature_names_match_n_features_and_the_vector(problem):
    space, goal_idx, state, goal = problem
    m = MappedState(space, [space.variables[i] for i in goal_idx])
    names = m.feature_names
    assert len(names) == m.n_features == len(m.map(state, goal))
    assert len(set(names)) == len(names)
    goal_names = [space.variables[i].name for i in goal_idx]
    tail = [f"{n}_{s}" for n in goal_names for s in ("over", "under")]
    assert names[len(names) - len(tail):] == tail
    assert set(names[:len(names) - len(tail)]) == set(space.names) - set(goal_names)


@settings(max_examples=200, deadline=None)
@given(problems(discrete=True))
def test_memo_returns_equal_read_only_arrays_for_equal_keys(problem):
    space, goal_idx, state, goal = problem
    m = MappedState(space, [space.variables[i] for i in goal_idx])
    first = m.map(state, goal)
    # an equal key built from fresh objects (ints as floats) must give an equal vector
    again = m.map(tuple(float(s) for s in state), tuple(float(g) for g in goal))
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, MappedState(space, [space.variables[i] for i in goal_idx],
                                                     cache_size=0).map(state, goal))
    assert not first.flags.writeable and not again.flags.writeable
    with pytest.raises(ValueError):
        first[0] = 123.0


@settings(max_examples=50, deadline=None)
@given(st.data())
def test_memo_with_a_tiny_cache_never_returns_stale_vectors(data):
    """Whatever the order of keys and however often the memo clears, the memoised vector is the
    one a memo-free map computes."""
    space, goal_idx, _, _ = data.draw(problems(discrete=True))
    goal_vars = [space.variables[i] for i in goal_idx]
    memo = MappedState(space, goal_vars, cache_size=3)
    plain = MappedState(space, goal_vars, cache_size=0)
    ints = lambda v: st.integers(int(v.low), int(v.high))  # noqa: E731
    keys = data.draw(st.lists(st.tuples(st.tuples(*[ints(v) for v in space]),
                                        st.tuples(*[ints(v) for v in goal_vars])),
                              min_size=1, max_size=25))
    for s, g in keys:
        np.testing.assert_array_equal(memo.map(s, g), plain.map(s, g))


def test_continuous_spaces_are_not_memoised_and_give_fresh_arrays():
    space = StateSpace([StateVar("x", 0, 1, discrete=False), StateVar("y", 0, 1, discrete=False)])
    m = MappedState(space, ["x"])
    a, b = m.map((0.25, 0.5), (0.75,)), m.map((0.25, 0.5), (0.75,))
    np.testing.assert_array_equal(a, b)
    assert a is not b and a.flags.writeable


def test_mapped_state_of_the_gripper_example():
    space = GripperBlock().space
    m = MappedState(space, [space.gripping, space.block_elevation])
    x = m.map((6, -1, 3, 9, 0), (1, 20))
    assert m.feature_names == ["aperture", "arm_height", "distance",
                               "gripping_over", "gripping_under",
                               "block_elevation_over", "block_elevation_under"]
    np.testing.assert_array_equal(x, [6, 3, 9, 0, 2, 0, 20])
    assert m.distance((6, -1, 3, 9, 0), (1, 20)) == 22


def test_mapped_state_rejects_unknown_and_repeated_goal_variables():
    space = GripperBlock().space
    with pytest.raises(HierarchyError) as e:
        MappedState(space, ["height"])
    assert "'height'" in str(e.value) and "arm_height" in str(e.value)
    with pytest.raises(HierarchyError, match="repeat"):
        MappedState(space, ["distance", space.distance])


# ----------------------------------------------------------------------- StateVar / StateSpace


@pytest.mark.parametrize("low, high", [(1, 1), (2, 1), (0, math.inf), (-math.inf, 0),
                                       (math.nan, 1), (0, math.nan)])
def test_state_var_rejects_bad_bounds(low, high):
    with pytest.raises(WorldError) as e:
        StateVar("speed", low, high)
    assert "'speed'" in str(e.value)


@pytest.mark.parametrize("name", ["", "arm height", "1st", "a-b"])
def test_state_var_name_must_be_an_identifier(name):
    with pytest.raises(WorldError):
        StateVar(name, 0, 1)


def test_state_var_span_and_clip():
    v = StateVar("x", -2, 6)
    assert v.span == 8
    assert (v.clip(-5), v.clip(3), v.clip(9)) == (-2, 3, 6)


def test_state_space_rejects_duplicate_names():
    with pytest.raises(WorldError) as e:
        StateSpace([StateVar("a", 0, 1), StateVar("b", 0, 1), StateVar("a", 0, 2)])
    assert "'a'" in str(e.value) or "duplicate" in str(e.value)


def test_state_space_attribute_and_name_access():
    space = GripperBlock().space
    assert space.arm_height is space["arm_height"]
    assert space.arm_height.name == "arm_height" and space.arm_height.high == 20
    assert space.index(space.distance) == space.index("distance") == 3
    assert space.names == ["aperture", "gripping", "arm_height", "distance", "block_elevation"]
    assert "distance" in space and space.distance in space
    assert StateVar("distance", 0, 99) not in space  # same name, different variable
    assert len(space) == 5 and [v.name for v in space] == space.names


def test_unknown_variable_errors_list_the_valid_names():
    space = GripperBlock().space
    for lookup in (lambda: space.index("height"), lambda: space["height"]):
        with pytest.raises(HierarchyError) as e:
            lookup()
        msg = str(e.value)
        assert "'height'" in msg
        assert all(n in msg for n in space.names)
    with pytest.raises(AttributeError) as e:
        space.height  # noqa: B018
    assert all(n in str(e.value) for n in space.names)


def test_state_space_validate_and_as_dict():
    space = GripperBlock().space
    space.validate((4, -1, 0, 3, 0))
    with pytest.raises(WorldError, match="distance"):
        space.validate((4, -1, 0, 26, 0))
    with pytest.raises(WorldError):
        space.validate((4, -1, 0, 3))
    with pytest.raises(WorldError):
        space.validate((4, -1, math.nan, 3, 0))
    assert space.as_dict((4, -1, 0, 3, 0)) == {"aperture": 4, "gripping": -1, "arm_height": 0,
                                               "distance": 3, "block_elevation": 0}


# ------------------------------------------------------------------ tolerances on goal variables


@st.composite
def tolerant_problems(draw):
    """A continuous problem whose goal variables declare tolerances (some 0)."""
    space, goal_idx, state, goal = draw(problems(discrete=False))
    tolerances = [draw(st.sampled_from([0.0, 0.1, 1.0, 7.5])) if i in goal_idx else 0.0
                  for i in range(len(space))]
    tolerances = [min(t, v.span / 2) for t, v in zip(tolerances, space.variables)]
    space = StateSpace([StateVar(v.name, v.low, v.high, discrete=False, tolerance=t)
                        for v, t in zip(space.variables, tolerances)])
    return space, goal_idx, state, goal, tolerances


@settings(max_examples=300, deadline=None)
@given(tolerant_problems())
def test_a_goal_holds_exactly_when_every_goal_variable_is_within_its_tolerance(problem):
    space, goal_idx, state, goal, tol = problem
    m = MappedState(space, [space.variables[i] for i in goal_idx])
    gaps = [abs(state[i] - g) for i, g in zip(goal_idx, goal)]
    assert m.distance(state, goal) == pytest.approx(
        sum(max(d - tol[i], 0.0) for d, i in zip(gaps, goal_idx)), abs=1e-9)
    inside = all(d <= tol[i] for d, i in zip(gaps, goal_idx))
    if inside or min(d - tol[i] for d, i in zip(gaps, goal_idx) if d > tol[i]) > 1e-6:
        assert m.achieved(state, goal) == inside  # (gaps within rounding of a bound: either)
    # the features are the paper's, untouched by tolerances
    exact = MappedState(StateSpace([StateVar(v.name, v.low, v.high, discrete=False)
                                    for v in space.variables]), list(m.space.variables[i].name
                                                                     for i in goal_idx))
    assert np.array_equal(m.map(state, goal), exact.map(state, goal))


@pytest.mark.parametrize("tolerance", [-0.1, math.nan, math.inf, 10.0])
def test_state_var_rejects_a_bad_tolerance(tolerance):
    with pytest.raises(WorldError, match="'x': tolerance must be a finite number >= 0"):
        StateVar("x", 0.0, 10.0, discrete=False, tolerance=tolerance)


def test_world_goal_holds_uses_the_same_tolerance():
    from _support import Grid

    world = Grid()
    world.space = StateSpace([StateVar("x", 0, 5, tolerance=1), StateVar("y", 0, 5)])
    assert world.goal_holds((4, 5), {"x": 5, "y": 5})
    assert not world.goal_holds((3, 5), {"x": 5, "y": 5})
    assert not world.goal_holds((4, 4), {"x": 5, "y": 5})
