"""The vectorised advection channel: `VecAdvection` follows `Advection` channel for channel,
`AdvectionVecEnv` follows `AdvectionEnv` channel for channel (observations, rewards,
truncation and the next episode), and `SB3Flow(n_envs > 1)` learns from N channels while the
trial run measures its own world. The tolerance is 1e-12, not bit equality: numpy's
vectorised sine and the window's dot product may round in another last bit."""

from __future__ import annotations

import numpy as np
import pytest

from hierarl.domains.advection import AdvectionEnv
from hierarl.domains.advection.vector import VecAdvection
from hierarl.domains.advection.world import Advection
from hierarl.errors import SpecError, WorldError
from hierarl.shaping import ContinuityPenalty, CostReward

TOL = {"rtol": 1e-12, "atol": 1e-12}


@pytest.mark.parametrize("kwargs", [{"n_cells": 100}, {"n_cells": 200, "harmonics": 3},
                                    {"n_cells": 100, "probes": (10.0, 12.5, 17.0)},
                                    {"n_cells": 100, "warmup": 0},
                                    {"n_cells": 100, "warmup": 150}])
def test_each_channel_follows_the_scalar_world_from_the_same_seed(kwargs):
    n, seeds = 4, [3, 1, 4, 1]
    worlds = [Advection(**kwargs) for _ in range(n)]
    channels = VecAdvection(Advection(**kwargs), n)
    start = channels.reset([np.random.default_rng(s) for s in seeds])
    np.testing.assert_allclose(start, [w.reset(np.random.default_rng(s))
                                       for w, s in zip(worlds, seeds)], **TOL)
    rng = np.random.default_rng(0)
    for step in range(1500):  # past the ring buffer's slack and many forcing tables
        if step % 2:
            controls = rng.uniform(-1.5, 1.5, n) * worlds[0].max_control  # saturates too
            states = channels.apply(controls)
            expected = [w.apply(c) for w, c in zip(worlds, controls)]
        else:
            levels = rng.integers(0, len(worlds[0].levels), n)
            states = channels.step(levels)
            expected = [w.step(int(k)) for w, k in zip(worlds, levels)]
        np.testing.assert_allclose(states, expected, **TOL)
    np.testing.assert_allclose(channels.u, [w.u for w in worlds], **TOL)
    np.testing.assert_array_equal(channels.t, [w.n for w in worlds])
    np.testing.assert_allclose(channels.episode_cost, [w.episode_cost for w in worlds],
                               rtol=1e-12)


def test_a_loaded_channel_continues_the_world_and_stores_back_its_episode():
    world, twin = Advection(n_cells=100), Advection(n_cells=100)
    world.reset(np.random.default_rng(7))
    twin.reset(np.random.default_rng(7))
    for _ in range(13):
        world.apply(0.3)
        twin.apply(0.3)
    channels = VecAdvection(Advection(n_cells=100), 3)
    channels.reset([np.random.default_rng(s) for s in range(3)])
    channels.load(1, world)
    for k in range(60):
        channels.apply(np.array([0.0, 0.1 * np.sin(k), 0.0]))
        twin.apply(0.1 * np.sin(k))
    channels.store(1, world)
    assert world.n == twin.n
    np.testing.assert_allclose(world.state, twin.state, **TOL)
    np.testing.assert_allclose(world.episode_cost, twin.episode_cost, rtol=1e-12)
    got, want = world.trial_measure(), twin.trial_measure()
    assert got["cost_reduction"] == pytest.approx(want["cost_reduction"], rel=1e-9)


@pytest.mark.parametrize("call, match", [
    (lambda c: c.apply(np.zeros(3)), "2 finite controls"),
    (lambda c: c.apply(np.array([0.0, np.nan])), "2 finite controls"),
    (lambda c: c.step(np.array([0, 99])), "level numbers in 0..10"),
    (lambda c: c.step(np.array([0.5, 1.0])), "level numbers"),
    (lambda c: c.reset([np.random.default_rng(0)]), "one generator per channel")])
def test_bad_input_is_a_world_error_saying_what_is_valid(call, match):
    channels = VecAdvection(Advection(n_cells=100), 2)
    channels.reset([np.random.default_rng(0), np.random.default_rng(1)])
    with pytest.raises(WorldError, match=match):
        call(channels)


@pytest.mark.parametrize("n", [0, 1.5, True])
def test_the_channel_count_must_be_a_positive_integer(n):
    with pytest.raises(WorldError, match="VecAdvection.n must be an integer >= 1"):
        VecAdvection(Advection(n_cells=100), n)


@pytest.mark.parametrize("reward", [CostReward("gaussian"), CostReward("linear", "positive"),
                                    "continuity"])
