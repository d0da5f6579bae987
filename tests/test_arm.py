"""`PlanarArm`: the kinematics and per-joint actions of its docstring, and its exact oracle."""

from __future__ import annotations

import copy
import math
import pickle
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierarl.errors import SpecError, WorldError
from hierarl.domains import world_class
from hierarl.worlds import PlanarArm


def _small(**kw) -> PlanarArm:
    """Two joints of 9 angles at 20 degrees: small enough for a full BFS per state."""
    kw.setdefault("target", (2, -1))
    return PlanarArm((0.5, 0.4), resolution=20.0, limit=4, radius=0.12, **kw)


def _reference_tip(world: PlanarArm, q) -> tuple[float, float]:
    x = y = phi = 0.0
    for length, angle in zip(world.links, q):
        phi += math.radians(world.resolution * angle)
        x += length * math.cos(phi)
        y += length * math.sin(phi)
    return x, y


def test_registered_and_the_action_set_is_the_product_over_joints():
    assert world_class("arm") is PlanarArm
    w = PlanarArm()
    assert len(w.effectors) == 3 ** 3
    assert w.effectors[0].name == "000"
    assert sorted(e.name for e in w.effectors) == sorted(
        a + b + c for a in "+-0" for b in "+-0" for c in "+-0")


@given(st.lists(st.integers(-4, 4), min_size=2, max_size=2), st.integers(0, 8))
def test_step_moves_every_joint_together_and_stops_at_limits(q, effector):
    w = _small(speeds=(1, 2))
    w.set_state(tuple(q))
    name = w.effectors[effector].name
    after = w.step(effector)
    for i, symbol in enumerate(name):
        d = {"+": 1, "-": -1, "0": 0}[symbol] * w.speeds[i]
        expected = q[i] + d if -4 <= q[i] + d <= 4 else q[i]
        assert after[i] == expected
    assert after == w.model(tuple(q), effector)


def test_end_effector_is_the_forward_kinematics():
    w = PlanarArm()
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = tuple(int(v) for v in rng.integers(-15, 16, 3))
        assert w.end_effector(q) == pytest.approx(_reference_tip(w, q), abs=1e-12)
    assert w.end_effector(w.target) == pytest.approx(w.target_point)


def test_locked_joints_never_move_and_start_at_their_target_angle():
    w = _small(locked=(0,))
    rng = np.random.default_rng(0)
    for _ in range(30):
        s = w.reset(rng)
        assert s[0] == w.target[0]
        for e in range(len(w.effectors)):
            assert w.model(s, e)[0] == s[0]


@pytest.mark.parametrize("kw", [{}, {"speeds": (2, 1)}, {"speeds": (3, 2)}, {"locked": (1,)},
                                {"start_range": 2}])
def test_oracle_is_exact_against_bfs_over_the_transition(kw):
    w = _small(**kw)
    goals = [w.default_goal, w.joint_goal(), {"q1": -3}, {"target_x": 0.1, "target_y": 0.6}]
    for q in [tuple(int(a) for a in p) for p in np.ndindex(9, 9)]:
        q = (q[0] - 4, q[1] - 4)
        for goal in goals:
            assert w.min_steps(q, goal) == w.bfs_min_steps(q, goal), (q, goal)


def test_the_oracle_memo_answers_each_speed_and_lock_for_itself():
    """One geometry's arms share the target's memo; it is keyed by the joint moves, so an
    arm asked after another with other speeds or locks still gets its own exact answer."""
    states = [(a - 4, b - 4) for a, b in np.ndindex(9, 9)]
    for kw in ({}, {"speeds": (2, 1)}, {"locked": (1,)}, {"speeds": (3, 3)}, {}):
        w = _small(**kw)
        for q in states:
            assert w.min_steps(q, w.default_goal) == w.bfs_min_steps(q, w.default_goal), (kw, q)


def test_arms_of_one_geometry_and_their_copies_share_read_only_tables():
    """The kinematics and the goal set are a function of the geometry: shared by arms that
    differ in speeds, locks or starts and by deep copies (an evaluation probe copies its
    learner's world at every test point), never written, pickled as the geometry."""
    a, b = _small(), _small(speeds=(2, 1), locked=(0,), start=(-4, 4))
    assert a._lattice is b._lattice and a._reach is b._reach
    assert _small(target=(1, 1))._lattice is a._lattice
    assert _small(target=(1, 1))._reach is not a._reach
    twin = copy.deepcopy(b)
    assert twin is not b and twin._lattice is b._lattice and twin._reach is b._reach
    twin.step(len(twin.effectors) - 1)
    assert b.state == b.target and twin.state != b.state
    for table in (a._tips, a._grid, a._at_target, a._reach.goal):
        with pytest.raises(ValueError, match="read-only"):
            table[0] = table[1]
    again = pickle.loads(pickle.dumps(b))
    assert again._lattice is b._lattice and (again.locked, again.speeds) == (b.locked, b.speeds)
    assert again.min_steps(b.start, b.default_goal) == b.min_steps(b.start, b.default_goal)
    big = PlanarArm()  # 29,791 configurations: 0.5 MB of end effectors, not in the pickle
    assert len(pickle.dumps(big)) < 20_000


