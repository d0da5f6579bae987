"""`Plan`: an explicit activity. Every step says which difference it reduces and whom it serves.

The justification is a tree: the goal has differences; a difference is reduced by an operator;
an operator whose preconditions do not hold yet opens a subgoal (its unmet preconditions),
which has differences of its own. `PlanStep.serves` points at the `Subgoal` a step works for,
and each subgoal at its parent, so the tree is recovered from the steps alone, and
`Plan.explain()` prints it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Mapping, Sequence

from hierarl.planner.conditions import Precondition
from hierarl.state import StateSpace
from hierarl.worlds.base import State

__all__ = ["Difference", "Subgoal", "PlanStep", "Plan"]


def _fmt(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class Difference:
    """A variable's value and the condition it must meet: `distance 7 -> == 1`."""

    variable: str
    value: float
    target: Precondition

    def __str__(self) -> str:
        op = "" if self.target.op == "==" else f"{self.target.op} "
        return f"{self.variable} {_fmt(self.value)} -> {op}{_fmt(self.target.value)}"

    def to_dict(self) -> dict:
        return {"variable": self.variable, "from": self.value, "op": self.target.op,
                "to": self.target.value}


@dataclass(frozen=True, eq=False)
class Subgoal:
    """Conditions to achieve: the goal itself (`enables is None`), or the unmet
    preconditions of operator `enables`, opened to reduce `difference` of `parent`."""

    conditions: tuple[Precondition, ...]
    enables: str | None = None
    difference: Difference | None = None
    parent: "Subgoal | None" = None

    def __str__(self) -> str:
        conds = ", ".join(map(str, self.conditions))
        if self.enables is None:
            return f"goal: {conds}"
        return f"for {self.enables} (to reduce {self.difference}): achieve {conds}"


@dataclass(frozen=True)
class PlanStep:
    """Apply `operator`, reducing `reduces` for the subgoal `serves`; the table predicts
    `predicted` afterwards."""

    operator: str
    reduces: Difference
    serves: Subgoal
    predicted: State


class Plan:
    """A sequence of `PlanStep`s from `start` to a state where `goal` holds (by the table).

    `method` says which part of the planner found it: `"means-ends"` (the GPS recursion) or
    `"search"` (the best-first backbone, when means-ends analysis failed); `expansions` is the
    work it took (states predicted or expanded).
    """

    def __init__(self, space: StateSpace, start: Sequence[float], goal: Mapping[str, float],
                 steps: Sequence[PlanStep], *, method: str = "means-ends", expansions: int = 0):
        self.space = space
        self.start: State = tuple(start)
        self.goal = dict(goal)
        self.steps = list(steps)
        self.method = method
        self.expansions = expansions

    def __len__(self) -> int:
        return len(self.steps)

    def __iter__(self) -> Iterator[PlanStep]:
        return iter(self.steps)

    def __getitem__(self, i: int) -> PlanStep:
        return self.steps[i]

    @property
    def operators(self) -> list[str]:
        return [s.operator for s in self.steps]

    @property
    def final(self) -> State:
        """The state the plan is predicted to end in."""
        return self.steps[-1].predicted if self.steps else self.start

    def explain(self) -> str:
        """The justification tree: goal -> differences -> subgoals -> steps, in step order.

        Consecutive steps with one operator, difference variable and subgoal print as one
        line, `arm+1 x20 (steps 13-32)`.
        """
        start = ", ".join(f"{n}={_fmt(v)}" for n, v in self.space.as_dict(self.start).items())
        goal = ", ".join(f"{n} = {_fmt(v)}" for n, v in self.goal.items())
        lines = [f"plan of {len(self)} steps ({self.method}) for goal {goal}", f"from {start}"]
        if not self.steps:
            return "\n".join(lines + ["  (the goal already holds)"])
        runs: list[tuple[Subgoal, list[int]]] = []
        for i, step in enumerate(self.steps):
            last = runs[-1] if runs else None
            if (last and last[0] is step.serves and self.steps[last[1][-1]].operator == step.operator
                    and self.steps[last[1][-1]].reduces.variable == step.reduces.variable):
                last[1].append(i)
            else:
                runs.append((step.serves, [i]))
        # runs come in step order, so the first time a subgoal is met is its earliest step
        items: dict[int, list[tuple[int, "Subgoal | list[int]"]]] = {}
        seen: set[int] = set()
        for subgoal, idx in runs:
            items.setdefault(id(subgoal), []).append((idx[0], idx))
            node = subgoal
            while node.parent is not None and id(node) not in seen:
                seen.add(id(node))
                items.setdefault(id(node.parent), []).append((idx[0], node))
                node = node.parent
        root = runs[0][0]
        while root.parent is not None:
            root = root.parent

        def render(node: Subgoal, depth: int) -> None:
            lines.append("  " * depth + str(node))
            for _, item in sorted(items.get(id(node), []), key=lambda c: c[0]):
                if isinstance(item, Subgoal):
                    render(item, depth + 1)
                    continue
                first, last = self.steps[item[0]], self.steps[item[-1]]
                span = (f"step {item[0] + 1}" if len(item) == 1
                        else f"steps {item[0] + 1}-{item[-1] + 1}")
                times = f" x{len(item)}" if len(item) > 1 else ""
                reached = last.predicted[self.space.index(first.reduces.variable)]
                lines.append("  " * (depth + 1) + f"{first.reduces}: {first.operator}{times} "
                             f"({span}, reaches {_fmt(reached)})")
        render(root, 1)
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """The plan as JSON-ready data, for the run store."""
        return {
            "start": self.space.as_dict(self.start),
            "goal": dict(self.goal),
            "method": self.method,
            "expansions": self.expansions,
            "length": len(self),
            "steps": [{"operator": s.operator, "reduces": s.reduces.to_dict(),
                       "serves": str(s.serves), "predicted": self.space.as_dict(s.predicted)}
                      for s in self.steps],
        }

    def __repr__(self) -> str:
        return (f"Plan(space, start={self.start!r}, goal={self.goal!r}, "
                f"steps=[{', '.join(repr(op) for op in self.operators)}], "
                f"method={self.method!r})")
