"""The arm's declared difference table: its joint physics written as plain Python."""

from __future__ import annotations

from hierarl.domains.arm.world import PlanarArm
from hierarl.planner.table import DifferenceTable, Effect

__all__ = ["arm_table"]


def arm_table(world: PlanarArm) -> DifferenceTable:
    """The physics of `PlanarArm` (its docstring): each effector moves every joint it names by
    that joint's speed, a locked joint not at all, and a joint whose move would pass its limit
    stays (a precondition where the speed is above 1; at speed 1 the table's clipping to the
    bound says the same)."""
    effects: dict[str, list[Effect]] = {}
    for effector, step in zip(world.effectors, world._steps):
        entries = effects[effector.name] = []
        for j, d in enumerate(step):
            if d == 0:
                continue
            bound = (f"q{j} <= {world.limit - d}" if d > 0 else f"q{j} >= {-world.limit - d}")
            entries.append(Effect(f"q{j}", delta=d, conditions=(bound,) if abs(d) > 1 else ()))
    return DifferenceTable(world.space, [e.name for e in world.effectors], effects)
