"""ArmPush: the arm's kinematics reused, real contact (no tunnelling, a block that stops, a rim
that keeps it on the table), determinism, no oracle, rendering, Gymnasium, and the cell view
and curriculum runner that let a tabular learner push."""

from __future__ import annotations

import copy
import itertools
import math
import pickle

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

from hierarl.activities import FlatQ
from hierarl.errors import WorldError
from hierarl.experiments.procedures.curriculum import (CurriculumSpec, CurriculumStage, PushTask,
                                            curriculum_run)
from hierarl.experiments.trials import TrialRun
from hierarl.domains import world_class
from hierarl.worlds import ArmPush, CellState, CellView
from hierarl.domains.arm.push import OVERLAP_TOLERANCE
from hierarl.domains.arm import ARM_PUSH_ID

# the learning task of experiments/curriculum_push.toml: 2 links, 9 actions
SMALL = dict(links=(0.4, 0.3), limit=8, block=(0.62, -0.1), target=(0.62, 0.1))


@pytest.fixture(scope="module")
def small() -> ArmPush:
    return ArmPush(**SMALL)


def _block(world: ArmPush, state) -> tuple[float, float, float]:
    n = world.n_joints
    return tuple(state[n:n + 3])


def _best_push(world: ArmPush, state, toward) -> tuple[int, tuple]:
    """The effector that brings the block nearest `toward` from `state`, and where it leads."""
    n = world.n_joints
    results = [(math.dist(world.model(state, e)[n:n + 2], toward), e) for e in
               range(len(world.effectors))]
    _, e = min(results)
    return e, world.model(state, e)


def test_registered_and_built_on_the_planar_arm(small):
    assert world_class("arm-push") is ArmPush
    assert list(small.space.names) == ["q0", "q1", "block_x", "block_y", "block_angle"]
    assert [e.name for e in small.effectors] == [e.name for e in small.arm.effectors]
    assert small.state == (*small.contact, *small.block_start, 0.0)


def test_finger_kinematics_agree_with_the_arm_on_every_lattice_configuration(small):
    for q in itertools.product(range(-small.arm.limit, small.arm.limit + 1), repeat=2):
        assert small._finger_at(q) == pytest.approx(small.arm.end_effector(q), abs=1e-12)


def test_contact_configuration_is_behind_the_block_and_clear_of_it(small):
    state = small.state
    fx, fy = small.finger(state)
    (bx, by), (tx, ty) = small.block_start, small.target
    # behind: on the far side of the block from the target
    assert (fx - bx) * (tx - bx) + (fy - by) * (ty - by) < 0
    assert small.overlap(state) == 0.0


def _pushes_to_goal(world: ArmPush, state, depth: int) -> list[tuple]:
    """The states of a shortest effector sequence (at most `depth`) to the default goal."""
    paths, seen = [[state]], {state}
    for _ in range(depth):
        longer = []
        for path in paths:
            for e in range(len(world.effectors)):
                nxt = world.model(path[-1], e)
                if nxt in seen:
                    continue
                if world.goal_holds(nxt, world.default_goal):
                    return path + [nxt]
                seen.add(nxt)
                longer.append(path + [nxt])
        paths = longer
    return []


def test_a_push_moves_the_block_toward_the_target_and_the_goal_is_reachable(small):
    _, pushed = _best_push(small, small.state, small.target)
    assert (math.dist(_block(small, pushed)[:2], small.target)
            < math.dist(small.block_start, small.target) - 0.05)
    path = _pushes_to_goal(small, small.state, 3)
    assert path and small.goal_holds(path[-1], small.default_goal)
    assert all(small.overlap(s) <= OVERLAP_TOLERANCE for s in path)


def test_the_block_stops_when_no_longer_pushed(small):
    _, pushed = _best_push(small, small.state, small.target)
    assert _block(small, pushed) != _block(small, small.state)
    assert small.model(pushed, 0) == pushed  # holding still: nothing moves
    # the arm moving away leaves the block where it came to rest
    away = [small.model(pushed, e) for e in range(len(small.effectors))]
    untouched = [s for s in away if small.overlap(s) == 0.0
                 and small._clearance(s) > 0.05]
    assert untouched and all(_block(small, s) == _block(small, pushed) for s in untouched)


