"""`GoalRegion`: a goal on a derived quantity, regressed onto the states where it holds.

A rod's goal is "the tip touches the target" and an arm's "the end effector within 5 cm of a
point": conditions on quantities computed from the state (`tip = base + L (cos, sin)`), not on
any state variable. A difference table cannot say which operator reduces such a difference --
an operator's effect on the tip depends on the angle, and on an arm on every joint -- so
means-ends analysis has nothing to pick an operator by. What the planner can do is regress the
goal once, into the states where it holds (the world enumerates them: `World.goal_states`),
and plan toward that set with its complete backbone, A*, under a heuristic computed from its
own table.

**The heuristic.** For one goal state `g` the table bounds the steps from `s`: variable `i`
must move by `g_i - s_i`, and no operator moves it by more than the table's largest step in
that direction (`DifferenceTable.step_sizes`), so at least `ceil(|g_i - s_i| / step_i)` steps
are needed, and at least the largest of these over the variables. The region's bound is the
smallest over its goal states. It is admissible for the table's model (no plan under the table
is shorter) and consistent (one step lowers it by at most 1), so A* returns a shortest plan
under the table: exact where the table is exact, as a model-derived table is on both worlds.
On the arm it equals the oracle (joints move together: the Chebyshev distance); on the rod it
ignores rotations and obstacles, so the search expands more, and stays optimal.

A goal state the table says cannot be reached (a variable it cannot move that way) has an
infinite bound; a region none of whose states can be reached fails before any search, naming
the variable in the way.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from hierarl.errors import PlanningError
from hierarl.state import StateSpace
from hierarl.worlds.base import State

__all__ = ["GoalRegion"]


class GoalRegion:
    """The states where `goal` holds, as rows of `states` over `space`'s variables.

    Parameters
    ----------
    space : StateSpace
        The planner's (its table's) state space.
    goal : mapping
        The goal as the world states it (e.g. `{"target_x": 7.0, "target_y": 3.0}`); kept for
        plans and messages.
    states : array of shape (m, len(space))
        Every state where the goal holds (`World.goal_states(goal)`).
    """

    def __init__(self, space: StateSpace, goal: Mapping[str, float], states: np.ndarray):
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 2 or states.shape[1] != len(space):
            raise PlanningError(f"GoalRegion.states must be rows of {len(space)} values "
                                f"({space.names}), got shape {states.shape}", goal=goal)
        if not np.all(np.isfinite(states)):
            raise PlanningError(f"GoalRegion.states for goal {dict(goal)} hold non-finite "
                                f"values", goal=goal)
        self.space, self.goal, self.states = space, dict(goal), states
        self._members = frozenset(map(tuple, states.tolist()))
        self._memo_steps: tuple = ()
        self._memo: dict[tuple, float] = {}

    def __len__(self) -> int:
        return len(self.states)

    def __repr__(self) -> str:
        return f"GoalRegion(space, goal={self.goal!r}, states=<{len(self)} states>)"

    def holds(self, state: Sequence[float]) -> bool:
        """True when `state` is one of the region's states."""
        return tuple(state) in self._members

    def bounds(self, states: Sequence[Sequence[float]],
               steps: Sequence[tuple[float, float]]) -> np.ndarray:
        """For every state of `states` and every goal state, the fewest steps the table allows
        (see the module docstring), shape (len(states), len(self)); `steps` is `(largest
        increase, largest decrease)` per variable."""
        step = np.asarray(steps, dtype=np.float64)  # (variables, 2)
        gap = self.states[None, :, :] - np.asarray(states, dtype=np.float64)[:, None, :]
        per = np.where(gap > 0, step[:, 0], step[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            need = np.where(gap == 0, 0.0, np.abs(gap) / per)
        return np.ceil(need - 1e-9).max(axis=2)

    def lower_bounds(self, states: Sequence[Sequence[float]],
                     steps: Sequence[tuple[float, float]]) -> list[float]:
        """For each of `states`, the fewest steps to any goal state the table allows (inf:
        none reachable): one vectorised pass for all of them (an A* expansion's successors),
        remembered per state while `steps` stay the same (a planner that plans again and
        again from the same start, as on the rod, pays once)."""
        steps = tuple(tuple(map(float, s)) for s in steps)
        if steps != self._memo_steps:
            self._memo_steps, self._memo = steps, {}
        memo = self._memo
        todo = [tuple(s) for s in states if tuple(s) not in memo]
        if todo:
            found = (self.bounds(todo, steps).min(axis=1) if len(self.states)
                     else np.full(len(todo), np.inf))
            memo.update(zip(todo, found.tolist()))
        return [memo[tuple(s)] for s in states]

    def lower_bound(self, state: Sequence[float], steps: Sequence[tuple[float, float]]) -> float:
        """The fewest steps from `state` to any goal state the table allows (inf: none)."""
        return self.lower_bounds([state], steps)[0]

    def nearest(self, state: Sequence[float], steps: Sequence[tuple[float, float]]) -> State:
        """The goal state with the smallest bound (the first of equals)."""
        return tuple(self.states[int(np.argmin(self.bounds([state], steps)[0]))].tolist())
