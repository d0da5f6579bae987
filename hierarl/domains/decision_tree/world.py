"""`DecisionTree`: the small decision task of Peterson, Owens & Carroll (2001), Section 3.

An agent starts at the root of a complete binary tree and goes left or right at every node
until it reaches a leaf, which ends the episode. The task (which leaf pays) is not the world's:
`hierarl.domains.decision_tree.task` rewards one leaf and then moves the reward, the paper's setting
for showing why direct transfer of Q values has to unlearn the old policy first.

State variables: `node`, numbered breadth-first (root 0; the children of n are 2n + 1 and
2n + 2; the leaves are `2**depth - 1 .. 2**(depth + 1) - 2`), and `level` (0 at the root).
Effectors: `left`, `right`; at a leaf both are no-ops. Oracle: from node n at level l, the
leaves below it are `depth - l` steps away, any other node is unreachable (BFS agrees).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from hierarl.errors import WorldError
from hierarl.state import StateSpace, StateVar
from hierarl.worlds.base import Effector, GoalValues, State, World

__all__ = ["DecisionTree"]


class DecisionTree(World):
    """A complete binary decision tree of `depth` levels below the root (see the module)."""

    name = "decision-tree"

    def __init__(self, depth: int = 4) -> None:
        if isinstance(depth, bool) or not isinstance(depth, int) or not 1 <= depth <= 20:
            raise WorldError(f"DecisionTree depth must be an integer in 1..20, got {depth!r}")
        self.depth = depth
        self.n_leaves = 2 ** depth
        self.first_leaf = self.n_leaves - 1
        self.space = StateSpace([
            StateVar("node", 0, 2 ** (depth + 1) - 2, doc="node number, breadth-first"),
            StateVar("level", 0, depth, doc="depth of the node, 0 at the root"),
        ])
        self.effectors = (Effector("left", 0, "go to the left child"),
                          Effector("right", 1, "go to the right child"))
        super().__init__()
        self.state = (0, 0)

    def __repr__(self) -> str:
        return f"DecisionTree(depth={self.depth})"

    def is_leaf(self, state: Sequence[float]) -> bool:
        """True at a leaf: the episode is over."""
        return state[1] == self.depth

    def leaf_node(self, leaf: int) -> int:
        """Node number of leaf `leaf` (0 = leftmost); `WorldError` outside 0..n_leaves - 1."""
        if isinstance(leaf, bool) or not isinstance(leaf, (int, np.integer)) \
                or not 0 <= leaf < self.n_leaves:
            raise WorldError(f"leaf must be an integer in 0..{self.n_leaves - 1}, got {leaf!r}")
        return self.first_leaf + int(leaf)

    def _transition(self, state: State, effector: int) -> State:
        if effector not in (0, 1):
            raise WorldError(f"decision-tree has effectors 0 (left) and 1 (right), got {effector!r}")
        node, level = state
        if level == self.depth:
            return state
        return (2 * node + 1 + effector, level + 1)

    def _sample_start(self, rng: np.random.Generator) -> State:
        return (0, 0)

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> int | None:
        if set(goal) != {"node"}:
            return self.bfs_min_steps(state, goal)
        node = int(state[0])
        target = int(goal["node"])
        steps = 0
        while target > node:
            target = (target - 1) // 2
            steps += 1
        return steps if target == node else None
