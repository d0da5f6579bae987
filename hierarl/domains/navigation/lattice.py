"""`PoseLattice`: shortest go-to-goal paths for `Navigation` on a lattice of poses (approximate).

The robot's poses are continuous, so there is no finite state graph to search exactly. The
lattice makes one: A* search over the poses the 5 actions actually reach from the start, each
successor computed by the world's own exact motion (`Navigation.move`, the swept query and
the destination check of a real step, against the obstacles present now), with poses merged
when they fall in the same lattice cell -- `cell` arena units in x and y, and the 20-degree
heading bin (every reachable heading is the start heading plus a multiple of 20 degrees).

Why this shape: every edge is a real step, so a path found is a path the robot can execute,
and executing it reaches the goal in exactly the number of steps returned (the property the
tests check on random arenas). What it gives up is optimality: when two poses share a cell
only the first reached is expanded, so a slightly better continuation from the other is lost,
and the result is an upper bound on the continuous world's true optimum that can exceed it by
these lattice effects (finer cells: closer, slower). The heuristic -- the straight-line
distance to the goal disc in steps, rounded up -- never overestimates, since one step moves
the centre at most `step_length`.

Only go-to-goal goals are searched: {x, y} (the disc of `goal_radius`), x or y alone (a band),
nothing else.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import Mapping, Sequence

from hierarl.errors import PlanningError, WorldError
from hierarl.domains.navigation.world import TURNS, Navigation

__all__ = ["PoseLattice", "LatticePath"]

_X, _Y, _HEADING = 8, 9, 10
_BIN = 20.0  # every turn is a multiple of 20 degrees


@dataclass(frozen=True)
class LatticePath:
    """A path found on the lattice: the effector indices and the (x, y, heading) pose after
    each one (what the world will report when the path is executed), and the nodes expanded."""

    effectors: tuple[int, ...]
    poses: tuple[tuple[float, float, float], ...]
    expanded: int

    def __len__(self) -> int:
        return len(self.effectors)


class PoseLattice:
    """A* on the pose lattice of one `Navigation` world (see the module docstring).

    Parameters
    ----------
    world : Navigation
        Searched as it is at each call: the obstacles present then are the ones avoided.
    cell : float, optional
        Lattice spacing in x and y (default: the world's `step_length`).
    max_expanded : int
        Bound on expanded nodes per search; beyond it `PlanningError`.
    """

    def __init__(self, world: Navigation, cell: float | None = None,
                 max_expanded: int = 200_000) -> None:
        cell = world.step_length if cell is None else cell
        if isinstance(cell, bool) or not isinstance(cell, (int, float)) or not (
                math.isfinite(cell) and cell > 0):
            raise WorldError(f"PoseLattice cell must be a positive finite number, got {cell!r}")
        if isinstance(max_expanded, bool) or not isinstance(max_expanded, int) or max_expanded < 1:
            raise WorldError(f"PoseLattice max_expanded must be an integer >= 1, got "
                             f"{max_expanded!r}")
        self.world, self.cell, self.max_expanded = world, float(cell), max_expanded

    def __repr__(self) -> str:
        return f"PoseLattice({self.world!r}, cell={self.cell:g}, max_expanded={self.max_expanded})"

    def _goal_test(self, goal: Mapping[str, float]):
        """(holds(x, y), heuristic(x, y) in steps) for a go-to-goal `goal`."""
        extra = set(goal) - {"x", "y"}
        if extra or not goal:
            raise WorldError(f"the pose lattice searches goals on x and y only; got {dict(goal)!r}")
        r, step = self.world.goal_radius, self.world.step_length
        gx, gy = goal.get("x"), goal.get("y")
        if gx is not None and gy is not None:
            def gap(x: float, y: float) -> float:
                return math.hypot(x - gx, y - gy) - r
        elif gx is not None:
            def gap(x: float, y: float) -> float:
                return abs(x - gx) - r
        else:
            def gap(x: float, y: float) -> float:
                return abs(y - gy) - r
        return (lambda x, y: gap(x, y) <= 0.0,
                lambda x, y: max(0, math.ceil(gap(x, y) / step - 1e-9)))

    def search(self, state: Sequence[float], goal: Mapping[str, float]) -> LatticePath | None:
        """The lattice shortest path from `state` to `goal`; None when the goal cannot be
        reached on the lattice; `PlanningError` when the search exceeds `max_expanded`."""
        holds, h = self._goal_test(goal)
        x0, y0, h0 = float(state[_X]), float(state[_Y]), float(state[_HEADING])
        if holds(x0, y0):
            return LatticePath((), (), 0)
        move, cell = self.world.move, self.cell

        def key(x: float, y: float, heading: float) -> tuple[int, int, int]:
            return (round(x / cell), round(y / cell), round(heading / _BIN) % 18)

        # node: (x, y, heading, parent index, effector); the heap holds (f, -g, tie, index): ties
        # in f go deepest first, which on open ground follows one path instead of them all
        nodes: list[tuple[float, float, float, int, int]] = [(x0, y0, h0, -1, -1)]
        seen = {key(x0, y0, h0)}
        heap = [(h(x0, y0), 0, 0, 0)]
        expanded = 0
        while heap:
            _, g, _, index = heapq.heappop(heap)
            g = -g
            expanded += 1
            if expanded > self.max_expanded:
                raise PlanningError(f"pose lattice search from ({x0:g}, {y0:g}) to {dict(goal)} "
                                    f"expanded more than {self.max_expanded} nodes")
            x, y, heading = nodes[index][:3]
            for effector in range(len(TURNS)):
                nx, ny, nh, _ = move(x, y, heading, effector)
                k = key(nx, ny, nh)
                if k in seen:
                    continue
                seen.add(k)
                nodes.append((nx, ny, nh, index, effector))
                if holds(nx, ny):
                    return self._unwind(nodes, len(nodes) - 1, expanded)
                heapq.heappush(heap, (g + 1 + h(nx, ny), -(g + 1), len(nodes), len(nodes) - 1))
        return None

    def min_steps(self, state: Sequence[float], goal: Mapping[str, float]) -> int | None:
        """The length of `search`'s path (approximate: see the module docstring)."""
        path = self.search(state, goal)
        return None if path is None else len(path)

    @staticmethod
    def _unwind(nodes, index: int, expanded: int) -> LatticePath:
        effectors, poses = [], []
        while nodes[index][3] >= 0:
            x, y, heading, parent, effector = nodes[index]
            effectors.append(effector)
            poses.append((x, y, heading))
            index = parent
        return LatticePath(tuple(reversed(effectors)), tuple(reversed(poses)), expanded)
