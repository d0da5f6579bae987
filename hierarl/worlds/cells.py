"""`CellView`: a continuous world seen on a grid of cells, so a tabular learner can act in it.

`FlatQ` and `SarsaLambda` index one table row per state and so need every variable discrete;
`ArmPush`'s block pose (and `Navigation`'s pose) is continuous. A `CellView` replaces each named
continuous variable by the index of its cell -- `n` equal cells over `[low, high]`, values
outside clamped into the first or last cell -- and passes the other variables through. The
learner sees cells; the world underneath keeps its exact state, so the physics is unchanged.

The one subtlety is that a cell does not determine the exact state, yet the protocol asks for
pure transitions (`_transition(state, effector)`), start states that `set_state` restores, and
goal tests on states. So a view's state is a `CellState`: a tuple of the cell values (what a
learner indexes, compares and stores) that also carries the exact state it was made from
(`.exact`). Transitions, goal tests and the oracle run on `.exact`; nothing is approximated
except what the learner can tell apart. A plain tuple of cells has no exact state, and
`set_state` refuses it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from hierarl.errors import WorldError
from hierarl.state import StateSpace, StateVar
from hierarl.worlds.base import Element, GoalValues, State, World

__all__ = ["CellView", "CellState"]


class CellState(tuple):
    """A state of cells that remembers the exact state of the world it was made from."""

    exact: tuple

    def __new__(cls, cells: Sequence[float], exact: Sequence[float]) -> "CellState":
        state = super().__new__(cls, cells)
        state.exact = tuple(exact)
        return state

    def __reduce__(self) -> tuple:
        return (CellState, (tuple(self), self.exact))


class CellView(World):
    """`world` with the variables named in `cells` replaced by cell indices.

    Parameters
    ----------
    world : World
        Stepped through the view; the view owns it while in use.
    cells : mapping of variable name to (low, high, n)
        `n >= 1` equal cells over `[low, high]` of that variable (clamped outside). A variable
        with `n = 1` is dropped in effect: one cell, always 0 (its bounds read 0..1, since a
        `StateVar` needs low < high, so a table over the view has one unused row per state).
    """

    def __init__(self, world: World, cells: Mapping[str, Sequence[float]]):
        self.world = world
        self.name = f"{world.name}-cells"
        self.effectors = world.effectors
        if not cells:
            raise WorldError("CellView.cells must name at least one variable, e.g. "
                             "{'block_x': (0.4, 0.8, 8)}")
        self._bins: list[tuple[int, float, float, int]] = []
        variables = []
        for i, var in enumerate(world.space):
            if var.name not in cells:
                variables.append(var)
                continue
            low, high, n = self._check(var, cells[var.name])
            self._bins.append((i, low, (high - low) / n, n))
            variables.append(StateVar(var.name, 0, max(n - 1, 1),
                                      doc=f"cell of {var.name}: {n} cells over [{low:g}, {high:g}]"))
        unknown = sorted(set(cells) - set(world.space.names))
        if unknown:
            raise WorldError(f"CellView.cells names {unknown}, not variables of {world.name}; "
                             f"valid are {world.space.names}")
        self.cells = {name: tuple(spec) for name, spec in cells.items()}
        self.space = StateSpace(variables)
        super().__init__()
        self.state = self._view(world.state)

    @staticmethod
    def _check(var: StateVar, spec: Sequence[float]) -> tuple[float, float, int]:
        try:
            low, high, n = spec
        except (TypeError, ValueError):
            raise WorldError(f"CellView.cells[{var.name!r}] must be (low, high, n), got "
                             f"{spec!r}") from None
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise WorldError(f"CellView.cells[{var.name!r}]: n must be an integer >= 1, got {n!r}")
        if not (np.isfinite(low) and np.isfinite(high) and low < high):
            raise WorldError(f"CellView.cells[{var.name!r}]: need finite low < high, got "
                             f"({low!r}, {high!r})")
        return float(low), float(high), int(n)

    def _view(self, exact: Sequence[float]) -> CellState:
        cells = list(exact)
        for i, low, width, n in self._bins:
            cells[i] = min(max(int((exact[i] - low) // width), 0), n - 1)
        return CellState(cells, exact)

    @staticmethod
    def _exact(state: Sequence[float]) -> tuple:
        exact = getattr(state, "exact", None)
        if exact is None:
            raise WorldError(f"CellView: {tuple(state)!r} is a tuple of cells without the exact "
                             f"state behind it; pass a state that reset, step or set_state "
                             f"returned")
        return exact

    # -- the World protocol ---------------------------------------------------------------
    def _transition(self, state: State, effector: int) -> State:
        return self._view(self.world._transition(self._exact(state), effector))

    def _sample_start(self, rng: np.random.Generator) -> State:
        return self._view(self.world.reset(rng))

    def set_state(self, state: Sequence[float]) -> State:
        """Make a view state current (it carries its exact state)."""
        self.state = self._view(self.world.set_state(self._exact(state)))
        return self.state

    def view(self, exact: Sequence[float]) -> CellState:
        """The view of one of the world's exact states."""
        self.world.space.validate(exact)
        return self._view(tuple(exact))

    @property
    def default_goal(self) -> GoalValues:
        """The world's own default goal, on its exact variables."""
        return self.world.default_goal

    def goal_holds(self, state: Sequence[float], goal: GoalValues) -> bool:
        return self.world.goal_holds(self._exact(state), goal)

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> int | None:
        return self.world.min_steps(self._exact(state), goal)

    def elements(self) -> list[Element]:
        return self.world.elements()

    def render(self, path: "str | Path", trajectory: Sequence[Sequence[float]] | None = None
               ) -> Path:
        """The world's rendering of the current exact state (and a trajectory of view states)."""
        self.world.set_state(self._exact(self.state))
        exact = None if trajectory is None else [self._exact(s) for s in trajectory]
        return self.world.render(path, exact)

    def __repr__(self) -> str:
        return f"CellView({self.world!r}, cells={self.cells})"
