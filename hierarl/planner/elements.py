"""State as a list of elements that grows and shrinks (DESIGN §5), on the planner's side.

The world's state vector stays fixed; what changes during a trial is the list of elements
present (`world.elements()`: an obstruction, a second block). A planner need not redeclare its
model for each: an `ElementKind` says once, in plain Python, how an element of that kind
changes the operators, and `with_elements` applies the kinds to the elements present now on
top of the base table. `ElementAwareAgent` reads the list at every step and, when it changes,
rebuilds its model and replans from where it is, by search (`MeansEnds(search_only=True)`):
it reasons about the obstruction instead of being surprised by it one blocked move at a time.

**Guards.** The one change an element makes here is a `Guard`: at states where `where` holds,
the operator does anything only if `requires` holds too (a barrier makes a move a no-op unless
the arm clears it). The table's conditions are conjunctions, so each effect `C` of the operator
becomes the two effects `C and not where` and `C and where and requires` (less a part, or a
test, that `C` already decides); `where` is one equality or inequality test, the ones whose
negation is again one test.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np

from hierarl.errors import SpecError
from hierarl.planner.agent import PlannerAgent
from hierarl.planner.conditions import Precondition
from hierarl.planner.means_ends import MeansEnds
from hierarl.planner.table import DifferenceTable, Effect, Tally
from hierarl.worlds.base import Element, World

__all__ = ["Guard", "ElementKind", "OBSTRUCTION", "KINDS", "with_elements", "ElementAwareAgent"]

_NEGATION = {"==": "!=", "!=": "=="}


def _condition(c: "Precondition | str") -> Precondition:
    return Precondition.parse(c) if isinstance(c, str) else c


@dataclass(frozen=True)
class Guard:
    """Where `where` holds, `operator` has its effects only if every `requires` holds too.
    Conditions may be given as text, `"distance == 13"`."""

    operator: str
    where: Precondition
    requires: tuple[Precondition, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "where", _condition(self.where))
        object.__setattr__(self, "requires", tuple(map(_condition, self.requires)))
        if self.where.op not in _NEGATION:
            raise SpecError(f"guard of {self.operator!r}: where={str(self.where)!r} must be an "
                            f"{' or '.join(_NEGATION)} test (its negation must be one test)")

    def apply(self, effect: Effect) -> list[Effect]:
        """`effect` split into its part away from `where` and its guarded part at `where`.

        A part the effect's own conditions rule out is left out, and so is the test they
        imply: a condition that cannot fail would still be a subgoal means-ends analysis
        protects (the grip at `distance <= 1` must not learn to avoid a barrier at 13).
        """
        w, c = self.where, effect.conditions
        away = Precondition(w.variable, _NEGATION[w.op], w.value)
        at, off = _possible(c, w), _possible(c, away)
        if not at:
            return [_variant(effect, c)]
        guarded = _variant(effect, c + (w,) * off + self.requires)
        return [_variant(effect, c + (away,)), guarded] if off else [guarded]

    def __repr__(self) -> str:
        return (f"Guard({self.operator!r}, {str(self.where)!r}, "
                f"{tuple(str(c) for c in self.requires)!r})")


def _possible(conditions: Sequence[Precondition], test: Precondition) -> bool:
    """Whether `conditions` and an `==` or `!=` `test` can hold together."""
    mine = [c for c in conditions if c.variable == test.variable]
    if test.op == "==":
        return all(c.holds(test.value) for c in mine)
    low = max((c.bounds()[0] for c in mine), default=-math.inf)
    high = min((c.bounds()[1] for c in mine), default=math.inf)
    return not low == high == test.value


def _variant(effect: Effect, conditions: tuple[Precondition, ...]) -> Effect:
    """A copy of `effect` under `conditions`, with its own counts and no exceptions."""
    return dataclasses.replace(effect, conditions=conditions, tally=Tally(), exceptions=set())


@dataclass(frozen=True)
class ElementKind:
    """How an element of kind `name` changes the operators: `guards(element)`."""

    name: str
    guards: Callable[[Element], Sequence[Guard]]
    doc: str = ""

    def __repr__(self) -> str:
        return f"ElementKind({self.name!r}, {self.guards.__name__})"


def _obstruction_guards(element: Element) -> list[Guard]:
    clear = (f"arm_height >= {element.height:g}",)
    return [Guard("loc+1", f"distance == {element.at + 1:g}", clear),
            Guard("loc-1", f"distance == {element.at:g}", clear)]


OBSTRUCTION = ElementKind(
    "obstruction", _obstruction_guards,
    doc="a barrier between distances at + 1 and at: crossing it needs arm_height >= height "
        "(`ObstructedGripper`)")
"""The gripper track's barrier, declared once for every position and height."""

KINDS: dict[str, ElementKind] = {OBSTRUCTION.name: OBSTRUCTION}
"""Element kinds by name."""


