"""Transfer between tasks: scratch, direct, memory-guided; the decision-tree analysis; the
navigation tasks' rewards and runner."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import hierarl as hr
from hierarl.activities.control import PersistentExecutor
from hierarl.errors import SpecError
from hierarl.examples import obtain
from hierarl.shaping import MemoryGuided, MemoryGuidedLearner, transfer_executor, transfer_learner
from hierarl.domains.decision_tree import train_tree, tree_episode, tree_transfer
from hierarl.domains.navigation.tasks import (WALL_AVOIDANCE, WALL_FOLLOWING, is_wall_following,
                                              navigation_learner, navigation_spec, run_task)
from hierarl.domains.decision_tree.task import _learner
from hierarl.worlds import DecisionTree, GripperBlock, Navigation


def _x(node: int) -> np.ndarray:
    return np.array([float(node)])


def test_direct_transfer_must_unlearn_the_old_branch_bottom_up_before_it_searches():
    # the paper's Section 3.1: the agent first assumes the reward is where it was; each episode
    # down the old branch pulls one more node of it to 0, from the leaf up, and only when the
    # root's old choice is worth 0 does a search begin
    depth, old_leaf = 4, 5
    world = DecisionTree(depth)
    rng = np.random.default_rng(0)
    old = train_tree(world, old_leaf, rng)
    path = [0]
    while len(path) <= depth:
        path.append(2 * path[-1] + 1 + ((world.leaf_node(old_leaf) + 1) >> (depth - len(path)) & 1))
    assert path[-1] == world.leaf_node(old_leaf)
    choice = [(path[k], path[k + 1] - 2 * path[k] - 1) for k in range(depth)]
    assert [old.values(_x(n))[a] for n, a in choice] == pytest.approx(
        [0.95 ** (depth - 1 - k) for k in range(depth)])      # optimal old values

    learner = transfer_learner(_learner(0.5, 1.0, 0.95), old, "direct")
    first = tree_episode(world, learner, old_leaf + 1, rng, 0)
    assert first == old_leaf                                 # straight to the old reward
    for episode in range(1, depth + 1):
        root_value = learner.values(_x(0))[choice[0][1]]
        assert (root_value > 0) == (episode < depth)         # the root's old choice is the last
        level = depth - episode                               # to be unlearned
        assert learner.values(_x(choice[level][0]))[choice[level][1]] == 0.0
        if episode < depth:
            tree_episode(world, learner, old_leaf + 1, rng, episode)


def test_memory_guidance_finds_the_moved_reward_sooner_than_scratch_or_direct_transfer():
    episodes = {m: [tree_transfer(m, depth=4, old_leaf=5, new_leaf=6, seed=s) for s in range(10)]
                for m in ("scratch", "direct", "memory-guided")}
    mean = {m: np.mean(v) for m, v in episodes.items()}
    assert mean["memory-guided"] < mean["scratch"] / 2
    assert mean["memory-guided"] < mean["direct"] / 2
    assert max(episodes["memory-guided"]) <= 6


def test_memory_guided_learner_selects_by_weighted_sum_learns_q_alone_and_keeps_old_frozen():
    world = DecisionTree(2)
    rng = np.random.default_rng(1)
    old = train_tree(world, 0, rng)
    frozen = copy.deepcopy(old.approximators[0].cells_)
    guide = MemoryGuided(w1=1.0, w2=0.5, decay_steps=4)
    learner = transfer_learner(_learner(0.5, 1.0, 0.95), old, "memory-guided", guide)
    assert isinstance(learner, MemoryGuidedLearner)
    x = _x(0)
    old_q = learner.old.q_values(x)
    assert learner.values(x) == pytest.approx([0.5 + 0.5 * v for v in old_q])   # W2 = 0.5
    learner.decisions = 4
    assert learner.values(x) == [0.5, 0.5]                                      # W2 decayed to 0
    for e in range(20):
        tree_episode(world, learner, 3, rng, e)
    assert learner.q_values(_x(0)) != learner.old.q_values(_x(0))
    assert old.approximators[0].cells_ == frozen           # the old task's learner is untouched
    assert learner.old.approximators[0].cells_ == frozen   # and so is the guide's copy


def test_memory_guided_weights_and_schedule_are_validated():
    assert MemoryGuided().w2_at(0) == 0.1 and MemoryGuided().w2_at(25_000) == pytest.approx(0.05)
    assert MemoryGuided().w2_at(60_000) == 0.0
    for kwargs, field in [({"w1": 0.0}, "w1"), ({"w2": -1.0}, "w2"),
                          ({"decay_steps": 0}, "decay_steps"), ({"w2": float("nan")}, "w2")]:
        with pytest.raises(SpecError, match=field):
            MemoryGuided(**kwargs)


def test_transfer_needs_matching_operators_and_a_known_method():
    world = Navigation("empty")
    a = navigation_learner(world)
    tree = _learner(0.5, 1.0, 0.95)
    with pytest.raises(SpecError, match="operators must match"):
        transfer_learner(a, tree, "direct")
    with pytest.raises(SpecError, match="valid methods"):
        transfer_learner(a, navigation_learner(world), "distillation")


def test_transfer_works_for_every_matching_activity_of_a_hierarchy():
    world = GripperBlock()
    spec = hr.QSpec()
    old = PersistentExecutor(hr.Hierarchy(obtain(world), world), spec, np.random.default_rng(0))
    new = PersistentExecutor(hr.Hierarchy(obtain(world), world), spec, np.random.default_rng(1))
    names = transfer_executor(new, old, "memory-guided")
    assert set(names) == set(new.nodes)
    assert all(isinstance(n.learner, MemoryGuidedLearner) for n in new.nodes.values())
    start = world.reset(np.random.default_rng(2))
    assert new.run_trial(start, 0).steps > 0          # the guided hierarchy runs as any other


def test_navigation_task_rewards():
    world = Navigation("empty", radius=0.25, sonar_range=2.0)
    near_left = world.set_pose(0.6, 5.0, 90.0)      # left sonar: (0.6 - 0.25) / 2 = 0.175
    assert is_wall_following(near_left)
    assert WALL_FOLLOWING.reward(near_left) == 1.0 and WALL_AVOIDANCE.reward(near_left) == 0.0
    middle = world.set_pose(5.0, 5.0, 90.0)
    assert WALL_FOLLOWING.reward(middle) == 0.0
    world.set_pose(5.0, 9.7, 90.0)
    bumped = world.step(0)
    assert bumped[11] == 1
    assert WALL_FOLLOWING.reward(bumped) == -1.0 == WALL_AVOIDANCE.reward(bumped)


def test_wall_avoidance_learning_cuts_collisions_and_runs_are_reproducible():
    def run(seed):
        world = Navigation("loop")
        return run_task(world, WALL_AVOIDANCE, navigation_learner(world), 12_000,
                        np.random.default_rng(seed), block=3000)

    record = run(0)
    assert record.collisions[-1] < record.collisions[0] / 2
    assert record.collisions == run(0).collisions
    assert record.steps_to(0.0) == 3000 and record.steps_to(1.1) is None
    with pytest.raises(SpecError, match="multiple of block"):
        run_task(Navigation(), WALL_AVOIDANCE, navigation_learner(Navigation()), 1500,
                 np.random.default_rng(0), block=1000)


def _guided(selection: str, q: list[float], old_q: list[float], epsilon: float = 0.5):
    """A memory-guided navigation learner whose Q and old Q at one state are set exactly (a
    dense CMAC with step 1 moves its prediction all the way to the target)."""
    world = Navigation("empty")
    spec = navigation_spec(alpha=1.0, exploration=hr.EpsilonGreedy(epsilon))
    new, old = navigation_learner(world, spec), navigation_learner(world, spec)
    x = np.full(8, 0.4)
    for learner, values in ((new, q), (old, old_q)):
        for a, v in enumerate(values):
            learner.approximators[a].learn_one(x, v)
    guided = transfer_learner(new, old, "memory-guided",
                              MemoryGuided(1.0, 0.1, 1000, selection=selection))
    assert guided.q_values(x) == pytest.approx(q) and guided.old.q_values(x) == pytest.approx(old_q)
    return guided, x


def _choices(learner, x, n: int = 400, decisions: int = 0) -> np.ndarray:
    rng = np.random.default_rng(0)
    counts = np.zeros(learner.n_ops)
    for t in range(n):
        learner.decisions = decisions
        counts[learner.select(learner.values(x), rng, t)] += 1
    return counts / n


def test_greedy_memory_guidance_chooses_best_on_w1_q_plus_w2_old_q():
    # Eval = Q + 0.1 oldQ = [0, 0.30, 0.35, 0, 0]: its best is operator 2, not Q's best (1),
    # and it is chosen on every decision despite the spec's epsilon of 0.5
    q, old_q = [0.0, 0.3, 0.25, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]
    greedy, x = _guided("greedy", q, old_q)
    assert list(_choices(greedy, x)) == [0, 0, 1, 0, 0]
    assert list(_choices(greedy, x, decisions=1000)) == [0, 1, 0, 0, 0]   # W2 at 0: Q's best
    # the epsilon-greedy variant, kept by name: the best of Eval 1 - epsilon of the time, each
    # other operator epsilon / 4
    shares = _choices(_guided("epsilon-greedy", q, old_q)[0], x, n=4000)
    assert shares[2] == pytest.approx(0.5, abs=0.04)
    assert shares[[0, 1, 3, 4]] == pytest.approx([0.125] * 4, abs=0.03)


def test_greedy_memory_guidance_breaks_ties_on_eval_uniformly():
    # Eval = [0.2, 0.2, 0.1, 0.1, 0.1] from Q = 0.1 everywhere and oldQ = 1 on operators 0, 1
    tied, x = _guided("greedy", [0.1] * 5, [1.0, 1.0, 0.0, 0.0, 0.0])
    shares = _choices(tied, x, n=2000)
    assert shares[0] + shares[1] == 1.0 and shares[0] == pytest.approx(0.5, abs=0.05)


def test_memory_guided_selection_is_validated_and_selectable_in_the_spec():
    from hierarl.experiments.procedures.continuing_transfer import TransferMethod

    with pytest.raises(SpecError, match="selection"):
        MemoryGuided(selection="best")
    assert MemoryGuided().selection == "epsilon-greedy"      # the default measured so far
    method = TransferMethod(transfer="memory-guided", selection="greedy")
    assert method.guide() == MemoryGuided(1.0, 0.1, 50_000, "greedy")
