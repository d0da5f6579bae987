"""`AppearingObstacles`: a `Navigation` arena where obstacles appear during every trial.

The obstacle-added adaptation experiment needs an obstacle that is not there when a trial
starts (so a planner has planned without it) and is there a few steps later (so it must notice
and replan). Here `obstacles` join the arena at step `appears` of each trial (0: from the start)
and leave again at the next `reset`; `elements()` lists them from the step they appear, which
is what an element-aware planner watches.

Start poses are drawn clear of the pending obstacles too, so a robot never starts where one
will appear. `min_steps` (the approximate lattice oracle, `PoseLattice`) is computed with the
pending obstacles already present: the best a robot that knew of them from the start could do,
a bound the step-`appears` planner cannot always meet -- the steps it loses are the cost of not
knowing in advance.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from hierarl.errors import WorldError
from hierarl.worlds.base import Element, GoalValues, State
from hierarl.domains.navigation.world import Navigation

__all__ = ["AppearingObstacles"]


class AppearingObstacles(Navigation):
    """`Navigation` (same keyword arguments) plus `obstacles` that appear at step `appears` of
    each trial (see the module docstring)."""

    name = "navigation"

    def __init__(self, arena: str = "empty", *, obstacles: Sequence[Element] = (),
                 appears: int = 0, **kwargs) -> None:
        if isinstance(appears, bool) or not isinstance(appears, int) or appears < 0:
            raise WorldError(f"AppearingObstacles appears must be an integer >= 0 (a step of "
                             f"the trial), got {appears!r}")
        self.pending = tuple(obstacles)
        self.appears = appears
        self._steps = 0
        # the first start draw (in Navigation's constructor) puts the pending obstacles in,
        # which checks their fields, and leaves them in only if they appear at step 0
        super().__init__(arena, **kwargs)

    def __repr__(self) -> str:
        return (f"AppearingObstacles({super().__repr__()}, obstacles={list(self.pending)}, "
                f"appears={self.appears})")

    def _present(self, present: bool) -> None:
        for ob in self.pending:
            if present and ob not in self._obstacles:
                self.add_obstacle(ob)
            elif not present and ob in self._obstacles:
                self.remove_obstacle(ob)

    def _sample_start(self, rng: np.random.Generator) -> State:
        self._present(True)
        try:
            return super()._sample_start(rng)
        finally:
            self._present(self.appears == 0)

    def reset(self, rng: np.random.Generator) -> State:
        self._steps = 0
        self._present(False)
        state = super().reset(rng)
        self._present(self.appears == 0)
        return state

    def step(self, effector: int) -> State:
        state = super().step(effector)
        self._steps += 1
        if self._steps == self.appears:
            self._present(True)
            self.state = self._observe(state[8], state[9], state[10], state[11])
        return self.state

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> int | None:
        """The lattice oracle with the pending obstacles present (see the module docstring)."""
        present = all(ob in self._obstacles for ob in self.pending)
        self._present(True)
        try:
            return super().min_steps(state, goal)
        finally:
            self._present(present)
