"""DQNJoints, the curriculum thesis's DQN with one 3-way head per joint: the per-joint argmax
and epsilon, head growth, greedy tests that change nothing, determinism under a seed; and its
numpy network (`hierarl.baselines._dqn_net`): the backward pass against finite differences
and, where torch is installed, the update against torch autograd and `torch.optim.Adam` (the
learner the thesis's measurement was first written with)."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from hierarl.baselines._dqn_net import ADAM_BETAS, ADAM_EPS, JointHeadsNet
from hierarl.baselines.dqn_joints import DQNJoints
from hierarl.domains.arm.world import PlanarArm
from hierarl.errors import SpecError
from hierarl.experiments.evaluation import probe
from hierarl.experiments.trials import TrialRun

START = (-8, 0, 0)


def _arm(**kw) -> PlanarArm:
    return PlanarArm(limit=8, target=(3, -4, 5), start=START, **kw)


def _agent(world=None, **kw):
    spec = DQNJoints(learning_starts=20, buffer_size=100, exploration_steps=50, **kw)
    return spec(world or _arm(), np.random.default_rng(0), 12)


def _fix_heads(agent, values: np.ndarray) -> None:
    """Make every head output the constant `values[j]` whatever the input."""
    for j in range(agent.n_joints):
        weight, bias = agent.net.head(j)
        weight[...] = 0.0
        bias[...] = values[j]


def _weights(agent) -> list[np.ndarray]:
    return [agent.net.online.copy(), agent.net.target.copy()]


def _optimizer(agent) -> tuple:
    """Adam's state: its moments and step count."""
    return agent.net.m.copy(), agent.net.v.copy(), agent.net.steps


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
    net = run.agent.net
    frozen, free = net.head(2)[0].copy(), net.head(0)[0].copy()
    for _ in range(3):
        run.step()
    np.testing.assert_array_equal(net.head(2)[0], frozen)
    assert not np.array_equal(net.head(0)[0], free)  # an active head did learn


def test_greedy_tests_never_change_the_learner():
    run = TrialRun(_arm(), DQNJoints(learning_starts=20, buffer_size=100), trials=4, seed=1,
                   max_steps=12)
    for _ in range(3):
        run.step()
    agent = run.agent
    weights, buffer = _weights(agent), copy.deepcopy(agent.buffer)
    counters = (agent.stored, agent.updates, list(agent.free_steps))
    rng_state = copy.deepcopy(agent.rng.bit_generator.state)
    optimizer = pickle.dumps(_optimizer(agent))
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
    assert pickle.dumps(_optimizer(agent)) == optimizer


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


# -- the numpy network ----------------------------------------------------------------------

def _net_and_batch(seed: int, hidden=(8, 7, 6), joints=3, n=6, inputs=5):
    """A network whose target differs from its online copy, and a random batch."""
    rng = np.random.default_rng(seed)
    net = JointHeadsNet(rng, inputs, hidden, joints, 1e-3)
    net.target += rng.normal(0.0, 0.05, net.target.shape)
    batch = (rng.normal(size=(n, inputs)), rng.integers(3, size=(n, joints)),
             rng.uniform(0.0, 0.05, n), rng.normal(size=(n, inputs)),
             rng.integers(2, size=n).astype(float))
    return net, batch


def test_the_initial_weights_are_torchs_default_linear_init_from_the_runs_generator():
    net = JointHeadsNet(np.random.default_rng(0), 5, (50, 50, 50), 3, 1e-4)
    for (w, b), (fan_in, _) in zip(net.layers(net.online), net.shapes):
        bound = 1.0 / np.sqrt(fan_in)
        for p in (w, b):  # uniform in +-1/sqrt(fan_in): inside, and filling the range
            assert np.abs(p).max() <= bound and np.abs(p).max() > 0.8 * bound
    np.testing.assert_array_equal(net.online, net.target)
    again = JointHeadsNet(np.random.default_rng(0), 5, (50, 50, 50), 3, 1e-4)
    other = JointHeadsNet(np.random.default_rng(1), 5, (50, 50, 50), 3, 1e-4)
    np.testing.assert_array_equal(net.online, again.online)
    assert not np.array_equal(net.online, other.online)


def test_the_backward_pass_is_the_losss_gradient_by_finite_differences():
    net, batch = _net_and_batch(0)
    active = [0, 2]
    loss = net.gradient(*batch, 0.95, active)
    grad = net.grad.copy()
    numeric, h = np.empty_like(grad), 1e-6
    for i in range(len(net.online)):  # central differences in every online parameter
        keep = net.online[i]
        net.online[i] = keep + h
        up = net.gradient(*batch, 0.95, active)
        net.online[i] = keep - h
        down = net.gradient(*batch, 0.95, active)
        net.online[i] = keep
        numeric[i] = (up - down) / (2 * h)
    assert loss > 0 and np.abs(grad).max() > 1e-3
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-9)
    weight, bias = net.head(1, grad)  # the inactive joint's head: exactly no gradient
    assert not weight.any() and not bias.any()


