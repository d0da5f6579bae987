"""`WorldEnv` and the `hierarl/GripperBlock-v0` id: Gymnasium's API, the -1 return, seeding."""

from __future__ import annotations

import subprocess
import sys
from collections import deque

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from hierarl.errors import WorldError
from hierarl.worlds import GripperBlock, World
from hierarl.domains.gripper import GRIPPER_ID
from hierarl.worlds.gym import WorldEnv, register_envs

# Gymnasium reports API problems as warnings: here every one of them fails the test.
pytestmark = pytest.mark.filterwarnings("error")


def _optimal_actions(world: World, start: tuple, goal: dict) -> list[int]:
    """A shortest effector sequence from `start` to `goal`, by BFS over `world.model`."""
    parent: dict[tuple, tuple[tuple, int] | None] = {start: None}
    frontier = deque([start])
    while frontier:
        s = frontier.popleft()
        if world.goal_holds(s, goal):
            actions = []
            while parent[s] is not None:
                s, e = parent[s]
                actions.append(e)
            return actions[::-1]
        for e in range(len(world.effectors)):
            t = world.model(s, e)
            if t not in parent:
                parent[t] = (s, e)
                frontier.append(t)
    raise AssertionError(f"goal {goal} unreachable from {start}")


def test_check_env_passes_on_the_registered_env():
    check_env(gymnasium.make(GRIPPER_ID).unwrapped)


def test_check_env_passes_with_a_custom_goal_and_world():
    # built directly there is no spec for check_env to remake the env from for its render-mode
    # pass, and it warns; there are no render modes to check, so that pass is skipped
    env = WorldEnv(GripperBlock(block_width=2, solid=True), goal={"distance": 0, "aperture": 2})
    check_env(env, skip_render_check=True)


def test_make_gives_spaces_matching_the_world():
    env = gymnasium.make(GRIPPER_ID, block_width=3)
    world = env.unwrapped.world
    assert world.block_width == 3
    assert env.action_space == gymnasium.spaces.Discrete(6)
    assert env.observation_space.dtype == np.float32
    np.testing.assert_array_equal(env.observation_space.low, world.space.low)
    np.testing.assert_array_equal(env.observation_space.high, world.space.high)
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    assert set(info) == {"state", "min_steps"}
    assert list(info["state"]) == world.space.names
    np.testing.assert_array_equal(obs, list(info["state"].values()))


def test_register_envs_twice_is_silent():
    register_envs()
    register_envs()
    assert gymnasium.spec(GRIPPER_ID).entry_point == "hierarl.worlds.gym:world_env"
    assert gymnasium.spec(GRIPPER_ID).kwargs == {"hierarl_world": "gripper"}


def test_module_prefixed_id_works_in_a_fresh_interpreter():
    # Gymnasium >= 1.0 no longer loads the `gymnasium.envs` entry point, so a fresh process
    # knows the id only through the module prefix (or after importing hierarl.worlds.gym)
    code = ("import gymnasium; env = gymnasium.make('hierarl.worlds.gym:hierarl/GripperBlock-v0');"
            "env.reset(seed=0); print(type(env.unwrapped).__name__)")
    out = subprocess.run([sys.executable, "-W", "error", "-c", code], capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == "WorldEnv"


@pytest.mark.parametrize("seed", range(5))
def test_optimal_actions_terminate_in_min_steps_with_return_minus_min_steps(seed):
    env = gymnasium.make(GRIPPER_ID)
    world = env.unwrapped.world
    _, info = env.reset(seed=seed)
    start = tuple(world.state)
    actions = _optimal_actions(world, start, world.default_goal)
    assert len(actions) == info["min_steps"] > 0
    total, terminated, truncated = 0.0, False, False
    for i, a in enumerate(actions):
        assert not terminated, f"terminated early, after {i} of {len(actions)} steps"
        _, reward, terminated, truncated, _ = env.step(a)
        total += reward
    assert terminated and not truncated
    assert total == -info["min_steps"]


def test_truncated_at_the_step_cap():
    env = WorldEnv(GripperBlock(), max_episode_steps=5)
    env.reset(seed=0)
    away = GripperBlock().effector("loc-1").index  # never reaches the goal
    flags = [env.step(away)[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]


def test_reaching_the_goal_on_the_cap_is_terminated_not_truncated():
    world = GripperBlock()
    env = WorldEnv(world, max_episode_steps=1)
    env.reset(seed=0)
    world.set_state((4, 1, 19, 0, 19))  # gripping, one step below the top
    _, _, terminated, truncated, _ = env.step(world.effector("arm+1").index)
    assert terminated and not truncated


def test_same_seed_same_start_observations():
    def starts(env: WorldEnv) -> list[np.ndarray]:
        return [env.reset(seed=7)[0]] + [env.reset()[0] for _ in range(20)]

    a, b = starts(WorldEnv(GripperBlock())), starts(WorldEnv(GripperBlock()))
    np.testing.assert_array_equal(a, b)
    assert len({tuple(o) for o in a}) > 1, "unseeded resets should go on drawing new starts"
    other = WorldEnv(GripperBlock()).reset(seed=8)[0]
    assert not np.array_equal(a[0], other)


@pytest.mark.parametrize("action", [6, -1, 2.5, "loc+1"])
def test_invalid_action_raises_a_clear_error(action):
    env = WorldEnv(GripperBlock())
    env.reset(seed=0)
    with pytest.raises(WorldError, match=r"valid actions are 0\.\.5.*'loc\+1'"):
        env.step(action)


def test_step_before_reset_raises():
    with pytest.raises(gymnasium.error.ResetNeeded):
        WorldEnv(GripperBlock()).step(0)


@pytest.mark.parametrize("goal, match", [
    ({"height": 3}, "not a state variable"),
    ({"aperture": 11}, "bounds"),
    ({}, "non-empty mapping"),
])
def test_invalid_goal_raises(goal, match):
    with pytest.raises(WorldError, match=match):
        WorldEnv(GripperBlock(), goal=goal)


def test_render_modes_other_than_none_are_refused():
    with pytest.raises(WorldError, match="no render modes"):
        gymnasium.make(GRIPPER_ID, render_mode="human")
