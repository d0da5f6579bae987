"""One exception family for everything a user can get wrong.

Every message names the object at fault (activity, field, flag, world) and says what would be
valid, so that the CLI can print it as is, without a traceback.
"""

from __future__ import annotations

from typing import Any, Mapping

__all__ = ["HierarlError", "SpecError", "HierarchyError", "DivergenceError", "WorldError",
           "PlanningError"]


class HierarlError(Exception):
    """Base class of every error hierarl raises on purpose."""


class SpecError(HierarlError, ValueError):
    """A specification (a `QSpec` field, an experiment spec, a CLI value) is invalid."""


class HierarchyError(HierarlError, ValueError):
    """An activity hierarchy is malformed: a cycle, an unknown variable, a bad goal or binding."""


class WorldError(HierarlError, ValueError):
    """A world was asked for something it cannot do (an unknown effector, an invalid state)."""


class DivergenceError(HierarlError, ArithmeticError):
    """A Q value became non-finite (or left `QSpec.q_limit`, or stayed past `QSpec.q_bound`
    for `q_bound_trials` trials); learning stopped instead of propagating it."""

    def __init__(self, activity: str, operator: str, trial: int, value: float) -> None:
        self.activity, self.operator, self.trial, self.value = activity, operator, trial, value
        super().__init__(
            f"Q value of activity {activity!r}, operator {operator!r} diverged to "
            f"{float(value):.6g} in trial {trial}; lower gamma or alpha (Utgoff & Cohen found "
            f"any gamma > 0 diverged), or scale the features (QSpec(state='mapped-scaled'))"
        )

    def __reduce__(self) -> tuple:
        # rebuilt from its fields, so it crosses process boundaries (joblib, Dask, Ray)
        return type(self), (self.activity, self.operator, self.trial, self.value)


class PlanningError(HierarlError, ValueError):
    """The planner found no plan: the goal is unreachable under its table or the bound ran out.

    `difference` is the goal difference that could not be reduced (None when the goal itself
    is malformed), so that callers can report it or explore toward it.
    """

    def __init__(self, message: str, *, goal: Mapping[str, float] | None = None,
                 difference: Any = None) -> None:
        self.goal = dict(goal) if goal is not None else None
        self.difference = difference
        super().__init__(message)

    def __reduce__(self) -> tuple:
        return _planning_error, (str(self), self.goal, self.difference)


def _planning_error(message: str, goal: Mapping[str, float] | None, difference: Any) -> "PlanningError":
    return PlanningError(message, goal=goal, difference=difference)