def test_every_start_can_reach_the_target_and_is_not_on_it():
    for kw in ({"speeds": (2, 3)}, {"start_range": 1}, {"locked": (0,)}):
        w = _small(**kw)
        starts = list(w.start_states())
        assert starts
        for s in starts:
            assert w.min_steps(s, w.joint_goal()) is not None
            assert not w.goal_holds(s, w.default_goal)
        rng = np.random.default_rng(3)
        assert all(w.reset(rng) in set(starts) for _ in range(20))


def test_closer_starts_are_within_start_range():
    w = PlanarArm(start_range=3)
    rng = np.random.default_rng(0)
    for _ in range(100):
        s = w.reset(rng)
        assert max(abs(a - b) for a, b in zip(s, w.target)) <= 3


def test_same_seed_same_starts():
    a = [PlanarArm().reset(np.random.default_rng(7)) for _ in range(2)]
    assert a[0] == a[1]


@settings(max_examples=30)
@given(st.lists(st.integers(-15, 15), min_size=3, max_size=3))
def test_reach_oracle_is_at_most_the_joint_oracle(q):
    """The target configuration is one of the configurations within the radius."""
    w = PlanarArm()
    q = tuple(q)
    assert w.min_steps(q, w.default_goal) <= w.min_steps(q, w.joint_goal())


@pytest.mark.parametrize("kw, field", [
    ({"links": ()}, "links"), ({"links": (0.3, -1.0)}, "links"), ({"resolution": 0}, "resolution"),
    ({"limit": 0}, "limit"), ({"target": (1, 2)}, "target"), ({"target": (99, 0, 0)}, "target"),
    ({"radius": math.nan}, "radius"), ({"speeds": (1, 1)}, "speeds"),
    ({"speeds": (1, 0, 1)}, "speeds[1]"), ({"locked": (3,)}, "locked"),
    ({"locked": (0, 1, 2)}, "locked"), ({"start_range": 0}, "start_range"),
    ({"links": (0.1,) * 6}, "configurations"),
])
def test_bad_parameters_name_the_field(kw, field):
    with pytest.raises(WorldError, match=re.escape(field)):
        PlanarArm(**kw)


def test_bad_effector_and_goal_are_reported():
    w = PlanarArm()
    with pytest.raises(WorldError, match="effectors 0..26"):
        w.step(27)
    with pytest.raises(WorldError, match="arm goals"):
        w.goal_holds(w.target, {"x": 1})



# ------------------------------------------------------ the hierarchy and the planner on it


def test_reach_hierarchy_is_registered_and_learns_to_reach():
    from hierarl.examples import AGENTS
    from hierarl.experiments.trials import run_trials

    w = _small()
    root = AGENTS["reach"](w)
    assert [op.name for op in root.operators] == ["Joint0(angle=2)", "Joint1(angle=-1)"]
    result = run_trials(w, root, 300, seed=0, max_steps=500)
    assert all(r["success"] for r in result.records[-50:])
    assert all(r["min_steps"] == w.min_steps(r_start, w.joint_goal())
               for r in result.records[:5]
               for r_start in [tuple(r["start"].values())])


def test_reach_joint_activities_move_only_their_own_joint_and_stay_within_sum_over_max():
    """With each joint activity on its own joint's effectors, no activity undoes another's
    work: the learned hierarchy reaches every target, in at most the sum of the per-joint
    distances, i.e. efficiency <= n once learned."""
    from hierarl.examples import AGENTS
    from hierarl.experiments.trials import run_trials

    w = PlanarArm()
    root = AGENTS["reach"](w)
    for i, joint in enumerate(op.activity for op in root.operators):
        for effector in joint.operators:
            step = w.model(w.target, effector.index)
            assert [j for j in range(w.n_joints) if step[j] != w.target[j]] in ([i], []), effector
    records = run_trials(w, root, 400, seed=1, max_steps=1000).records
    assert all(r["success"] for r in records)
    assert np.mean([r["efficiency"] for r in records[-100:]]) <= w.n_joints


def test_reach_refuses_an_unknown_effector_choice():
    from hierarl.examples import reach

    with pytest.raises(SpecError, match="effectors must be 'own' or 'all'"):
        reach(PlanarArm(), effectors="some")


@pytest.mark.parametrize("kw", [{}, {"speeds": (2, 1, 3)}, {"locked": (1,)}, {"start_range": 3}])
def test_model_planner_is_optimal_on_joint_goals(kw):
    """The oracle is exact (nothing obstructs), so efficiency 1.0 means shortest plans."""
    from hierarl.planner import Planner
    from hierarl.experiments.trials import run_trials

    w = PlanarArm(limit=6, target=(3, -4, 5), **kw)
    result = run_trials(w, Planner("model", goal=w.joint_goal()), 30, seed=1,
                        max_steps=200)
    assert all(r["success"] for r in result.records)
    assert result.efficiencies == [1.0] * 30
