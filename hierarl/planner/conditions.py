"""`Precondition`: a test of one variable of a state, and its compiled, hot-path form.

Effects hold under conjunctions of preconditions, goals and subgoals are conjunctions of them,
and a difference is the distance from a value to a precondition. One representation for all
three lets means-ends analysis turn an operator's unmet preconditions into a subgoal as is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

from hierarl.errors import SpecError
from hierarl.state import StateSpace

__all__ = ["Precondition", "OPS"]

OPS = ("==", "!=", ">=", "<=")
"""The comparisons a precondition may make."""


def _number(text: str) -> float:
    value = float(text)
    return int(value) if value.is_integer() else value


@dataclass(frozen=True)
class Precondition:
    """`variable op value`, e.g. `Precondition("distance", ">=", 1)`: a test of one variable."""

    variable: str
    op: str
    value: float

    def __post_init__(self) -> None:
        if self.op not in OPS:
            raise SpecError(f"precondition on {self.variable!r}: comparison {self.op!r} is "
                            f"unknown; valid comparisons are {list(OPS)}")

    @classmethod
    def parse(cls, text: str) -> "Precondition":
        """`Precondition.parse("distance >= 1")`; the three parts separated by spaces."""
        parts = text.split()
        if len(parts) != 3 or parts[1] not in OPS:
            raise SpecError(f"precondition {text!r} must read 'variable op value' with op one "
                            f"of {list(OPS)}, e.g. 'distance >= 1'")
        try:
            value = _number(parts[2])
        except ValueError:
            raise SpecError(f"precondition {text!r}: {parts[2]!r} is not a number") from None
        return cls(parts[0], parts[1], value)

    def bounds(self) -> tuple[float, float, float]:
        """`(low, high, excluded)`: the values that pass, as an interval less one value (NaN
        excludes nothing, since NaN equals no number)."""
        v, op = self.value, self.op
        if op == "==":
            return v, v, math.nan
        if op == ">=":
            return v, math.inf, math.nan
        if op == "<=":
            return -math.inf, v, math.nan
        return -math.inf, math.inf, v

    def holds(self, value: float) -> bool:
        low, high, excluded = self.bounds()
        return low <= value <= high and value != excluded

    def __str__(self) -> str:
        return f"{self.variable} {self.op} {self.value:g}"


class _Test(NamedTuple):
    """A precondition compiled against a state space: position, interval, excluded value."""

    index: int
    low: float
    high: float
    excluded: float
    source: Precondition


def _compile(space: StateSpace, conditions: Sequence[Precondition]) -> tuple[_Test, ...]:
    """Compile `conditions` for `space`; `SpecError` naming the valid variables."""
    tests = []
    for c in conditions:
        if c.variable not in space:
            raise SpecError(f"precondition {str(c)!r} names no state variable; valid "
                            f"variables are {space.names}")
        tests.append(_Test(space.index(c.variable), *c.bounds(), c))
    return tuple(tests)


def _holds(state: Sequence[float], tests: Sequence[_Test]) -> bool:
    """True when every test passes on `state` (the hot path of prediction and search)."""
    for i, low, high, excluded, _ in tests:
        x = state[i]
        if x < low or x > high or x == excluded:
            return False
    return True


def _gap(value: float, test: _Test) -> float:
    """How far `value` is from passing `test`, in the variable's units (1 for a `!=` miss)."""
    if value < test.low:
        return test.low - value
    if value > test.high:
        return value - test.high
    return 1.0 if value == test.excluded else 0.0
