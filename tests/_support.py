"""Pieces several test files share: an independent BFS oracle and a tiny grid world.

Written here, apart from `hierarl.worlds.base`, so that oracle checks do not rest on the code
they check.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from hierarl.baselines.sb3 import CHECKPOINT_MODULES as SB3_MODULES  # noqa: F401 (for tests)
from hierarl.state import StateSpace, StateVar
from hierarl.worlds.base import Effector, World


def goal_distances(world: World, starts, goals) -> list[dict]:
    """Steps-to-goal of every state reachable from `starts`, one dict per goal ({variable:
    value}): the reachable graph is built once with the world's public `model`, then one BFS
    backwards from each goal's states."""
    preds: dict = {}
    todo = list(set(starts))
    seen = set(todo)
    while todo:
        s = todo.pop()
        for e in world.effectors:
            t = world.model(s, e.index)
            preds.setdefault(t, set()).add(s)
            if t not in seen:
                seen.add(t)
                todo.append(t)
    out = []
    for goal in goals:
        idx = {world.space.index(n): v for n, v in goal.items()}
        dist = {s: 0 for s in seen if all(s[i] == v for i, v in idx.items())}
        frontier = deque(dist)
        while frontier:
            t = frontier.popleft()
            for s in preds.get(t, ()):
                if s not in dist:
                    dist[s] = dist[t] + 1
                    frontier.append(s)
        out.append(dist)
    return out


class Grid(World):
    """A 6 x 6 grid, four moves (a move off the grid is a no-op), goal the corner `goal`, starts
    uniform over x in [0, `start_x_max`] and every y. Small enough that a flat learner explores
    all of it in a few trials."""

    name = "grid"

    def __init__(self, goal: tuple[int, int] = (5, 5), start_x_max: int = 5) -> None:
        self.space = StateSpace([StateVar("x", 0, 5), StateVar("y", 0, 5)])
        self.effectors = tuple(Effector(n, i) for i, n in enumerate(["x+1", "x-1", "y+1", "y-1"]))
        self.goal, self.start_x_max = goal, start_x_max
        super().__init__()

    @property
    def default_goal(self) -> dict[str, float]:
        return {"x": self.goal[0], "y": self.goal[1]}

    def _transition(self, state: tuple, effector: int) -> tuple:
        x, y = state
        dx, dy = [(1, 0), (-1, 0), (0, 1), (0, -1)][effector]
        return (min(max(x + dx, 0), 5), min(max(y + dy, 0), 5))

    def _sample_start(self, rng: np.random.Generator) -> tuple:
        return (int(rng.integers(0, self.start_x_max + 1)), int(rng.integers(0, 6)))

    def min_steps(self, state, goal) -> int:
        return int(abs(state[0] - goal["x"]) + abs(state[1] - goal["y"]))


def without_wall_times(records: list[dict]) -> list[dict]:
    """Trial records without their wall times: what two runs of one seed must share."""
    return [{k: v for k, v in r.items() if k != "wall_seconds"} for r in records]


def resumed_records(make_run, steps_before: int, path, allow=()) -> list[dict]:
    """The records of `make_run()` saved to `path` after `steps_before` trials, loaded (with
    the modules `allow` trusted, see `TrialRun.load`) and run to its end: what an interrupted
    run resumed produces."""
    from hierarl.experiments.trials import TrialRun

    run = make_run()
    for _ in range(steps_before):
        run.step()
    run.save(path)
    resumed = TrialRun.load(path, allow)
    while not resumed.done:
        resumed.step()
    return resumed.records


