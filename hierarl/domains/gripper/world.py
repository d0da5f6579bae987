"""`GripperBlock`: the simulated world of Utgoff & Cohen (1998), Table 1."""

from __future__ import annotations

from typing import TYPE_CHECKING, Iterator, Sequence

import numpy as np

from hierarl.errors import WorldError
from hierarl.state import StateSpace, StateVar
from hierarl.worlds.base import Effector, GoalValues, State, World

if TYPE_CHECKING:
    from hierarl.worlds.kernel import WorldKernel

__all__ = ["GripperBlock"]

# effector numbers, in the order of GripperBlock.effectors
_TOWARD, _AWAY, _OPEN, _CLOSE, _UP, _DOWN = range(6)


class GripperBlock(World):
    """An agent on a line moves to a block, grips it and raises it.

    State variables (Table 1 of the paper): `aperture` 0..10, `gripping` -1 (no) / +1 (yes),
    `arm_height` 0..20, `distance` to the block 0..25, `block_elevation` 0..20.

    Effectors: `loc+1` moves one unit toward the block (distance - 1), `loc-1` one unit away,
    `aperture+1` / `aperture-1` open / close the gripper by one unit, `arm+1` / `arm-1` raise /
    lower the arm (and the gripper on it) by one unit.

    Physics, applied in this order at every step:

    * A move past a variable's bound is a no-op.
    * While gripping, the block moves with the arm (`block_elevation = arm_height`); moving
      along the line and closing are no-ops; opening releases the block, which drops to the
      floor (`gripping = -1`, `block_elevation = 0`).
    * Grip is automatic: not gripping, `distance == 0`, `arm_height == 0` and
      `aperture == block_width` makes `gripping = +1`.
    * With `solid=True` the block is a solid body: while it is between the jaws (distance 0,
      arm 0) the gripper cannot close below its width; with the aperture below the width the
      agent cannot move onto it (distance 1 -> 0) and the arm cannot descend onto it (arm 1 -> 0
      at distance 0). Without it (the paper's world, which is silent on this) the jaws pass
      through the block.

    Start states: distance uniform in `start_distance` (default 1..25, "at least one unit from
    the block"), aperture in `start_aperture` (default block_width..10, "at least as wide as the
    block"), arm in `start_arm` (default 0..20), not gripping, block on the floor.

    Oracle: for a goal `{gripping: 1, block_elevation: E}` the fewest steps from a non-gripping
    state are `distance + |aperture - width| + arm_height + E` (move, open or close, lower, in any
    order, then lift), and `|arm_height - E|` while gripping. The tests check this against a
    breadth-first search over `_transition` for every start state. Other goals fall back to BFS.
    """

    name = "gripper"

    def __init__(self, block_width: int = 4, *, solid: bool = False,
                 start_distance: tuple[int, int] = (1, 25),
                 start_aperture: tuple[int, int] | None = None,
                 start_arm: tuple[int, int] = (0, 20)):
        if not 0 <= block_width <= 10:
            raise WorldError(f"block_width must be in 0..10 (the aperture's range), got {block_width}")
        self.block_width = int(block_width)
        self.solid = bool(solid)
        self.start_distance = self._check_range("start_distance", start_distance, 0, 25)
        self.start_aperture = self._check_range(
            "start_aperture", start_aperture or (block_width, 10), 0, 10)
        self.start_arm = self._check_range("start_arm", start_arm, 0, 20)
        self.space = StateSpace([
            StateVar("aperture", 0, 10, doc="gripper opening, units of width"),
            StateVar("gripping", -1, 1, doc="+1 while the block is gripped, -1 otherwise"),
            StateVar("arm_height", 0, 20, doc="elevation of the arm and gripper"),
            StateVar("distance", 0, 25, doc="distance along the line to the block"),
            StateVar("block_elevation", 0, 20, doc="height of the block above the floor"),
        ])
        self.effectors = tuple(Effector(n, i, d) for i, (n, d) in enumerate([
            ("loc+1", "move one unit toward the block"),
            ("loc-1", "move one unit away from the block"),
            ("aperture+1", "open the gripper one unit (releases a gripped block)"),
            ("aperture-1", "close the gripper one unit"),
            ("arm+1", "raise the arm one unit"),
            ("arm-1", "lower the arm one unit"),
        ]))
        super().__init__()

    @staticmethod
    def _check_range(field: str, rng: Sequence[int], low: int, high: int) -> tuple[int, int]:
        lo, hi = int(rng[0]), int(rng[1])
        if not low <= lo <= hi <= high:
            raise WorldError(f"{field} must be (lo, hi) with {low} <= lo <= hi <= {high}, got {tuple(rng)}")
        return lo, hi

    def __repr__(self) -> str:
        return (f"GripperBlock(block_width={self.block_width}, solid={self.solid}, "
                f"start_distance={self.start_distance}, start_aperture={self.start_aperture}, "
                f"start_arm={self.start_arm})")

    @property
    def default_goal(self) -> GoalValues:
        """The paper's task: grip the block and hold it as high as the arm goes."""
        return {"gripping": 1, "block_elevation": 20}

    def _transition(self, state: State, effector: int) -> State:
        a, g, h, d, z = state
        w = self.block_width
        if effector == _TOWARD:
            if g < 0 and d > 0 and not (self.solid and d == 1 and a < w):
                d -= 1
        elif effector == _AWAY:
            if g < 0 and d < 25:
                d += 1
        elif effector == _OPEN:
            if a < 10:
                a += 1
                g, z = -1, 0
        elif effector == _CLOSE:
            if g < 0 and a > 0 and not (self.solid and d == 0 and h == 0 and a <= w):
                a -= 1
        elif effector == _UP:
            if h < 20:
                h += 1
        elif effector == _DOWN:
            if h > 0 and not (self.solid and g < 0 and d == 0 and h == 1 and a < w):
                h -= 1
        else:
            raise WorldError(f"gripper has effectors 0..5 ({[e.name for e in self.effectors]}), "
                             f"got {effector!r}")
        if g > 0:
            z = h
        elif d == 0 and h == 0 and a == w:
            g = 1
        return (a, g, h, d, z)

    def kernel(self) -> "WorldKernel | None":
        """The transition compiled (`hierarl.domains.gripper.kernel`), with the block width
        and solidity as its parameters; None without numba, and for a subclass that changes
        `step` or `_transition` (the obstructed and fetch variants)."""
        cls = type(self)
        if cls.step is not World.step or cls._transition is not GripperBlock._transition:
            return None
        from hierarl._numba import numba_missing

        if numba_missing():
            return None
        from hierarl.domains.gripper.kernel import gripper_step
        from hierarl.worlds.kernel import WorldKernel

        return WorldKernel(gripper_step, np.array([self.block_width, float(self.solid)]))

    def _sample_start(self, rng: np.random.Generator) -> State:
        d = int(rng.integers(self.start_distance[0], self.start_distance[1] + 1))
        a = int(rng.integers(self.start_aperture[0], self.start_aperture[1] + 1))
        h = int(rng.integers(self.start_arm[0], self.start_arm[1] + 1))
        return (a, -1, h, d, 0)

    def start_states(self) -> Iterator[State]:
        """Every state the start distribution can produce."""
        for d in range(self.start_distance[0], self.start_distance[1] + 1):
            for a in range(self.start_aperture[0], self.start_aperture[1] + 1):
                for h in range(self.start_arm[0], self.start_arm[1] + 1):
                    yield (a, -1, h, d, 0)

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> int | None:
        if goal.get("gripping") != 1 or not set(goal) <= {"gripping", "block_elevation"}:
            return self.bfs_min_steps(state, goal)
        a, g, h, d, _ = state
        lift = goal.get("block_elevation")
        if g > 0:
            return int(abs(h - lift)) if lift is not None else 0
        # in the grip configuration but not gripping (only `set_state` makes such a state) the
        # automatic grip needs one step, any one that keeps the configuration
        settle = int(d == 0 and h == 0 and a == self.block_width)
        return int(d + abs(a - self.block_width) + h + (lift or 0)) + settle
