"""The `hierarl/RodPositioning-v0` and `hierarl/PlanarArm-v0` ids: `check_env`, goals on the
tip and the end effector, returns against the oracle, seeding (as `test_gym.py` for the
gripper)."""

from __future__ import annotations

import gymnasium
import pytest
from gymnasium.utils.env_checker import check_env

from hierarl.errors import WorldError
from hierarl.planner import DifferenceTable, GoalRegion, MeansEnds
from hierarl.domains import declared_table
from hierarl.worlds import PlanarArm, RodPositioning
from hierarl.domains.arm import ARM_ID
from hierarl.domains.rod import ROD_ID
from hierarl.worlds.gym import WorldEnv

pytestmark = pytest.mark.filterwarnings("error")


@pytest.mark.parametrize("env_id, kwargs", [
    (ROD_ID, {}), (ROD_ID, {"size": 12, "obstacles": [(5, 5, 7, 7)], "target": (10.0, 10.0)}),
    (ARM_ID, {}), (ARM_ID, {"links": (0.5, 0.4), "limit": 6, "resolution": 20.0,
                            "target": (2, -3), "radius": 0.1}),
])
def test_the_ids_pass_gymnasiums_env_checker(env_id, kwargs):
    env = gymnasium.make(env_id, **kwargs)
    check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info["min_steps"] is not None


def _planned_return(env: WorldEnv, table: DifferenceTable) -> tuple[float, bool, int]:
    obs, info = env.reset(seed=3)
    world = env.unwrapped.world
    start = tuple(int(v) for v in obs)
    plan = MeansEnds(table).plan(start, env.unwrapped.goal,
                                 GoalRegion(world.space, env.unwrapped.goal,
                                            world.goal_states(env.unwrapped.goal)))
    total, terminated = 0.0, False
    for step in plan:
        obs, reward, terminated, truncated, _ = env.step(world.effector(step.operator).index)
        total += reward
    return total, terminated, info["min_steps"]


def test_an_optimal_episode_returns_minus_the_oracles_steps_on_both_worlds():
    rod = gymnasium.make(ROD_ID, size=12, obstacles=[(5, 5, 7, 7)], target=(10.0, 10.0))
    total, terminated, optimal = _planned_return(rod, DifferenceTable.from_model(rod.unwrapped.world))
    assert terminated and total == -optimal
    arm = gymnasium.make(ARM_ID)
    total, terminated, optimal = _planned_return(arm, declared_table(arm.unwrapped.world))
    assert terminated and total == -optimal


def test_the_arm_env_is_seeded_and_the_rod_env_starts_at_its_tasks_pose():
    a, b = gymnasium.make(ARM_ID), gymnasium.make(ARM_ID)
    starts = [(a.reset(seed=s)[0].tolist(), b.reset(seed=s)[0].tolist()) for s in range(5)]
    assert all(x == y for x, y in starts) and len({tuple(x) for x, _ in starts}) > 1
    rod = gymnasium.make(ROD_ID, start=(4, 4, 9))
    assert rod.reset(seed=1)[0].tolist() == [4.0, 4.0, 9.0]


def test_a_goal_on_neither_the_tip_nor_a_variable_is_refused():
    with pytest.raises(WorldError, match="target_x"):
        WorldEnv(RodPositioning(), goal={"tip": 1.0})
    with pytest.raises(WorldError, match="joint angles"):
        WorldEnv(PlanarArm(), goal={"q9": 1})
    env = WorldEnv(PlanarArm(), goal={"q0": 3})  # a joint goal is still a variable goal
    assert env.goal == {"q0": 3}