def _torch_reference(torch, net: JointHeadsNet, dtype):
    """The torch learner `_dqn_net` replaced (a shared ReLU MLP, one `nn.Linear` head per
    joint, `torch.optim.Adam`), holding `net`'s weights, and its TD step and soft update."""
    from torch import nn

    def linear(w, b):
        layer = nn.Linear(*w.shape).to(dtype)
        with torch.no_grad():
            layer.weight.copy_(torch.as_tensor(w.T))
            layer.bias.copy_(torch.as_tensor(b))
        return layer

    def build(params):
        layers = net.layers(params)
        trunk = nn.Sequential(*[m for w, b in layers[:-1] for m in (linear(w, b), nn.ReLU())])
        heads = nn.ModuleList(linear(*net.head(j, params)) for j in range(net.joints))
        return trunk, heads

    (trunk, heads), (t_trunk, t_heads) = build(net.online), build(net.target)
    online = nn.ModuleList([trunk, heads])
    target = nn.ModuleList([t_trunk, t_heads])
    optimizer = torch.optim.Adam(online.parameters(), lr=net.learning_rate)
    assert optimizer.defaults["betas"] == ADAM_BETAS and optimizer.defaults["eps"] == ADAM_EPS

    def q(modules, x):
        z = modules[0](x)
        return torch.stack([head(z) for head in modules[1]], dim=1)

    def td_step(obs, actions, rewards, next_obs, bootstrap, gamma, active):
        obs_t, next_t = torch.as_tensor(obs, dtype=dtype), torch.as_tensor(next_obs, dtype=dtype)
        cols = torch.as_tensor(list(active), dtype=torch.long)
        taken = torch.as_tensor(actions)[:, cols]
        qs = q(online, obs_t)[:, cols, :].gather(2, taken.unsqueeze(2)).squeeze(2)
        with torch.no_grad():
            best = q(target, next_t)[:, cols, :].max(dim=2).values
            goal = (torch.as_tensor(rewards, dtype=dtype).unsqueeze(1)
                    + gamma * torch.as_tensor(bootstrap, dtype=dtype).unsqueeze(1) * best)
        loss = ((goal - qs) ** 2).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        return float(loss.detach())

    def soft_update(tau):
        with torch.no_grad():
            for p, t in zip(online.parameters(), target.parameters()):
                t.lerp_(p, tau)

    def flat(modules, of=lambda p: p):  # back to `net`'s flat layout
        out = np.empty_like(net.online)
        pairs = [*zip(net.layers(out)[:-1], modules[0][::2]),
                 *((net.head(j, out), head) for j, head in enumerate(modules[1]))]
        for (w, b), layer in pairs:
            w[...], b[...] = of(layer.weight).detach().numpy().T, of(layer.bias).detach().numpy()
        return out

    return td_step, soft_update, lambda: (flat(online), flat(target),
                                          flat(online, lambda p: p.grad))


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_td_steps_equal_torch_autograd_and_adam_on_the_same_weights_and_batches(dtype):
    """In float64 torch computes what `JointHeadsNet` does to ~1e-13 (the last bits of the
    products' summation order). In float32 (the torch learner's own precision) the loss and
    the gradient agree to float32's rounding, but Adam divides each gradient by its own RMS,
    so a weight whose gradient is mostly cancellation gets a step of float32 noise under torch:
    all but a few weights then agree to 1e-6 relative, and every one to 2 % of one step."""
    torch = pytest.importorskip("torch")
    net, _ = _net_and_batch(1, hidden=(50, 50, 50), n=32)
    lr = net.learning_rate
    if dtype == "float32":  # the same weights: the ones float32 can hold
        net.online[...] = net.online.astype(np.float32)
        net.target[...] = net.target.astype(np.float32)
    td_step, soft_update, weights = _torch_reference(torch, net, getattr(torch, dtype))
    rng = np.random.default_rng(2)
    for active in ([0, 2], [0, 2], [0, 1, 2]):  # Adam's moments and bias correction, too
        batch = (rng.normal(size=(32, 5)), rng.integers(3, size=(32, 3)),
                 rng.uniform(0.0, 0.05, 32), rng.normal(size=(32, 5)),
                 rng.integers(2, size=32).astype(float))
        batch = tuple(b.astype(np.float32).astype(float) if b.dtype == float else b
                      for b in batch)  # the same batch in both precisions
        loss = net.td_step(*batch, 0.95, active)
        net.soft_update(0.01)
        expected = td_step(*batch, 0.95, active)
        soft_update(0.01)
        online, target, grad = weights()
        if dtype == "float64":
            assert loss == pytest.approx(expected, rel=1e-12)
            np.testing.assert_allclose(net.grad, grad, rtol=1e-10, atol=1e-13 * abs(grad).max())
            for mine, theirs in ((net.online, online), (net.target, target)):
                np.testing.assert_allclose(mine, theirs, rtol=1e-10, atol=1e-10 * lr)
        else:
            assert loss == pytest.approx(expected, rel=1e-6)
            np.testing.assert_allclose(net.grad, grad, rtol=0, atol=1e-6 * abs(grad).max())
            for mine, theirs in ((net.online, online), (net.target, target)):
                close = np.isclose(mine, theirs, rtol=1e-6, atol=1e-6 * lr)
                assert close.mean() > 0.999
                np.testing.assert_allclose(mine, theirs, rtol=0, atol=0.02 * lr)
    assert net.steps == 3


def test_a_pickled_network_continues_as_the_original():
    net, batch = _net_and_batch(3)
    net.td_step(*batch, 0.95, [0, 1])
    copy_ = pickle.loads(pickle.dumps(net))
    for n in (net, copy_):
        n.td_step(*batch, 0.95, [0, 1, 2])
        n.soft_update(0.5)
    for name in ("online", "target", "m", "v"):
        np.testing.assert_array_equal(getattr(net, name), getattr(copy_, name))
    np.testing.assert_array_equal(net.q_values(batch[0][0]), copy_.q_values(batch[0][0]))
