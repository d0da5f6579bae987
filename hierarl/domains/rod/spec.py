"""The rod-positioning world's entry in spec files: a drawn or an explicit task."""

from __future__ import annotations

import functools
from typing import Literal

import numpy as np
from pydantic import Field

from hierarl.domains.rod.world import BEACON_LAYOUTS, RodPositioning, generate_rod_task
from hierarl.domains.spec import WorldSpecModel
from hierarl.worlds.base import World

__all__ = ["RodSpec"]


class RodSpec(WorldSpecModel):
    """`RodPositioning`: the task `generate_rod_task` draws from `task_seed` (size, layout,
    n_obstacles), or, when `obstacles` is given, that explicit task (`start`, `target`,
    `beacons` as given, the world's defaults otherwise). On a drawn task `start`, `target`
    and `beacons` replace the drawn ones (the beacons stay where they were drawn when only
    the target moves); `add_obstacles` adds rectangles to either kind (an adaptation case)."""

    kind: Literal["rod"] = "rod"
    size: int = 10
    layout: Literal[BEACON_LAYOUTS] = "homing"
    n_obstacles: int | None = None
    task_seed: int = Field(0, ge=0)
    obstacles: tuple[tuple[int, int, int, int], ...] | None = None
    start: tuple[int, int, int] | None = None
    target: tuple[float, float] | None = None
    beacons: tuple[tuple[float, float], ...] | None = None
    add_obstacles: tuple[tuple[int, int, int, int], ...] = ()
    rod_length: float = 3.0
    goal_radius: float = 1.0

    def build(self) -> World:
        shape = {"rod_length": self.rod_length, "goal_radius": self.goal_radius}
        given = {k: v for k, v in (("start", self.start), ("target", self.target),
                                   ("beacons", self.beacons)) if v is not None}
        obstacles = self.obstacles
        if obstacles is None:
            obstacles, start, target, beacons = _drawn_rod_task(
                self.task_seed, self.size, self.layout, self.n_obstacles, **shape)
            given = {"start": start, "target": target, "beacons": beacons, **given}
        return RodPositioning(self.size, tuple(obstacles) + self.add_obstacles, **given,
                              **shape)


@functools.lru_cache(maxsize=64)
def _drawn_rod_task(task_seed: int, size: int, layout: str, n_obstacles: int | None,
                    rod_length: float, goal_radius: float) -> tuple:
    """(obstacles, start, target, beacons) of the task `generate_rod_task` draws from
    `task_seed`: a spec is validated and built many times per comparison, and a draw may
    build a dozen candidate worlds (the task, not the mutable world, is what is kept)."""
    drawn = generate_rod_task(np.random.default_rng(task_seed), size, layout,
                              n_obstacles=n_obstacles, rod_length=rod_length,
                              goal_radius=goal_radius)
    return drawn.obstacles, drawn.start, drawn.target, drawn.beacons
