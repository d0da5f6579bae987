"""`RodPositioning`: the geometry of its docstring, its oracle, its task generator, its sensors."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierarl.errors import WorldError
from hierarl.domains import world_class
from hierarl.domains.rod import RodPositioning, generate_rod_task, rod_walls
from hierarl.domains.rod.world import BEACON_RANGE, beacon_signal

FORWARD, BACKWARD, CCW, CW = range(4)


# ------------------------------------------------- an independent, pose-by-pose reference


def _segment_clear(world, x0, y0, x1, y1, points=400) -> bool:
    """Dense point sampling of the segment (not the world's clipping): every point inside the
    walls and outside every obstacle's open interior."""
    s = world.size
    for t in np.linspace(0.0, 1.0, points):
        px, py = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
        if not (-1e-9 <= px <= s + 1e-9 and -1e-9 <= py <= s + 1e-9):
            return False
        for ox0, oy0, ox1, oy1 in world.obstacles:
            if ox0 - 1e-9 <= px <= ox1 + 1e-9 and oy0 - 1e-9 <= py <= oy1 + 1e-9:
                return False
    # a segment through an obstacle's corner touches it, which point sampling can step over
    d = np.array([x1 - x0, y1 - y0])
    for ox0, oy0, ox1, oy1 in world.obstacles:
        for cx, cy in ((ox0, oy0), (ox0, oy1), (ox1, oy0), (ox1, oy1)):
            t = np.clip(np.dot([cx - x0, cy - y0], d) / np.dot(d, d), 0.0, 1.0)
            if math.hypot(x0 + t * d[0] - cx, y0 + t * d[1] - cy) < 1e-9:
                return False
    return True


def _pose_clear(world, x, y, degrees) -> bool:
    c = round(math.cos(math.radians(degrees)), 12)
    s = round(math.sin(math.radians(degrees)), 12)
    L = world.rod_length
    return _segment_clear(world, x, y, x + L * c, y + L * s)


def reference_step(world, state, effector):
    """The docstring's physics, written out scalar by scalar."""
    x, y, k = state
    if effector in (FORWARD, BACKWARD):
        octant = round(k * 10 / 45) % 8
        dx, dy = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)][octant]
        if effector == BACKWARD:
            dx, dy = -dx, -dy
        poses = [(x + dx * j / 8, y + dy * j / 8, 10 * k) for j in range(9)]
        after = (x + dx, y + dy, k)
    else:
        sign = 1 if effector == CCW else -1
        poses = [(x, y, 10 * k + sign * 2 * j) for j in range(6)]
        after = (x, y, (k + sign) % 36)
    return after if all(_pose_clear(world, *p) for p in poses) else state


@pytest.fixture(scope="module")
def small_task():
    return generate_rod_task(np.random.default_rng(5), 10, "homing", n_obstacles=3)


def test_transition_table_matches_the_scalar_geometry(small_task):
    rng = np.random.default_rng(0)
    states = [small_task._states[i] for i in rng.choice(small_task.n_states, 300, replace=False)]
    states += [small_task.start]
    for s in states:
        if not _pose_clear(small_task, s[0], s[1], 10 * s[2]):
            assert not small_task.pose_free(s)
            continue
        assert small_task.pose_free(s)
        for e in range(4):
            assert small_task.model(s, e) == reference_step(small_task, s, e), (s, e)


def test_collisions_leave_the_state_unchanged():
    # a rod pointing right at a wall-to-wall obstacle: forward is blocked, rotation is free
    w = RodPositioning(10, obstacles=[(5, 0, 6, 10)], start=(1, 5, 0), target=(0, 9))
    assert w.step(FORWARD) == (1, 5, 0)            # the tip would touch the edge at x=5
    assert w.step(BACKWARD) == (0, 5, 0)
    assert w.step(FORWARD) == (1, 5, 0)
    assert not w.pose_free((2, 5, 0))
    # pointing left from x=1 the tip would be at x=-2: not a pose, and set_state says so
    assert not w.pose_free((1, 5, 18))
    with pytest.raises(WorldError, match="collides"):
        w.set_state((1, 5, 18))
    w.set_state((0, 0, 0))
    assert w.step(CW) == (0, 0, 0)                  # -10 degrees puts the tip below y=0
    assert w.step(BACKWARD) == (0, 0, 0)            # the base would leave the workspace
    assert w.step(CCW) == (0, 0, 1)


