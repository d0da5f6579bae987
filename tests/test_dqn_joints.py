"""DQNJoints, the curriculum thesis's DQN with one 3-way head per joint: the per-joint argmax
and epsilon, head growth, greedy tests that change nothing, determinism under a seed."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from hierarl.baselines.dqn_joints import DQNJoints  # noqa: E402
from hierarl.domains.arm.world import PlanarArm  # noqa: E402
from hierarl.errors import SpecError  # noqa: E402
from hierarl.experiments.evaluation import probe  # noqa: E402
from hierarl.experiments.trials import TrialRun  # noqa: E402

START = (-8, 0, 0)


def _arm(**kw) -> PlanarArm:
    return PlanarArm(limit=8, target=(3, -4, 5), start=START, **kw)


def _agent(world=None, **kw):
    spec = DQNJoints(learning_starts=20, buffer_size=100, exploration_steps=50, **kw)
    return spec(world or _arm(), np.random.default_rng(0), 12)


def _fix_heads(agent, values: np.ndarray) -> None:
    """Make every head output the constant `values[j]` whatever the input."""
    with torch.no_grad():
        for j, head in enumerate(agent.online.heads):
            head.weight.zero_()
            head.bias.copy_(torch.as_tensor(values[j], dtype=torch.float32))


def _weights(agent) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in agent.online.state_dict().values()] + [
        p.detach().numpy().copy() for p in agent.target.state_dict().values()]


def test_each_joint_takes_its_own_heads_argmax_mapped_to_the_combined_effector():
    world = _arm()
    agent = _agent(world)
    _fix_heads(agent, np.array([[0.0, 1.0, 0.5], [2.0, 0.0, 1.0], [0.0, 0.1, 0.3]]))
    codes = agent.joint_actions(agent._observe(START), None)
    assert codes == (1, 0, 2)  # -v, +v, hold
    assert world.effectors[agent._effector[codes]].name == "-+0"


def test_epsilon_is_per_joint_random_for_the_buffer_fill_then_decays_to_its_floor():
    agent = _agent()
    _fix_heads(agent, np.array([[1.0, 0.0, 0.0]] * 3))  # greedy: +v everywhere
    obs = agent._observe(START)
    agent.free_steps = [0, 10 ** 6, 10 ** 6]  # joint 0 still filling, the others decayed
    assert agent.epsilon(0) == 1.0 and agent.epsilon(1) == pytest.approx(0.01)
    rng = np.random.default_rng(1)
    draws = np.array([agent.joint_actions(obs, rng) for _ in range(3000)])
    assert set(np.unique(draws[:, 0])) == {0, 1, 2}  # uniform for the exploring joint
    assert abs(np.mean(draws[:, 0] == 0) - 1 / 3) < 0.05
    off = np.mean(draws[:, 1:] != 0)  # a decayed joint leaves its argmax w.p. ~ 0.01 * 2/3
    assert 0.0 < off < 0.02


def test_locked_joints_hold_and_unlocking_keeps_the_trained_heads_outputs():
    locked = _arm(locked=[1, 2])
    run = TrialRun(locked, DQNJoints(learning_starts=20, buffer_size=200), trials=6, seed=3,
                   max_steps=12)
    for _ in range(6):
        run.step()
    agent = run.agent
    stored = agent.buffer["actions"][:agent.stored]
    assert (stored[:, 1:] == 2).all() and agent.updates > 0  # held joints, and it learned
    probes = [START, (0, 0, 0), (3, -4, 5)]
    before = [agent.head_values(s) for s in probes]
    run.retarget(_arm(locked=[2]))
    after = [agent.head_values(s) for s in probes]
    assert agent.active == [0, 1]
    for b, a in zip(before, after):
        np.testing.assert_array_equal(a, b)  # every head, the trained one included
    run.step()
    assert agent.free_steps[1] == 12 and agent.free_steps[2] == 0


def test_a_frozen_head_does_not_learn():
    run = TrialRun(_arm(locked=[2]), DQNJoints(learning_starts=10, buffer_size=100),
                   trials=3, seed=0, max_steps=12)
    heads = run.agent.online.heads
    frozen, free = heads[2].weight.detach().clone(), heads[0].weight.detach().clone()
    for _ in range(3):
        run.step()
    assert torch.equal(heads[2].weight.detach(), frozen)
    assert not torch.equal(heads[0].weight.detach(), free)  # an active head did learn


def test_greedy_tests_never_change_the_learner():
    run = TrialRun(_arm(), DQNJoints(learning_starts=20, buffer_size=100), trials=4, seed=1,
                   max_steps=12)
    for _ in range(3):
        run.step()
    agent = run.agent
    weights, buffer = _weights(agent), copy.deepcopy(agent.buffer)
    counters = (agent.stored, agent.updates, list(agent.free_steps))
    rng_state = copy.deepcopy(agent.rng.bit_generator.state)
    optimizer = pickle.dumps(agent.optimizer.state_dict())
    result = probe(agent, _arm(), [START] * 3, max_steps=12, rng=np.random.default_rng(0))
    outcome = agent.evaluate(START, np.random.default_rng(0))  # the agent itself, too
    assert result["test"] == "greedy" and "mean_return" in result
    assert outcome.info["return"] >= 0.0
    for w, v in zip(weights, _weights(agent)):
        np.testing.assert_array_equal(w, v)
    for key in buffer:
        np.testing.assert_array_equal(buffer[key], agent.buffer[key])
    assert (agent.stored, agent.updates, list(agent.free_steps)) == counters
    assert agent.rng.bit_generator.state == rng_state
    assert pickle.dumps(agent.optimizer.state_dict()) == optimizer


def _records(seed: int) -> list[dict]:
    run = TrialRun(_arm(), DQNJoints(learning_starts=20, buffer_size=100, reward="shaped"),
                   trials=5, seed=seed, max_steps=12)
    return [{k: v for k, v in run.step().items() if k != "wall_seconds"} for _ in range(5)], run


def test_the_same_seed_gives_the_same_numbers_on_cpu():
    first, a = _records(7)
    second, b = _records(7)
    other, _ = _records(8)
    assert first == second
    for w, v in zip(_weights(a.agent), _weights(b.agent)):
        np.testing.assert_array_equal(w, v)
    assert [r["info"] for r in first] != [r["info"] for r in other]


def test_rewards_are_the_thesis_sparse_and_shaped_ones():
    world = _arm()
    sparse, shaped = _agent(world, reward="sparse"), _agent(world, reward="shaped")
    top = 1.0 - 0.95
    assert sparse._reward(START, False) == 0.0 and sparse._reward(START, True) == top
    tip, goal = world.end_effector(START), world.target_point
    d = np.hypot(tip[0] - goal[0], tip[1] - goal[1])
    assert shaped._reward(START, False) == pytest.approx(top * np.exp(-d / 0.1))


def test_bad_settings_and_worlds_are_refused_by_name():
    with pytest.raises(SpecError, match="DQNJoints.reward"):
        DQNJoints(reward="dense")
    with pytest.raises(SpecError, match="DQNJoints.hidden"):
        DQNJoints(hidden=())
    from hierarl.domains.gripper import GripperBlock
    assert "planar arm" in DQNJoints().supports(GripperBlock())
