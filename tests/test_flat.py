"""`FlatQ`: the flat tabular Q-learning baseline, through the same `TrialRun` as every agent."""

from __future__ import annotations

import numpy as np
import pytest

import hierarl as hr
from hierarl import DivergenceError, SpecError
from hierarl.activities import EpsilonGreedy, FlatQ, Softmax
from hierarl.experiments.trials import TrialRun
from hierarl.state import StateSpace, StateVar
from hierarl.worlds.base import World

from _support import Grid as _Grid

GAMMA = FlatQ().gamma


class Grid(_Grid):
    """The 6 x 6 grid toward (5, 5), starting in the left half (x <= 2)."""

    def __init__(self) -> None:
        super().__init__(goal=(5, 5), start_x_max=2)


def reduced_gripper() -> hr.GripperBlock:
    return hr.GripperBlock(start_distance=(1, 4), start_arm=(0, 3))


def run(world: World, agent: FlatQ, trials: int, seed: int = 0, **kw) -> TrialRun:
    trial_run = TrialRun(world, agent, trials, seed, **kw)
    while not trial_run.done:
        trial_run.step()
    return trial_run


def without_clock(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_seconds"} for r in records]


def optimal_q(world: World, state: tuple, effector: int) -> float:
    """Q*(s, a) under -1 per step and discount GAMMA: -1, plus gamma V*(s') unless s' is the goal,
    where V*(s) = -(1 - gamma^k) / (1 - gamma) for the k = min_steps(s) steps of a shortest path."""
    k = world.min_steps(world.model(state, effector), world.default_goal)
    return -1.0 - GAMMA * (1.0 - GAMMA ** k) / (1.0 - GAMMA)


# ------------------------------------------------------------------------------------ learning


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_learns_near_optimal_paths(seed):
    """alpha 0.1 from optimistic zeros: every (state, effector) must be tried, and its value
    brought down to the truth, before the greedy path is the shortest one."""
    efficiencies = run(Grid(), FlatQ(), 1000, seed).result().efficiencies
    assert np.mean(efficiencies[:50]) > 5.0  # the first trials explore the whole grid
    assert np.mean(efficiencies[-200:]) < 1.1  # then shortest paths, bar 2 % exploration


def test_values_stay_optimistic_and_converge_to_the_discounted_step_count():
    """With Q initialised at 0 >= Q*, every backup keeps Q >= Q* (any alpha in (0, 1]); with
    alpha 1 in a deterministic world, the greedy value of each start state becomes exactly V*."""
    world = Grid()
    agent = run(world, FlatQ(alpha=1.0), 300).agent
    goal = world.default_goal
    for x in range(6):
        for y in range(6):
            if world.goal_holds((x, y), goal):
                continue
            q = agent.values((x, y))
            assert all(q[a] >= optimal_q(world, (x, y), a) - 1e-4 for a in range(4))
    for start in [(x, y) for x in range(3) for y in range(6)]:
        k = world.min_steps(start, goal)
        assert agent.values(start).max() == pytest.approx(-(1 - GAMMA ** k) / (1 - GAMMA), rel=1e-5)


@pytest.mark.slow
def test_learns_on_a_reduced_gripper():
    """Narrow start ranges do not shrink the gripper for a flat learner: it explores all 6,026
    reachable states (~400k steps) before its first success, so this takes ~1M steps (slow).
    Alpha 1, the exact backup in a deterministic world, is the quickest to show the curve fall."""
    res = run(reduced_gripper(), FlatQ(alpha=1.0), 1200).result()
    blocks = res.efficiency_curve(100)
    assert not any(r["success"] for r in res.records[:100])
    assert blocks[-1] < blocks[0] / 3
    assert res.records[-1]["info"]["states_seen"] <= 6026  # every reachable gripper state


# ---------------------------------------------------------------------------- trials and records


def test_records_describe_each_trial():
    world = reduced_gripper()
    res = run(world, FlatQ(), 5, max_steps=200).result()
    assert res.config["agent"] == "flat"
    seen = [r["info"]["states_seen"] for r in res.records]
    assert seen == sorted(seen) and seen[0] > 1  # the table persists across trials
    for r in res.records:
        assert r["decisions"] == r["steps"] and r["invocations"] == {}


def test_a_capped_trial_is_a_failure():
    world = reduced_gripper()
    trial_run = TrialRun(world, FlatQ(), 1, seed=0, max_steps=5)
    record = trial_run.step()
    assert record["min_steps"] > 5  # the paper's goal lifts the block 20 units
    assert record["success"] is False and record["steps"] == 5
    assert record["efficiency"] == pytest.approx(5 / record["min_steps"])


def test_a_start_at_the_goal_is_a_success_in_no_steps():
    world = Grid()
    agent = FlatQ()(world, np.random.default_rng(0), 100)
    outcome = agent.run_trial((5, 5), 0)
    assert outcome.success and outcome.steps == 0


def test_same_seed_same_records_different_seeds_differ():
    world = reduced_gripper()
    a, b, c = (run(world, FlatQ(), 20, seed, max_steps=300).records for seed in (3, 3, 4))
    assert without_clock(a) == without_clock(b)
    assert without_clock(a) != without_clock(c)


def test_a_resumed_run_continues_as_the_uninterrupted_one(tmp_path):
    world = Grid()
    whole = run(world, FlatQ(), 30, seed=5)
    half = TrialRun(world, FlatQ(), 30, seed=5)
    for _ in range(15):
        half.step()
    half.save(tmp_path / "run.pkl")
    # the world is this file's, so the loader must be told to trust its classes
    resumed = TrialRun.load(tmp_path / "run.pkl", allow=[__name__])
    while not resumed.done:
        resumed.step()
    assert without_clock(resumed.records) == without_clock(whole.records)


def test_any_exploration_strategy_can_drive_it():
    res = run(Grid(), FlatQ(exploration=Softmax(0.5)), 50).result()
    assert res.config["agent"] == "flat(exploration=Softmax(temperature=0.5))"
    assert sum(r["success"] for r in res.records) > 40


# ------------------------------------------------------------------------------------- errors


@pytest.mark.parametrize("field, value", [
    ("alpha", 0.0), ("alpha", 1.5), ("alpha", float("nan")), ("alpha", True),
    ("gamma", -0.1), ("gamma", 1.01), ("initial_value", float("inf")),
    ("initial_value", 1e39), ("exploration", 0.1), ("reward", "distance-reduction"),
])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(SpecError, match=rf"FlatQ\.{field}: got"):
        FlatQ(**{field: value})


class NoGoal(Grid):
    default_goal = None


def test_a_world_without_default_goal_or_with_continuous_state_is_refused():
    with pytest.raises(SpecError, match="grid has no default_goal"):
        FlatQ()(NoGoal(), np.random.default_rng(0), 10)
    world = Grid()
    world.space = StateSpace([StateVar("x", 0, 5), StateVar("y", 0, 5, discrete=False)])
    with pytest.raises(SpecError, match=r"continuous variables \['y'\]"):
        FlatQ()(world, np.random.default_rng(0), 10)
    with pytest.raises(SpecError, match="max_steps"):
        FlatQ()(Grid(), np.random.default_rng(0), 0)


def test_a_non_finite_value_raises_divergence_naming_state_and_action():
    world = Grid()
    agent = FlatQ(exploration=EpsilonGreedy(0.0))(world, np.random.default_rng(0), 100)
    agent.q[:] = np.nan  # a table poisoned from outside: learning must stop, not spread it
    with pytest.raises(DivergenceError,
                       match=r"flat\(.*\) at state \{'x': 0.0, 'y': 0.0\}.*operator 'x\+1'") as err:
        agent.run_trial((0, 0), 7)
    assert err.value.trial == 7