def test_skipping_the_physics_far_from_the_block_is_exact():
    world = ArmPush(**SMALL, start_range=4)
    rng = np.random.default_rng(2)
    n, skipped = world.n_joints, 0
    for _ in range(150):
        state = world.reset(rng)
        e = int(rng.integers(1, 9))
        q, q_next = state[:n], world.arm.model(state[:n], e)
        if q_next == q:
            continue
        bound = math.radians(world.arm.resolution) * sum(
            abs(b - a) * sum(world.arm.links[i:]) for i, (a, b) in enumerate(zip(q, q_next)))
        simulated = world._push(state, q, q_next, bound)
        assert world.model(state, e) == simulated
        skipped += simulated[n:] == state[n:]
    assert skipped > 20


def test_transitions_are_pure_and_a_seed_gives_one_trajectory():
    def trajectory(seed: int) -> list[tuple]:
        world = ArmPush(**SMALL, start_range=2)
        rng = np.random.default_rng(seed)
        states = [world.reset(rng)]
        for e in rng.integers(0, len(world.effectors), 40).tolist():
            states.append(world.step(e))
        return states

    a, b = trajectory(3), trajectory(3)
    assert a == b
    assert a != trajectory(4)
    world = ArmPush(**SMALL, start_range=2)
    for s, t in zip(a, a[1:]):  # any state, in any order, gives the same successor
        assert any(world.model(s, e) == t for e in range(len(world.effectors)))
    _, pushed = _best_push(world, world.state, world.target)
    assert world.model(world.state, _best_push(world, world.state, world.target)[0]) == pushed


def test_a_free_block_left_overlapping_by_the_last_substep_is_settled_out_not_refused():
    """Found by the property test below (seed 2): a move that ended with the finger 1.1 mm into
    a free block was refused as a jam; settling now lasts until the contact has pushed the
    block out, so the move is made."""
    world = ArmPush(**SMALL, start_range=2)
    state = (-3, 5, 0.6058355731640424, -0.1385528743142094, -0.7733344087233149)
    after = world.model(state, world.effector("0-").index)
    assert after[:2] == (-3, 4) and after[2:] != state[2:]
    assert world.overlap(after) <= OVERLAP_TOLERANCE


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1),
       actions=st.lists(st.integers(0, 8), min_size=1, max_size=25))
def test_no_tunnelling_and_the_block_stays_on_the_table(seed, actions):
    world = ArmPush(**SMALL, start_range=2)
    state = world.reset(np.random.default_rng(seed))
    x0, x1, y0, y1 = world.table
    for e in actions:
        before, state = state, world.step(e)
        assert all(math.isfinite(v) for v in state)
        # never flung: no farther than the finger's path (<= 0.175 m here) plus a short slide
        assert math.dist(before[2:4], state[2:4]) < 0.2
        # and never jammed: the rim is out of reach, so the arm always makes its lattice move
        assert state[:2] == world.arm.model(before[:2], e)
        assert world.overlap(state) <= OVERLAP_TOLERANCE
        bx, by, angle = _block(world, state)
        assert x0 <= bx <= x1 and y0 <= by <= y1 and -45.0 <= angle < 45.0
        assert all(-world.arm.limit <= q <= world.arm.limit for q in state[:2])


def test_random_pushes_touch_the_block_and_never_overlap_it():
    """The property test's setting, checked to exercise contact at all."""
    world = ArmPush(**SMALL, start_range=2)
    rng = np.random.default_rng(0)
    moved = worst = 0
    for _ in range(20):
        state = world.reset(rng)
        for e in rng.integers(0, 9, 20).tolist():
            after = world.step(e)
            moved += _block(world, after) != _block(world, state)
            worst = max(worst, world.overlap(after))
            state = after
    assert moved >= 10
    assert worst <= OVERLAP_TOLERANCE


def test_a_block_squeezed_into_a_corner_of_the_rim_is_refused_never_flung():
    world = ArmPush(links=(0.4, 0.3), limit=8, block=(0.5, -0.2), target=(0.6, -0.1),
                    table=(-1.0, 0.66, -1.0, 0.03))
    half = world.block_size / 2
    corner = (world.table[1] - half - 5e-4, world.table[3] - half - 5e-4, 0.0)
    tried = refused = 0
    for q in itertools.product(range(-8, 9), repeat=2):
        state = (*q, *corner)
        if world.overlap(state) > 0 or world._clearance(state) < 0.02:
            continue
        for e in range(1, 9):  # moves that would put the finger where the block is
            fx, fy = world.arm.end_effector(world.arm.model(q, e))
            if abs(fx - corner[0]) < half and abs(fy - corner[1]) < half:
                after = world.model(state, e)
                tried += 1
                refused += after == state
                assert world.overlap(after) <= OVERLAP_TOLERANCE
                assert math.dist(after[2:4], corner[:2]) < 0.1
    assert tried and refused


