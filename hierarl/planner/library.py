"""`PlanLibrary`: plans that achieved their goal, generalised, kept and reused when they apply.

A literal effector list is reusable from its own start state only. What a means-ends plan
knows is more general: its runs read "apply operator X until condition C holds" (`loc+1` until
`distance <= 1`), and its justification tree names the conditions it relied on. So a plan is
kept as a `Skeleton`:

* **macros**: each run of consecutive steps with one operator, one target condition and one
  subgoal (the runs `Plan.explain()` prints as one line) becomes a `Macro`, applied until its
  condition holds. That holds for a run that stopped short of its condition, too (means-ends
  analysis splits a run when the effect it used stops applying, `arm-1` from 2 to 1 in the
  solid gripper, and finishes it later): its literal count would tie the skeleton to starts
  with the same value. Only a run that did not reduce its condition's difference at all (a
  detour of the search backbone, labelled with the goal difference it serves) keeps its
  literal repeat count.
* **key**: the goal and the *abstracted start*: for every condition the plan mentions (the
  goal's, every subgoal's, every macro's), whether the start was below it, met it or was above
  it. The conditions that already held count as much as the ones the plan reduced: they are
  preconditions it relied on without planning for them (the arm at 0 for a plan that never
  lowers it), and a start where they fail needs other macros.

`lookup(state, goal, table)` takes the skeletons kept for the goal whose key the state has,
the most specific key first (most conditions), and instantiates each by simulating
`table.predict`: every macro applied while each step reduces its condition's difference, all
within `max_predictions` per lookup. The first whose instantiation reaches the goal in the
table's model is returned as a `Plan` with method `"library"`. The key is a necessary
condition and the simulation the test, so a skeleton that no longer works (the table changed)
or whose key was too coarse (a plan whose operators' preconditions all held opened no subgoal,
so its key does not name them) is rejected and counted, and kept: it may still work from other
states, or after the table has learned more. A reused plan is as good as the table's model,
and an agent monitors it like any other.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Iterator, Mapping, Sequence

from hierarl.errors import SpecError
from hierarl.planner.conditions import Precondition, _compile, _gap, _holds, _Test
from hierarl.planner.plan import Difference, Plan, PlanStep, Subgoal
from hierarl.planner.table import DifferenceTable
from hierarl.state import StateSpace
from hierarl.worlds.base import State

__all__ = ["Macro", "Skeleton", "PlanLibrary"]

_GoalKey = tuple[tuple[str, float], ...]


def _goal_key(goal: Mapping[str, float]) -> _GoalKey:
    return tuple(sorted(goal.items()))


@dataclass(frozen=True)
class Macro:
    """Apply `operator` until `until` holds, each step reducing its difference; or, with
    `repeats`, exactly that many times. `serves` is the subgoal of the stored plan that the
    run worked for, the justification its instantiated steps inherit."""

    operator: str
    until: Precondition
    serves: Subgoal = field(compare=False)
    repeats: int | None = None

    def __str__(self) -> str:
        if self.repeats is None:
            return f"{self.operator} until {self.until}"
        return f"{self.operator} x{self.repeats} (toward {self.until})"

    def __repr__(self) -> str:
        repeats = "" if self.repeats is None else f", repeats={self.repeats}"
        return f"Macro({self.operator!r}, {self.until!r}, serves{repeats})"


@dataclass(frozen=True)
class Skeleton:
    """A stored plan: its `macros`, kept under its `goal` (sorted items) and abstracted start.

    `start[i]` places the stored plan's start against `conditions[i]`: -1 below it, 0 meeting
    it, +1 above it, 2 at the value a `!=` excludes.
    """

    goal: _GoalKey
    conditions: tuple[Precondition, ...]
    start: tuple[int, ...]
    macros: tuple[Macro, ...]

    @classmethod
    def from_plan(cls, plan: Plan) -> "Skeleton":
        """The skeleton of `plan`, which must have steps."""
        if not plan.steps:
            raise SpecError("a plan of no steps has no skeleton: its goal held at the start")
        conditions = {Precondition(n, "==", v) for n, v in plan.goal.items()}
        seen: set[Subgoal] = set()
        for step in plan.steps:
            conditions.add(step.reduces.target)
            node: Subgoal | None = step.serves
            while node is not None and node not in seen:
                seen.add(node)
                conditions.update(node.conditions)
                node = node.parent
        ordered = tuple(sorted(conditions, key=lambda c: (c.variable, c.op, c.value)))
        tests = _compile(plan.space, ordered)
        by_condition = dict(zip(ordered, tests))
        macros = []
        for (op, until, serves), run in itertools.groupby(
                plan.steps, key=lambda s: (s.operator, s.reduces.target, s.serves)):
            run = list(run)
            test = by_condition[until]
            reduces = (_gap(run[0].predicted[test.index], test)
                       < _gap(run[0].reduces.value, test))
            macros.append(Macro(op, until, serves, None if reduces else len(run)))
        return cls(_goal_key(plan.goal), ordered, _place(plan.start, tests), tuple(macros))

    def __str__(self) -> str:
        where = ", ".join(_placed(c, s) for c, s in zip(self.conditions, self.start))
        return f"from {where}: " + "; ".join(map(str, self.macros))


def _place(state: State, tests: Sequence[_Test]) -> tuple[int, ...]:
    """`state` against each test: -1 below, 0 passes, +1 above, 2 the excluded value."""
    return tuple(2 if state[t.index] == t.excluded
                 else (state[t.index] > t.high) - (state[t.index] < t.low) for t in tests)


def _placed(condition: Precondition, side: int) -> str:
    """One component of an abstracted start as text: `distance > 1`, `arm_height == 0`."""
    low, high, _ = condition.bounds()
    if side == 0:
        return str(condition)
    if side == 2:
        return f"{condition.variable} == {condition.value:g}"
    return f"{condition.variable} {'<' if side < 0 else '>'} {low if side < 0 else high:g}"


class _Shelf:
    """The skeletons of one goal that share one condition set, by abstracted start, with the
    conditions compiled once."""

    def __init__(self, space: StateSpace, goal: _GoalKey, conditions: tuple[Precondition, ...]):
        self.conditions = conditions
        self.tests = _compile(space, conditions)
        self.by_condition = dict(zip(conditions, self.tests))
        self.goal_tests = tuple(self.by_condition[Precondition(n, "==", v)] for n, v in goal)
        self.skeletons: dict[tuple[int, ...], list[Skeleton]] = {}

    def instantiate(self, skeleton: Skeleton, state: State, table: DifferenceTable,
                    root: Subgoal, budget: list[int]) -> list[PlanStep] | None:
        """`skeleton`'s steps from `state` by `table`, justified up to `root` (the goal); None
        if a macro makes no progress, the budget runs out, or the goal does not hold at the
        end. The steps are made only once the simulation has reached the goal."""
        predict = table.predict
        trace: list[tuple[Macro, State, State]] = []
        s = state
        for macro in skeleton.macros:
            op, repeats, test = macro.operator, macro.repeats, self.by_condition[macro.until]
            i, done = test.index, 0
            while _gap(s[i], test) > 0 if repeats is None else done < repeats:
                if budget[0] <= 0:
                    return None
                budget[0] -= 1
                nxt = predict(s, op)
                if nxt == s or (repeats is None and _gap(nxt[i], test) >= _gap(s[i], test)):
                    return None
                trace.append((macro, s, nxt))
                s, done = nxt, done + 1
        if not _holds(s, self.goal_tests):
            return None
        subgoals: dict[Subgoal, Subgoal] = {}
        space = table.space
        return [PlanStep(m.operator,
                         Difference(m.until.variable, pre[space.index(m.until.variable)], m.until),
                         _rebase(m.serves, pre, space, root, subgoals), post)
                for m, pre, post in trace]


def _rebase(subgoal: Subgoal, state: State, space: StateSpace, root: Subgoal,
            made: dict[Subgoal, Subgoal]) -> Subgoal:
    """The instantiated plan's copy of a stored subgoal: the same conditions, its difference
    read from `state`, where the copy is first needed (where means-ends analysis opens it)."""
    copy = made.get(subgoal)
    if copy is None:
        if subgoal.parent is None:
            copy = root
        else:
            d = subgoal.difference
            copy = Subgoal(subgoal.conditions, subgoal.enables,
                           Difference(d.variable, state[space.index(d.variable)], d.target),
                           _rebase(subgoal.parent, state, space, root, made))
        made[subgoal] = copy
    return copy


class PlanLibrary:
    """Plans that achieved their goal, as skeletons keyed by goal and abstracted start.

    Parameters
    ----------
    max_predictions : int
        Bound on the `table.predict` calls of one `lookup`, over every skeleton it tries.

    Counters: `stores` (skeletons kept), `lookups`, `hits` (lookups answered by a plan: reuse)
    and `rejections` (skeletons whose key matched but whose instantiation failed).
    """

    def __init__(self, *, max_predictions: int = 10_000):
        if isinstance(max_predictions, bool) or not isinstance(max_predictions, int) \
                or max_predictions < 1:
            raise SpecError(f"PlanLibrary max_predictions must be an integer >= 1, got "
                            f"{max_predictions!r}")
        self.max_predictions = max_predictions
        self._shelves: dict[tuple[tuple[str, ...], _GoalKey], list[_Shelf]] = {}
        self.stores = self.lookups = self.hits = self.rejections = 0

    def store(self, plan: Plan) -> bool:
        """Keep `plan`, which achieved its goal (`plan.start` and `plan.goal` make the key).

        False when there is nothing new to keep: the plan has no steps, or its skeleton is
        kept already. A later skeleton with the same key is tried before the earlier ones,
        since it was made with the later table.
        """
        if not plan.steps:
            return False
        skeleton = Skeleton.from_plan(plan)
        shelves = self._shelves.setdefault((tuple(plan.space.names), skeleton.goal), [])
        shelf = next((s for s in shelves if s.conditions == skeleton.conditions), None)
        if shelf is None:
            shelf = _Shelf(plan.space, skeleton.goal, skeleton.conditions)
            shelves.append(shelf)
            shelves.sort(key=lambda s: -len(s.conditions))  # stable: ties keep their age
        kept = shelf.skeletons.setdefault(skeleton.start, [])
        if skeleton in kept:
            return False
        kept.insert(0, skeleton)
        self.stores += 1
        return True

    def lookup(self, state: Sequence[float], goal: Mapping[str, float],
               table: DifferenceTable) -> Plan | None:
        """A plan from `state` to `goal` made from a kept skeleton and verified in `table`'s
        model, or None if no kept skeleton applies."""
        self.lookups += 1
        state = tuple(state)
        budget = [self.max_predictions]
        root = Subgoal(tuple(Precondition(n, "==", v) for n, v in goal.items()))
        for shelf in self._shelves.get((tuple(table.space.names), _goal_key(goal)), ()):
            for skeleton in shelf.skeletons.get(_place(state, shelf.tests), ()):
                steps = shelf.instantiate(skeleton, state, table, root, budget)
                if steps is not None:
                    self.hits += 1
                    return Plan(table.space, state, goal, steps, method="library",
                                expansions=self.max_predictions - budget[0])
                self.rejections += 1
                if budget[0] <= 0:
                    return None
        return None

    def __len__(self) -> int:
        """The number of skeletons kept."""
        return sum(len(kept) for shelves in self._shelves.values() for shelf in shelves
                   for kept in shelf.skeletons.values())

    def __iter__(self) -> Iterator[Skeleton]:
        """The kept skeletons, in lookup order within each goal."""
        for shelves in self._shelves.values():
            for shelf in shelves:
                for kept in shelf.skeletons.values():
                    yield from kept

    def __repr__(self) -> str:
        return f"PlanLibrary(max_predictions={self.max_predictions})"
