"""The navigation world's entry in spec files."""

from __future__ import annotations

from typing import Literal

from hierarl.domains.navigation.obstacles import AppearingObstacles
from hierarl.domains.navigation.world import Navigation
from hierarl.domains.spec import WorldSpecModel
from hierarl.worlds.base import Element, World

__all__ = ["NavigationSpec"]


class NavigationSpec(WorldSpecModel):
    """`Navigation` (go to `goal`), or `AppearingObstacles` when `obstacles` are given: boxes
    {x, y, width, height} or discs {x, y, radius} that appear at step `appears` of each trial."""

    kind: Literal["navigation"] = "navigation"
    arena: Literal["empty", "loop", "random"] = "random"
    size: float = 10.0
    n_obstacles: int = 6
    seed: int = 0
    goal: tuple[float, float] | None = None
    obstacles: tuple[dict[str, float], ...] = ()
    appears: int = 0

    def build(self) -> World:
        given = self.model_dump(exclude={"kind", "obstacles", "appears"}, exclude_none=True)
        if not self.obstacles:
            return Navigation(**given)
        shapes = [Element("box" if "width" in ob else "disc", **ob) for ob in self.obstacles]
        return AppearingObstacles(obstacles=shapes, appears=self.appears, **given)
