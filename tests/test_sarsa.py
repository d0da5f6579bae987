"""`SarsaLambda`: its backups against a textbook Sarsa(lambda), learning, initializer, errors."""

from __future__ import annotations

import numpy as np
import pytest

from hierarl.activities import EpsilonGreedy, SarsaLambda
from hierarl.errors import SpecError
from hierarl.experiments.trials import TrialRun
from hierarl.domains.rod import RodPositioning, generate_rod_task


def textbook_sarsa_lambda(world, spec, rng, episodes, max_steps):
    """Sutton & Barto (1998) Figure 7.13 with replacing traces, a dict per pair, untruncated."""
    n_actions = len(world.effectors)
    q: dict = {}

    def row(s):
        return q.setdefault(s, [spec.initial_value] * n_actions)

    goal, steps_per_episode = world.default_goal, []
    for episode in range(episodes):
        e: dict = {}
        s = world.set_state(world.start)
        a = spec.exploration.select(list(row(s)), rng, episode)
        steps = 0
        while steps < max_steps:
            s2 = world.step(a)
            steps += 1
            done = world.goal_holds(s2, goal)
            row(s2)
            if done:
                delta = spec.goal_reward - row(s)[a]
            else:
                a2 = spec.exploration.select(list(row(s2)), rng, episode)
                delta = -1.0 + spec.gamma * row(s2)[a2] - row(s)[a]
            e[(s, a)] = 1.0
            for (si, ai), ei in e.items():
                q[si][ai] += spec.alpha * delta * ei
                e[(si, ai)] = ei * spec.gamma * spec.lam
            if done:
                break
            s, a = s2, a2
        for r in q.values():  # the learner's table is float32 between episodes
            r[:] = np.float32(r).tolist()
        steps_per_episode.append(steps)
    return q, steps_per_episode


def test_backups_match_the_textbook_algorithm():
    world = generate_rod_task(np.random.default_rng(2), 6, "homing", n_obstacles=1)
    spec = SarsaLambda(goal_reward=1000.0, trace_cutoff=1e-30)
    agent = spec(world, np.random.default_rng(7), 5000)
    ours = [agent.run_trial(world.start, ep).steps for ep in range(8)]
    ref_world = generate_rod_task(np.random.default_rng(2), 6, "homing", n_obstacles=1)
    q, theirs = textbook_sarsa_lambda(ref_world, spec, np.random.default_rng(7), 8, 5000)
    assert ours == theirs
    states, values = agent.visited()
    assert set(states) == set(q)
    for s, v in zip(states, values):
        assert v == pytest.approx(max(q[s]), rel=1e-5, abs=1e-4)


def test_learns_a_near_shortest_path():
    """Over eight seeds, not one: at a single seed the last 20 episodes average anywhere from
    1.4 to 3.8 times the shortest path (measured over 24 seeds, 6 of them above 3), and the
    first episode's length varies twenty-fold, so one seed's run says little. The mean over
    seeds 0-7 is 2.5 times the shortest path (the spread of such a mean puts 3 over two of
    its standard deviations away), and the median first episode is about 30 times the late
    mean. Tabular, so no BLAS in its arithmetic; the eight runs take half a second."""
    world = generate_rod_task(np.random.default_rng(1), 10, "homing")
    late, first = [], []
    for seed in range(8):
        run = TrialRun(world, SarsaLambda(goal_reward=1000.0), trials=100, seed=seed,
                       max_steps=100_000)
        while not run.done:
            run.step()
        records = run.result().records
        assert all(r["success"] for r in records), seed
        assert len({r["min_steps"] for r in records}) == 1   # one start, one shortest path
        late.append(np.mean([r["steps"] for r in records[-20:]]))
        first.append(records[0]["steps"])
    shortest = records[0]["min_steps"]
    # from zeros, once the goal's +1000 has spread, untried pairs (still 0) look poor and
    # epsilon 0.01 rarely tries them: the path improves locally, not to the shortest one
    assert np.mean(late) <= 3 * shortest
    assert np.median(first) > 5 * np.mean(late)   # the first episode explores


def test_same_seed_same_episodes():
    world = generate_rod_task(np.random.default_rng(1), 10, "triangle")

    def steps(seed):
        agent = SarsaLambda(goal_reward=1000.0)(world, np.random.default_rng(seed), 10**5)
        return [agent.run_trial(world.start, ep).steps for ep in range(5)]

    assert steps(3) == steps(3)
    assert steps(3) != steps(4)


def test_initializer_sets_each_new_state_once():
    world = RodPositioning(8, start=(1, 1, 0), target=(6, 6))
    calls: list = []

    def init(w, state):
        calls.append(state)
        return [float(state[0])] * 4

    agent = SarsaLambda(goal_reward=1000.0, initializer=init)(world, np.random.default_rng(0),
                                                              10**5)
    agent.run_trial(world.start, 0)
    assert len(calls) == len(set(calls)) == agent.seen.count(1)
    unseen = next(s for s in world._states
                  if world.pose_free(s) and agent.seen[agent._row(s)] == 0)
    assert agent.values(unseen).tolist() == [0.0] * 4          # never met: initial_value


def test_initializer_output_is_checked():
    world = RodPositioning(8, start=(1, 1, 0), target=(6, 6))
    agent = SarsaLambda(initializer=lambda w, s: [float("nan")] * 4)(
        world, np.random.default_rng(0), 100)
    with pytest.raises(SpecError, match="initializer"):
        agent.run_trial(world.start, 0)


def test_name_and_validation():
    assert SarsaLambda().name == "sarsa"
    assert SarsaLambda(lam=0.5).name == "sarsa(lam=0.5)"
    assert SarsaLambda().exploration == EpsilonGreedy(0.01)
    assert SarsaLambda().trace_length == 60       # 0.891^60 < 1e-3 <= 0.891^59
    for bad, field in (({"lam": 1.5}, "lam"), ({"trace_cutoff": 0.0}, "trace_cutoff"),
                       ({"goal_reward": float("inf")}, "goal_reward"), ({"alpha": 0}, "alpha"),
                       ({"initializer": 3}, "initializer")):
        with pytest.raises(SpecError, match=field):
            SarsaLambda(**bad)
    with pytest.raises(SpecError, match="gamma \\* lam"):
        SarsaLambda(gamma=1.0, lam=1.0).trace_length
