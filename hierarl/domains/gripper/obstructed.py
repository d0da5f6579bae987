"""`ObstructedGripper`: the gripper world with a barrier that may appear on the track mid-trial.

Utgoff & Cohen's case against a fixed state vector: "an obstruction appears" is not a change
of any variable a policy was trained on, so a learner over the vector can only notice that its
moves stopped working ("lethargic replanning"), while a planner whose state is a list of
elements sees a new element and reasons about it. This world keeps the gripper's five
variables unchanged (a Q learner cannot see the barrier) and reports what is on the track as
`elements()`.

`Element` is the world side of that idea: a kind and its attributes, nothing a planner needs
to know about worlds. (It belongs in `worlds/base.py`, with a `World.elements()` that returns
`[]`; it lives here until then.)
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from hierarl.errors import WorldError
from hierarl.worlds.base import Element, GoalValues, State
from hierarl.domains.gripper.world import GripperBlock

__all__ = ["ObstructedGripper"]

# effector numbers of GripperBlock
_TOWARD, _AWAY = 0, 1


class ObstructedGripper(GripperBlock):
    """`GripperBlock` with a low barrier across the track between distances `at + 1` and `at`.

    Schedule: the barrier is present from the `appears`-th primitive step of a trial (0: from
    the start; None: never) until the `disappears`-th (None: for good). A trial starts, and the
    step clock restarts, at `reset` or `set_state`.

    Physics while it is present, on top of the gripper's: moving onto or past it (`loc+1` from
    distance `at + 1`, `loc-1` from distance `at`) is a no-op unless `arm_height >= height` (the
    gripper is carried over it). The state vector is the gripper's; `elements()` lists the
    barrier while it is present, `[Element("obstruction", at=at, height=height)]`, else `[]`.

    Oracle: `min_steps` is the optimum if the elements present now stay as they are. With the
    barrier present, a non-gripping agent beyond it (`distance > at`) with the arm below
    `height` must raise the arm to `height` and later lower it to the floor anyway, so the
    gripper's closed form grows by `2 * (height - arm_height)`; otherwise it is unchanged.
    The tests check this against a breadth-first search over `_transition`.
    """

    def __init__(self, block_width: int = 4, *, at: int = 12, height: int = 5,
                 appears: int | None = 0, disappears: int | None = None, **gripper) -> None:
        if not 0 <= at <= 24:
            raise WorldError(f"obstruction at={at!r} must be in 0..24 (it lies between "
                             f"distances at + 1 and at)")
        if not 1 <= height <= 20:
            raise WorldError(f"obstruction height={height!r} must be in 1..20 (the arm's range)")
        if appears is not None and appears < 0:
            raise WorldError(f"appears={appears!r} must be a step number >= 0 or None (never)")
        if disappears is not None and (appears is None or disappears <= appears):
            raise WorldError(f"disappears={disappears!r} must be a step after appears={appears!r}")
        self.at, self.height = int(at), int(height)
        self.appears, self.disappears = appears, disappears
        self.clock = 0
        super().__init__(block_width, **gripper)

    def __repr__(self) -> str:
        gripper = super().__repr__()[len("GripperBlock("):-1]
        return (f"ObstructedGripper({gripper}, at={self.at}, height={self.height}, "
                f"appears={self.appears}, disappears={self.disappears})")

    @property
    def present(self) -> bool:
        """True while the barrier is on the track (at the current step of the trial)."""
        return (self.appears is not None and self.clock >= self.appears
                and (self.disappears is None or self.clock < self.disappears))

    def elements(self) -> list[Element]:
        """The elements on the track now."""
        return [Element("obstruction", at=self.at, height=self.height)] if self.present else []

    def set_state(self, state: Sequence[float]) -> State:
        self.clock = 0
        return super().set_state(state)

    def reset(self, rng: np.random.Generator) -> State:
        self.clock = 0
        return super().reset(rng)

    def step(self, effector: int) -> State:
        state = super().step(effector)
        self.clock += 1
        return state

    def _transition(self, state: State, effector: int) -> State:
        if self.present and self._blocked(state, effector):
            return state
        return super()._transition(state, effector)

    def _blocked(self, state: State, effector: int) -> bool:
        # while gripping the moves are no-ops anyway (the gripper's physics)
        h, d = state[2], state[3]
        crossing = ((effector == _TOWARD and d == self.at + 1)
                    or (effector == _AWAY and d == self.at))
        return crossing and h < self.height

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> int | None:
        steps = super().min_steps(state, goal)
        if goal.get("gripping") != 1 or not set(goal) <= {"gripping", "block_elevation"}:
            return steps  # the BFS fallback already ran over the barrier's transition
        _, g, h, d, _ = state
        if self.present and g < 0 and d > self.at and h < self.height:
            steps += 2 * int(self.height - h)
        return steps