def test_locked_joints_speeds_and_closer_starts_come_from_the_arm():
    world = ArmPush(**SMALL, locked=[1], start_range=3, speeds=[2, 1])
    rng = np.random.default_rng(1)
    for _ in range(50):
        s = world.reset(rng)
        assert s[1] == world.contact[1]
        assert abs(s[0] - world.contact[0]) <= 3 and (s[0] - world.contact[0]) % 2 == 0
        assert world.overlap(s) == 0.0
    for e in range(9):
        assert world.model(world.state, e)[1] == world.contact[1]


def test_no_oracle_for_pushing(small):
    """Trial efficiency is None too: see test_flat_q_learns_through_the_cell_view."""
    assert small.min_steps(small.state, small.default_goal) is None


def test_goals(small):
    n = small.n_joints
    s = small.state
    tx, ty = small.target
    at = (*s[:n], tx + 0.03, ty - 0.03, 40.0)
    assert small.goal_holds(at, small.default_goal)
    assert not small.goal_holds((*s[:n], tx + 0.05, ty - 0.05, 0.0), small.default_goal)
    assert small.goal_holds(at, {"block_x": tx + 0.07})
    assert small.goal_holds(at, {"block_angle": -47.0})  # 40 and -47: 3 degrees apart mod 90
    assert not small.goal_holds(at, {"block_angle": -44.0})  # 6 degrees > angle_tolerance
    assert small.goal_holds(at, {"q0": s[0]}) and not small.goal_holds(at, {"q0": s[0] + 1})
    with pytest.raises(WorldError, match="goal variable 'colour'"):
        small.goal_holds(at, {"colour": 1})


@pytest.mark.parametrize("kwargs, match", [
    (dict(block=(3.0, 0.0)), "block=.*on the table"),
    (dict(target=(0.6, 2.0)), "target=.*on the table"),
    (dict(target=(0.6, -0.08)), "within radius"),
    (dict(links=(0.2, 0.1)), "no arm configuration"),
    (dict(table=(1.0, -1.0, -1.0, 1.0)), "x_min < x_max"),
    (dict(table=(0, 1)), "table must be"),
    (dict(block_size=0.0), "block_size must be a finite number > 0"),
    (dict(step_time=float("nan")), "step_time"),
    (dict(friction=-0.1), "friction"),
    (dict(block="here"), "block must be a point"),
    (dict(contact=(99, 0, 0)), "contact="),
    (dict(locked=[0, 1, 2]), "at least one joint"),
])
def test_bad_parameters_name_the_field(kwargs, match):
    with pytest.raises(WorldError, match=match):
        ArmPush(**kwargs)


def test_bad_states_and_effectors(small):
    n = small.n_joints
    with pytest.raises(WorldError, match="no effector 9"):
        small.model(small.state, 9)
    with pytest.raises(WorldError, match="overlaps the block"):
        small.set_state((*small.contact, *small.finger(small.state), 0.0))
    with pytest.raises(WorldError, match="lattice integers"):
        small.set_state((0.5, 0, *small.state[n:]))
    with pytest.raises(WorldError, match="outside"):
        small.set_state((0, 0, 5.0, 0.0, 0.0))