def test_the_vec_env_follows_advection_env_channel_for_channel(reward):
    pytest.importorskip("stable_baselines3")
    from hierarl.baselines.flow_vec_env import AdvectionVecEnv

    world = Advection(n_cells=100, episode_steps=30)
    if reward == "continuity":  # a reward that sees the states: called per channel
        reward = ContinuityPenalty.on(world.space, "control", weight=2.0, tolerance=0.1,
                                      base=CostReward("gaussian"))
    n, seed = 3, 11
    vec = AdvectionVecEnv(world, n, reward=reward, seed=seed)
    envs = [AdvectionEnv(Advection(n_cells=100, episode_steps=30), reward=reward,
                         continuous=True) for _ in range(n)]
    vec.reset()
    for i, env in enumerate(envs):
        obs, _ = env.reset(seed=seed + i)
        np.testing.assert_allclose(vec.channels.state[i], obs, rtol=1e-6)
    rng = np.random.default_rng(5)
    for step in range(75):  # two and a half episodes: truncation and the next episode
        actions = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        obs, rewards, dones, infos = vec.step(actions)
        for i, env in enumerate(envs):
            expected, r, terminated, truncated, info = env.step(actions[i])
            assert not terminated and dones[i] == truncated
            assert rewards[i] == pytest.approx(r, rel=1e-6, abs=1e-6)
            if truncated:
                assert infos[i]["TimeLimit.truncated"]
                assert infos[i]["episode_cost"] == pytest.approx(info["episode_cost"], rel=1e-12)
                env.reset()  # the env's own generator continues, as the channel's does
            np.testing.assert_allclose(vec.channels.state[i], env.world.state, **TOL)
        space = world.space  # observed as every SB3 agent sees a state: scaled to [-1, 1]
        scaled = 2.0 * (vec.channels.state - space.low) / (space.high - space.low) - 1.0
        assert obs.dtype == np.float32
        np.testing.assert_allclose(obs, scaled, atol=1e-6)


def test_sb3_flow_learns_from_n_channels_and_measures_the_runs_world():
    pytest.importorskip("stable_baselines3")
    from hierarl.baselines import SB3Flow
    from hierarl.experiments.trials import TrialRun

    def records(seed, n_envs=3):
        world = Advection(n_cells=100, episode_steps=40)
        run = TrialRun(world, SB3Flow(reward=CostReward("gaussian"), n_envs=n_envs,
                                      n_steps=64), 3, seed, max_steps=40)
        while not run.done:
            run.step()
        return run.records

    first = records(0)
    assert [r["steps"] for r in first] == [40, 40, 40]
    assert [r["info"]["learned_steps"] for r in first] == [120, 240, 360]
    for r in first:  # the trial is the run's world's own episode, measured by the world
        assert r["measure"]["no_control_cost"] > r["measure"]["oracle_cost"]
        assert np.isfinite(r["measure"]["cost_reduction"])
    again = records(0)
    assert [r["measure"] for r in again] == [r["measure"] for r in first]
    assert [r["measure"] for r in records(1)] != [r["measure"] for r in first]


def test_several_channels_need_ppo():
    from hierarl.baselines import SB3Flow

    with pytest.raises(SpecError, match="SB3Flow.n_envs"):
        SB3Flow(n_envs=0)
    with pytest.raises(SpecError, match="SB3Flow.n_envs: got 4 with algorithm 'DQN'"):
        SB3Flow(algorithm="DQN", continuous=False, n_envs=4)


def test_history_rewards_get_one_copy_per_channel_and_a_spec_reward_is_built_per_world():
    pytest.importorskip("stable_baselines3")
    from hierarl.baselines import SB3Flow
    from hierarl.baselines.flow_vec_env import AdvectionVecEnv
    from hierarl.domains.advection import DisplacementConservation
    from hierarl.domains.advection.reward_spec import FlowRewardSpec
    from hierarl.experiments.trials import TrialRun

    world = Advection(n_cells=100, episode_steps=20)
    vec = AdvectionVecEnv(world, 3, reward=DisplacementConservation.of(world), seed=0)
    envs = [AdvectionEnv(Advection(n_cells=100, episode_steps=20),
                         reward=DisplacementConservation.of(world), continuous=True)
            for _ in range(3)]
    vec.reset()
    for i, env in enumerate(envs):
        env.reset(seed=i)
    for _ in range(10):
        actions = np.full((3, 1), 0.3, dtype=np.float32)
        _, rewards, _, _ = vec.step(actions)
        expected = [env.step(a)[1] for env, a in zip(envs, actions)]
        np.testing.assert_allclose(rewards, expected, rtol=1e-9)
    spec = FlowRewardSpec(shape="displacement", belief=1.0, belief_form="thesis")
    run = TrialRun(world, SB3Flow(reward=spec, n_envs=2, n_steps=32), 2, 0, max_steps=20)
    while not run.done:
        run.step()
    assert [r["info"]["learned_steps"] for r in run.records] == [40, 80]
