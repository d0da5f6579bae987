"""Simulated worlds behind one small protocol (`worlds.base.World`).

This package holds what every world shares: the protocol, the cell view (a discretising
wrapper), the Gymnasium adapter. The worlds themselves live in their domains
(`hierarl.domains.<name>`); `from hierarl.worlds import GripperBlock` finds any registered
world class by its name, through the registry, importing its domain on first use.
"""

from typing import Any

from hierarl.worlds.base import Effector, Element, GoalValues, State, World
from hierarl.worlds.cells import CellState, CellView

__all__ = ["Effector", "Element", "GoalValues", "State", "World", "CellView", "CellState"]


def __getattr__(name: str) -> Any:
    from hierarl.domains import domains

    for domain in domains().values():
        for cls in domain.worlds.values():
            if cls.__name__ == name:
                return cls
    raise AttributeError(f"module 'hierarl.worlds' has no attribute {name!r}; its world classes "
                         f"are those of the registered domains (hierarl.domains.world_names())")
