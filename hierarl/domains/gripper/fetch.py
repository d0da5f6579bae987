"""`FetchGripper`: the gripper world in which a gripped block can be carried back to the start.

The second half of Utgoff & Cohen's goal-change claim ("bring the block back to the start")
needs a world where that goal can be stated. `GripperBlock` knows only the distance to the
block, which is 0 as soon as the block is gripped, wherever the two are, and moving while
gripping is a no-op there. This variant adds where the block is and lets the gripper carry it.
Everything else is the gripper's own transition (inherited, not restated), so the paper's
Obtain task has the same dynamics, start states and oracle as in `GripperBlock` (a learner's
state vector has the one variable more).

The new variable is the block's place, not the agent's, for the reason Obtain's goal is stated
on the block's elevation and not on the arm's: walking home without the block is no progress
toward "the block back at the start". A goal on the agent's position would also hold at every
start state, so reaching the block would first have to undo it: a means-ends planner's clobber
check then protects it and plans a detour, and a Q root rewarded for reducing its distance to
the goal is paid for not setting out.
"""

from __future__ import annotations

from typing import Iterator, Sequence

import numpy as np

from hierarl.state import StateSpace, StateVar
from hierarl.worlds.base import GoalValues, State
from hierarl.domains.gripper.world import GripperBlock

__all__ = ["FetchGripper"]

# effector numbers of GripperBlock
_TOWARD, _AWAY = 0, 1


class FetchGripper(GripperBlock):
    """`GripperBlock` plus the block's place on the line, which a gripped block moves with.

    State variables: the gripper's five, then `block_position` 0..25, where the block lies
    along the line, counted from the agent's start point toward the block (at the start it
    equals `distance`). The agent itself is at `block_position - distance`, which may be
    behind its start point: the agent moves as in the gripper.

    Physics: the gripper's, applied in its order, and one rule more. While gripping, `loc+1`
    / `loc-1` (no-ops in the gripper) carry the block one unit away from / toward the start:
    `block_position` +/- 1, a no-op past its bounds, `distance` stays 0. So the block moves
    only while gripped, and not gripping every move changes the distance to it alone.

    Start states: the gripper's with `block_position = distance`, drawn with the same draws
    from the same generator, so one seed gives the same starts in both worlds.

    Goals: `default_goal` is "the block back at the start", `{gripping: 1, block_position: 0}`.

    Oracle: for a goal `{gripping: 1}` with any of `block_position: P`, `block_elevation: E`,
    the fewest steps are the gripper's (move, open or close, lower, then lift to E) plus the
    carry `|block_position - P|`; from a start state, fetching the block takes
    `2 * distance + |aperture - width| + arm_height`. Each term counts steps no other step can
    save (the block moves only while gripped, one unit a step, and only `loc+-1` move it), and
    the route taking them in turn exists. Obtain's oracle is the gripper's closed form
    unchanged. The tests check this against a breadth-first search over `_transition` for
    every start state; other goals fall back to BFS.
    """

    name = "fetch"

    def __init__(self, block_width: int = 4, **gripper) -> None:
        super().__init__(block_width, **gripper)
        self.space = StateSpace(list(self.space.variables) + [
            StateVar("block_position", 0, 25,
                     doc="where the block lies along the line, from the agent's start point"),
        ])
        self.state = tuple(self.space.low)

    def __repr__(self) -> str:
        return "FetchGripper(" + super().__repr__()[len("GripperBlock("):]

    @property
    def default_goal(self) -> GoalValues:
        """Bring the block back to where the agent started: grip it and carry it there."""
        return {"gripping": 1, "block_position": 0}

    def _transition(self, state: State, effector: int) -> State:
        b = state[5]
        if state[1] > 0 and effector in (_TOWARD, _AWAY):
            b = min(max(b + (1 if effector == _TOWARD else -1), 0), 25)
        return super()._transition(state[:5], effector) + (b,)

    def _sample_start(self, rng: np.random.Generator) -> State:
        start = super()._sample_start(rng)
        return start + (start[3],)

    def start_states(self) -> Iterator[State]:
        """Every state the start distribution can produce."""
        return (s + (s[3],) for s in super().start_states())

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> int | None:
        if goal.get("gripping") != 1 or not set(goal) <= {"gripping", "block_elevation",
                                                          "block_position"}:
            return self.bfs_min_steps(state, goal)
        carry = abs(state[5] - goal.get("block_position", state[5]))
        lift = {k: v for k, v in goal.items() if k != "block_position"}
        return super().min_steps(state[:5], lift) + int(carry)
