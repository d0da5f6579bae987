"""The decision-tree analysis of Peterson, Owens & Carroll (2001), Section 3, measured.

One leaf of a `DecisionTree` pays 1, every other leaf 0. The agent learns it (tabular Q, the
paper's alpha 1 and gamma 0.95, "best-first": greedy, ties broken at random) with every Q
value driven to its optimum; then the reward moves one leaf to the right and the agent
learns again, from scratch (every Q at 0.5, the paper's Figure 5), by direct transfer (the old
values as the initial ones, Figure 4) or by memory-guided exploration (Q from 0.5, choices by
`Q + 0.1 oldQ`).

Why direct transfer is slow: the old values say "go down the old branch" with 0.95**k at every
node on it and 0 everywhere else. Each episode down the old branch finds 0 at the old leaf and
pulls one more node of the branch to 0, from the bottom up; only when the root's old choice has
fallen to 0 does the agent begin what is then a blind search among branches that all look
worth 0. Learning from scratch starts that search at once, its 0.5s pulling it toward the
untried; memory guidance starts it next to the old leaf, where the new one is.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from hierarl.activities.exploration import EpsilonGreedy
from hierarl.activities.learner import ActivityLearner, QSpec
from hierarl.approximators import Table
from hierarl.shaping.transfer import MemoryGuided, Transfer, transfer_learner
from hierarl.domains.decision_tree.world import DecisionTree

__all__ = ["tree_episode", "train_tree", "tree_transfer"]


def _learner(initial: float, alpha: float, gamma: float) -> ActivityLearner:
    spec = QSpec(approximator=partial(Table, initial=initial), alpha=alpha, gamma=gamma,
                 exploration=EpsilonGreedy(0.0), operators="all")
    return ActivityLearner("choose", ["left", "right"], 1, spec)


def tree_episode(world: DecisionTree, learner: ActivityLearner, rewarded_leaf: int,
                 rng: np.random.Generator, episode: int, random_actions: bool = False) -> int:
    """One episode from the root, learning at every step; returns the leaf reached.

    Actions come from the learner's `values` and exploration, or uniformly at random with
    `random_actions` (off-policy Q-learning still learns the greedy values).
    """
    target = world.leaf_node(rewarded_leaf)
    state = world.reset(rng)
    while not world.is_leaf(state):
        x = np.array([state[0]], dtype=np.float64)
        q = learner.values(x)
        a = int(rng.integers(2)) if random_actions else learner.select(q, rng, episode)
        state = world.step(a)
        done = world.is_leaf(state)
        reward = 1.0 if done and state[0] == target else 0.0
        x_next = None if done else np.array([state[0]], dtype=np.float64)
        learner.update(x, a, q[a], reward, x_next, 1, done, episode)
    return int(state[0]) - world.first_leaf


def train_tree(world: DecisionTree, rewarded_leaf: int, rng: np.random.Generator, *,
               episodes: int | None = None, initial: float = 0.5, alpha: float = 1.0,
               gamma: float = 0.95) -> ActivityLearner:
    """The first task learned to the end: random episodes (20 per leaf by default) until every
    Q value is at its optimum, as in the paper's analysis."""
    learner = _learner(initial, alpha, gamma)
    for e in range(episodes or 20 * world.n_leaves):
        tree_episode(world, learner, rewarded_leaf, rng, e, random_actions=True)
    return learner


def tree_transfer(method: Transfer, *, depth: int = 4, old_leaf: int = 5, new_leaf: int = 6,
                  seed: int = 0, initial: float = 0.5, alpha: float = 1.0, gamma: float = 0.95,
                  guide: MemoryGuided = MemoryGuided(w1=1.0, w2=0.1, decay_steps=10_000),
                  settle: int = 3, max_episodes: int = 10_000) -> int:
    """Episodes the second task takes by `method`: the number of episodes until the first of
    `settle` consecutive episodes that end at the new rewarded leaf (so 1 means "found and
    kept at once"). All randomness from one `numpy` Generator seeded with `seed`."""
    world = DecisionTree(depth)
    rng = np.random.default_rng(seed)
    old = train_tree(world, old_leaf, rng, initial=initial, alpha=alpha, gamma=gamma)
    learner = transfer_learner(_learner(initial, alpha, gamma), old, method, guide)
    streak = 0
    for e in range(max_episodes):
        streak = streak + 1 if tree_episode(world, learner, new_leaf, rng, e) == new_leaf else 0
        if streak == settle:
            return e + 2 - settle
    return max_episodes
