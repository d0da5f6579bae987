"""`PlanningError`: no plan reaches the goal, and which difference stood in the way.

It belongs with the other exceptions in `hierarl.errors`; it lives here until that module takes
it, so that the planner can be built without touching the core.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping

from hierarl.errors import HierarlError

if TYPE_CHECKING:
    from hierarl.planner.plan import Difference

__all__ = ["PlanningError"]


class PlanningError(HierarlError, ValueError):
    """The planner found no plan: the goal is unreachable under the table or the bound ran out.

    `difference` is the goal difference that could not be reduced (None when the goal itself
    is malformed), so that callers can report it or explore towards it.
    """

    def __init__(self, message: str, *, goal: Mapping[str, float] | None = None,
                 difference: "Difference | None" = None) -> None:
        self.goal = dict(goal) if goal is not None else None
        self.difference = difference
        super().__init__(message)