def test_axis_moves_go_to_the_nearest_lattice_neighbour():
    w = RodPositioning(20, start=(10, 10, 0), target=(19, 19))
    expected = {0: (11, 10), 2: (11, 10), 3: (11, 11), 6: (11, 11), 7: (10, 11), 9: (10, 11),
                12: (9, 11), 18: (9, 10), 27: (10, 9), 33: (11, 9)}
    for k, (x, y) in expected.items():
        w.set_state((10, 10, k))
        assert w.step(FORWARD) == (x, y, k)
        assert w.step(BACKWARD) == (10, 10, k)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 10), st.integers(0, 10), st.integers(0, 35), st.integers(0, 3))
def test_moves_are_reversible_and_stay_free(x, y, k, e):
    w = _shared_task()
    s = (x, y, k)
    if not w.pose_free(s):
        return
    t = w.model(s, e)
    assert w.pose_free(t)
    assert w.model(t, e ^ 1) == s if t != s else True   # forward/backward, ccw/cw undo each other
    if e in (CCW, CW):
        assert t[:2] == s[:2]


_TASK: list = []


def _shared_task():
    if not _TASK:
        _TASK.append(generate_rod_task(np.random.default_rng(11), 10, "triangle", n_obstacles=3))
    return _TASK[0]


def _forward_bfs(world, start) -> int | None:
    """Forward BFS over the public `model` and `goal_holds` (not the world's table BFS)."""
    goal = world.default_goal
    if world.goal_holds(start, goal):
        return 0
    seen, frontier = {start}, deque([(start, 0)])
    while frontier:
        s, d = frontier.popleft()
        for e in range(4):
            t = world.model(s, e)
            if t in seen:
                continue
            if world.goal_holds(t, goal):
                return d + 1
            seen.add(t)
            frontier.append((t, d + 1))
    return None


def test_bfs_oracle_matches_a_forward_search(small_task):
    rng = np.random.default_rng(1)
    free = np.flatnonzero(small_task._free)
    for i in rng.choice(free, 40, replace=False):
        s = small_task._states[i]
        assert small_task.min_steps(s, small_task.default_goal) == _forward_bfs(small_task, s)


def test_bfs_depths_satisfy_bellman(small_task):
    depth = small_task.goal_depths()
    for i in np.flatnonzero(small_task._free)[::7]:
        s = small_task._states[i]
        if small_task.goal_holds(s, small_task.default_goal):
            assert depth[i] == 0
            continue
        succ = [depth[small_task._row(small_task.model(s, e))] for e in range(4)]
        reachable = [d for d in succ if d >= 0]
        assert depth[i] == (1 + min(reachable) if reachable else -1)


def test_unreachable_target_has_no_steps():
    # an obstacle from wall to wall (touching both, so no zero-width gap) hides the target
    w = RodPositioning(10, obstacles=[(5, 0, 6, 10)], start=(1, 5, 0), target=(9, 5))
    assert w.min_steps(w.start, w.default_goal) is None


def test_generator_is_deterministic_and_solvable():
    a = generate_rod_task(np.random.default_rng(3), 15, "homing")
    b = generate_rod_task(np.random.default_rng(3), 15, "homing")
    c = generate_rod_task(np.random.default_rng(4), 15, "homing")
    assert repr(a) == repr(b) != repr(c)
    assert a.min_steps(a.start, a.default_goal) >= 15 // 2


def test_walls_make_a_serpentine_of_chambers():
    assert rod_walls(20, 1, 2) == [(0, 10, 18, 11)]
    assert rod_walls(20, 2, 3) == [(0, 7, 17, 8), (3, 13, 20, 14)]   # gaps right, then left
    assert rod_walls(20, 0, 2) == []
    assert len(rod_walls(40, 12, 1)) == 12                              # chambers 2 units high


def test_walled_task_crosses_the_gap_end_on():
    """Start below the wall, target above it, and the only way is through the gap, which a rod
    3 long can pass only turned toward it: no free pose lies flat along the wall's line."""
    w = generate_rod_task(np.random.default_rng(0), 20, "homing", n_obstacles=0, walls=1, gap=2)
    assert w.obstacles == ((0, 10, 18, 11),)
    assert w.start[1] <= 10 and w.target[1] >= 11
    assert w.min_steps(w.start, w.default_goal) is not None
    closed = RodPositioning(20, w.obstacles + ((18, 10, 20, 11),), w.start, w.target, w.beacons)
    assert closed.min_steps(closed.start, closed.default_goal) is None
    flat = [(x, y, a) for x in range(21) for y in (10, 11) for a in (0, 18)]
    assert not any(w.pose_free(p) for p in flat)
    assert w.pose_free((19, 10, 9)) and w.pose_free((19, 11, 27))       # upright in the gap