def test_render_svg_and_png(small, tmp_path):
    _, pushed = _best_push(small, small.state, small.target)
    small.set_state(pushed)
    svg = small.render(tmp_path / "push.svg", trajectory=[small.contact + small.block_start
                                                          + (0.0,), pushed])
    assert svg.read_text().lstrip().startswith("<?xml") and "<svg" in svg.read_text()
    png = small.render(tmp_path / "push.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(WorldError, match=".svg or .png"):
        small.render(tmp_path / "push.gif")


def test_copies_and_pickles_step_like_the_original(small):
    state = small.state
    e, pushed = _best_push(small, state, small.target)
    for twin in (copy.deepcopy(small), pickle.loads(pickle.dumps(small))):
        assert twin.model(state, e) == pushed
    assert small.model(state, e) == pushed


def test_gymnasium_check_env_passes():
    env = gymnasium.make(ARM_PUSH_ID, **SMALL, start_range=2).unwrapped
    check_env(env)
    obs, info = env.reset(seed=0)
    assert info["min_steps"] is None and env.observation_space.contains(obs)


# -- the cell view ----------------------------------------------------------------------------
def test_cell_view_gives_cells_and_keeps_the_exact_state(small):
    view = CellView(ArmPush(**SMALL, start_range=2),
                    {"block_x": (0.45, 0.75, 6), "block_y": (-0.16, 0.14, 6)})
    assert [(v.name, v.low, v.high, v.discrete) for v in view.space][2:4] == [
        ("block_x", 0, 5, True), ("block_y", 0, 5, True)]
    s = view.reset(np.random.default_rng(0))
    assert isinstance(s, CellState) and s[2:4] == (3, 1)  # (0.62, -0.1): cells 3 and 1
    assert s.exact[2:4] == (0.62, -0.1)
    e, _ = _best_push(view.world, s.exact, view.world.target)
    after = view.step(e)
    assert after.exact == view.world.model(s.exact, e)
    assert view.set_state(s) == s and view.state.exact == s.exact
    assert pickle.loads(pickle.dumps(after)).exact == after.exact
    assert copy.deepcopy(after).exact == after.exact
    assert view.goal_holds(after, view.default_goal) == view.world.goal_holds(after.exact,
                                                                              view.default_goal)
    assert view.view((*s.exact[:2], 9.0 / 10, -1.0, 0.0))[2:4] == (5, 0)  # clamped
    with pytest.raises(WorldError, match="without the exact state"):
        view.set_state(tuple(s))


@pytest.mark.parametrize("cells, match", [
    ({}, "at least one"),
    ({"colour": (0, 1, 2)}, "not variables"),
    ({"block_x": (0, 1)}, r"\(low, high, n\)"),
    ({"block_x": (1, 0, 2)}, "low < high"),
    ({"block_x": (0, 1, 0)}, "n must be an integer >= 1"),
])
def test_cell_view_bad_cells(small, cells, match):
    with pytest.raises(WorldError, match=match):
        CellView(small, cells)


def test_flat_q_learns_through_the_cell_view():
    view = CellView(ArmPush(**SMALL, start_range=1),
                    {"block_x": (0.47, 0.77, 6), "block_y": (-0.15, 0.15, 6),
                     "block_angle": (-45.0, 45.0, 1)})
    run = TrialRun(view, FlatQ(initial_value=-10.0), trials=60, seed=0, max_steps=60)
    records = [run.step() for _ in range(60)]
    assert any(r["success"] for r in records)
    assert all(r["efficiency"] is None for r in records)


# -- the curriculum runner on pushing ---------------------------------------------------------
def test_curriculum_runner_pushes_with_equal_shares_and_one_seed_one_result():
    spec = CurriculumSpec(links=[0.4, 0.3], limit=8, push=PushTask(), budget=1200,
                          test_every=600, test_episodes=3, max_steps=40, initial_value=-10.0,
                          seeds=1, curricula={"joints": [CurriculumStage(locked=[1]),
                                                        CurriculumStage()]})
    a, b = (curriculum_run(spec, "joints", 0) for _ in range(2))
    assert a == b
    assert a["stage_ends"] == [600, 1200] and a["test_min_steps_mean"] is None
    assert all(0.0 <= p["success_rate"] <= 1.0 for p in a["curve"])


def _push_spec(**overrides) -> CurriculumSpec:
    from pathlib import Path

    from hierarl.experiments.spec import load_spec

    toml = Path(__file__).resolve().parents[1] / "experiments" / "curriculum_push.toml"
    return load_spec(toml, [f"{k}={v}" for k, v in overrides.items()], model=CurriculumSpec)


def test_the_published_spec_builds_its_pushing_sub_tasks():
    spec = _push_spec()
    target = spec.target_world()
    assert isinstance(target, CellView) and isinstance(target.world, ArmPush)
    start = target.reset(np.random.default_rng(0))
    assert start[2:4] == (3, 1)  # the block's start at the centre of its cell
    tx, ty = target.world.target
    assert target.view((*start.exact[:2], tx, ty, 0.0))[2:4] == (3, 5)
    for stages in spec.curricula.values():
        for stage in stages:
            assert isinstance(spec.stage_world(stage).world, ArmPush)


@pytest.mark.slow
def test_no_curriculum_learns_to_push_and_beats_increasing_joints_at_an_equal_budget():
    """experiments/curriculum_push.toml, 3 of its 10 runs (experiments/README.md: 0.95 / 0.79)."""
    spec = _push_spec(seeds=3)
    final = {c: [curriculum_run(spec, c, i)["curve"][-1]["success_rate"] for i in range(3)]
             for c in ("none", "increasing_joints")}
    assert np.mean(final["none"]) >= 0.9
    assert np.mean(final["none"]) > np.mean(final["increasing_joints"])
