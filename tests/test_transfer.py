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
                                              navigation_learner, run_task)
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