@pytest.mark.slow
def test_walled_tasks_cost_uniform_exploration_more():
    """The point of the walls: uniform-0 Sarsa(lambda) needs more steps to first reach the
    goal in walled 12 x 12 tasks than in the unwalled tasks of the same seeds (3 tasks x 2
    runs, pooled)."""
    from hierarl.activities import SarsaLambda
    from hierarl.experiments.trials import TrialRun

    def first(walls: int) -> list[int]:
        steps = []
        for task in (1, 2, 3):
            world = generate_rod_task(np.random.default_rng(task), 12, walls=walls, gap=1)
            for seed in (0, 1):
                run = TrialRun(world, SarsaLambda(goal_reward=1000.0), 1, seed,
                               max_steps=200_000)
                steps.append(run.step()["steps"])
        return steps

    assert np.mean(first(1)) > 2 * np.mean(first(0))


def test_bad_walls_name_the_field():
    with pytest.raises(WorldError, match="walls must be an integer >= 0"):
        rod_walls(20, -1, 2)
    with pytest.raises(WorldError, match="gap must be an integer >= 1"):
        rod_walls(20, 1, 0)
    with pytest.raises(WorldError, match="gap must be below the size 20"):
        rod_walls(20, 1, 20)
    with pytest.raises(WorldError, match="at most 12 walls fit"):
        generate_rod_task(np.random.default_rng(0), 40, walls=13)


def test_beacon_layouts():
    h = generate_rod_task(np.random.default_rng(0), 10, "homing")
    assert h.beacons[0] == h.target
    t = generate_rod_task(np.random.default_rng(0), 10, "triangle")
    tx, ty = t.target
    assert t.beacons[:3] == ((0.0, ty), (tx, 10.0), (10.0, ty))


def test_beacon_signal_falls_with_squared_distance():
    w = RodPositioning(40, start=(0, 0, 0), target=(20, 20),
                       beacons=[(3, 0), (3, 30), (40, 40), (33, 0), (0, 40)])
    c = w.agent_space((0, 0, 0))                   # tip at (3, 0)
    assert c[0] == pytest.approx(1.0)
    assert c[1] == pytest.approx(1 - (30 / BEACON_RANGE) ** 2)
    assert c[2] == pytest.approx(1 - (37 ** 2 + 40 ** 2) / BEACON_RANGE ** 2)
    assert c[3] == pytest.approx(1 - (30 / BEACON_RANGE) ** 2)
    far = beacon_signal(np.array([[0.0, 0.0], [0.0, 59.0]]), np.array([[0.0, 61.0]]))
    assert far[0, 0] == 0.0 and far[1, 0] == pytest.approx(1 - 4 / BEACON_RANGE ** 2)
    ahead = w.agent_space_ahead((0, 0, 0))
    assert ahead.shape == (4, 5)
    assert ahead[FORWARD][0] == pytest.approx(1 - (1 / BEACON_RANGE) ** 2)   # tip at (4, 0)
    assert ahead[CW][0] < 1.0                      # the aimed pose is outside, the sensor reads


def test_bad_input_names_the_field():
    with pytest.raises(WorldError, match="obstacles\\[0\\]"):
        RodPositioning(10, obstacles=[(3, 3, 2, 5)])
    with pytest.raises(WorldError, match="beacons"):
        RodPositioning(10, beacons=[(1, 1)])
    with pytest.raises(WorldError, match="start"):
        RodPositioning(10, obstacles=[(0, 0, 6, 6)], start=(2, 2, 0), target=(9, 9))
    with pytest.raises(WorldError, match="layout"):
        generate_rod_task(np.random.default_rng(0), 10, "square")
    with pytest.raises(WorldError, match="effectors"):
        RodPositioning().step(7)
    with pytest.raises(WorldError, match="target_x"):
        RodPositioning().goal_holds((2, 2, 0), {"x": 3})


def test_registered():
    assert world_class("rod") is RodPositioning
    w = world_class("rod")()
    assert w.min_steps(w.start, w.default_goal) > 0
