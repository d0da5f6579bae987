"""The planar arm's entry in spec files."""

from __future__ import annotations

from typing import Literal

from hierarl.domains.spec import WorldSpecModel

__all__ = ["ArmSpec"]


class ArmSpec(WorldSpecModel):
    """`PlanarArm`'s constructor arguments; defaults are the world's (three links, 10-degree
    lattice, the 5 cm reaching radius)."""

    kind: Literal["arm"] = "arm"
    links: tuple[float, ...] = (0.4, 0.3, 0.2)
    resolution: float = 10.0
    limit: int = 15
    target: tuple[int, ...] | None = None
    radius: float = 0.05
    speeds: tuple[int, ...] | None = None
    locked: tuple[int, ...] = ()
    start_range: int | None = None