def with_elements(table: DifferenceTable, kinds: Mapping[str, ElementKind],
                  elements: Iterable[Element]) -> DifferenceTable:
    """A new table: `table`'s effects as they stand, with every guard of every element applied.

    `table` is not changed (its effects are copied with fresh counts). `SpecError` names an
    element kind that `kinds` does not know, or a guard of an operator the table lacks.
    """
    effects = {op: list(table.effects(op)) for op in table.operators}
    for element in elements:
        try:
            kind = kinds[element.kind]
        except KeyError:
            raise SpecError(f"no element kind {element.kind!r}; known kinds are "
                            f"{sorted(kinds)}") from None
        for guard in kind.guards(element):
            if guard.operator not in effects:
                raise SpecError(f"{element!r}: guard of {guard.operator!r}, which the table "
                                f"lacks; its operators are {list(table.operators)}")
            effects[guard.operator] = [v for e in effects[guard.operator] for v in guard.apply(e)]
    return DifferenceTable(table.space, table.operators, effects,
                           preconditions=table.preconditions)


class _Segment:
    """The world as one segment of a trial sees it: the goal "holds" as soon as the element
    list differs from `elements` (so `PlannerAgent.run_trial` hands control back), and the
    trial's state is already set. (A plan completed just as the list changes counts as
    reaching the goal for a plan library; the agent checks the real goal itself.)"""

    def __init__(self, world: World, elements: tuple[Element, ...]):
        self._world, self._elements = world, elements

    def __getattr__(self, name: str):
        return getattr(self._world, name)

    def set_state(self, state: Sequence[float]):
        return self._world.state

    def goal_holds(self, state: Sequence[float], goal: Mapping[str, float]) -> bool:
        return (self._world.goal_holds(state, goal)
                or tuple(self._world.elements()) != self._elements)


def _merge(info: dict, part: dict) -> dict:
    """The info of a trial so far and of its next segment: counts and times add up, the
    first plan's length is the first segment's that planned."""
    merged = {k: v + part[k] for k, v in info.items() if k != "first_plan_length"}
    merged["first_plan_length"] = (info["first_plan_length"] if info["first_plan_length"]
                                   is not None else part["first_plan_length"])
    return merged


class ElementAwareAgent(PlannerAgent):
    """A `PlannerAgent` whose model is `base` plus the elements the world reports now.

    Parameters are `PlannerAgent`'s, plus `kinds` (default `KINDS`). The world must have an
    `elements()` method.

    A trial runs in segments, one per element list: whenever the list changes, the model is
    rebuilt (`with_elements(base, kinds, elements)`, or `base` itself when there are none) and
    the agent plans afresh from the current state. Such a plan is counted in `element_replans`
    (and in `plans`, not in `replans`, which stays the count of plans after a surprise);
    `element_changes` counts the model rebuilds, including one at a trial's start when the
    list differs from the previous trial's end. Observations go to the model in use: while an
    element is present, what the agent learns stays with that element's model.
    """

    def __init__(self, table: DifferenceTable, rng: np.random.Generator, *,
                 kinds: Mapping[str, ElementKind] = KINDS, **options: object) -> None:
        super().__init__(table, rng, **options)
        self.base, self.kinds = table, dict(kinds)
        self.elements: tuple[Element, ...] = ()
        self._models: dict[tuple[Element, ...], tuple[DifferenceTable, MeansEnds]] = {
            (): (table, self.planner)}
        self.element_changes = self.element_replans = 0

    def __repr__(self) -> str:
        arguments = super().__repr__().split("(", 1)[1][:-1]
        return f"ElementAwareAgent({arguments}, kinds={self.kinds!r})"

    def _adopt(self, elements: tuple[Element, ...]) -> None:
        """Make the model of `elements` current, with its planner (search only, see
        `MeansEnds.search_only`); built
        the first time these elements are seen, kept for when they recur."""
        if elements not in self._models:
            table = with_elements(self.base, self.kinds, elements)
            self._models[elements] = (
                table, MeansEnds(table, max_expansions=self.planner.max_expansions,
                                 search_only=True))
        self.table, self.planner = self._models[elements]
        self.elements = elements
        self.element_changes += 1

    def reach(self, world: World, start: Sequence[float], goal: Mapping[str, float],
              max_steps: int = 1000) -> tuple[int, bool, dict]:
        """`PlannerAgent.reach`, one segment per element list; `info` also holds the
        trial's `element_changes` and `element_replans`."""
        changes, replans = self.element_changes, self.element_replans
        world.set_state(start)
        steps, info = 0, None
        while True:
            elements = tuple(world.elements())
            if elements != self.elements:
                self._adopt(elements)
            taken, _, part = super().reach(_Segment(world, elements), world.state, goal,
                                           max_steps - steps)
            steps += taken
            if info is None:
                info = part
            else:
                self.element_replans += part["plans"] > 0
                info = _merge(info, part)
            if steps >= max_steps or world.goal_holds(world.state, goal):
                break
        info.update(element_changes=self.element_changes - changes,
                    element_replans=self.element_replans - replans)
        return steps, world.goal_holds(world.state, goal), info
