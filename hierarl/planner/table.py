"""`DifferenceTable`: for each operator, which variables it changes, by how much, and when.

An operator-difference table is what means-ends analysis needs, and, as Utgoff & Cohen point
out, it is an action model: `predict(state, operator)` is the planner's model of the world.

**Effects.** An `Effect` says that applying an operator changes one variable, by `delta` or to
`set_to`, whenever its `conditions` (a conjunction of `Precondition`s) hold in the pre-state. A
disjunctive condition is several effects with one outcome. Effects are per (operator, variable)
and are all conditioned on the *pre*-state, which is what makes derived effects expressible
without a second kind of rule:

* the gripper's automatic grip is a conditional effect of the step that completes the grip
  configuration (`loc+1` sets `gripping` to 1 when `distance <= 1`, `arm_height == 0`,
  `aperture == width`; likewise `arm-1` and the aperture moves that reach the width);
* "block_elevation follows arm while gripping" is an effect of the arm moves on
  `block_elevation`, `delta` +/-1 when `gripping == 1`. It is exact in every reachable state
  (while gripping, the elevation equals the arm height) but not a functional dependency on the
  post-state; a world with such a dependency off its reachable set would need one.

A move past a variable's bound clips to the bound, so "a move past a bound is a no-op" needs no
precondition, declared or learned: a transition that agrees with an effect once clipped is no
evidence against it, and induction does not count it as a failure.

**Three ways to get a table.** Declared in Python (`DifferenceTable(space, operators,
effects)`, see `domains.gripper_table`); derived from a world's `model` by probing states
(`from_model`); or learned online: `observe(pre, operator, post)` on the transitions an agent
sees. Only transitions where a variable changed make effects: each change is explained by a
declared effect that predicted it, else by a learned effect with the same outcome, else it
starts a new learned effect. A learned effect seen once could be a delta or a set-to (the
gripper's release sets the block's elevation to 0, whatever it was); it keeps both readings
until an observation contradicts one, and predicts by the delta meanwhile. Its conditions are
induced (`induction.py`) from the distinct pre-states where it occurred against those where its
operator was applied and it did not, lazily, when the table is next used. A failure that no
condition excludes becomes an exception of its state: at once in a world's table (its effectors
are deterministic), and in a table over child activities still learning (a plan-learned
activity's) once it was seen there twice in a row (`confirmations`, `_CONFIRMED`): one failure
of a child still learning is not a fact about the world.

**Reliability.** Every effect counts the applications where its conditions held
(`predicted`) and those where its outcome then happened (`observed`); `reliability` is the
Laplace estimate `(observed + 1) / (predicted + 2)`. Where several effects of one variable hold,
the most reliable predicts (declared before learned at equal reliability, order fixed when the
table's structure last changed). A declared effect that failed in a pre-state remembers that
state as an exception (the worlds are deterministic), so the same surprise never repeats; a
wrong declared entry is thereby outvoted by the learned effect that observed what happened. The
effects a learned outcome is re-induced into share its counts, so a learned effect's record
includes what its earlier conditions predicted. An effect that has failed more often than it
worked (reliability below 1/2) is *doubtful*, as of the last compilation (a version change): the
planner tries routes through it last (`MeansEnds`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any, Iterable, Literal, Mapping, Sequence

import numpy as np

from hierarl.errors import SpecError
from hierarl.planner.conditions import Precondition, _compile, _holds, _Test
from hierarl.planner.induction import INDUCERS, _incremental
from hierarl.state import StateSpace
from hierarl.worlds.base import State, World

__all__ = ["Effect", "Tally", "DifferenceTable"]


@dataclass
class Tally:
    """Applications where an effect's conditions held, and where its outcome then happened."""

    observed: int = 0
    predicted: int = 0


@dataclass(eq=False)
class Effect:
    """One entry of a difference table: `variable` changes by `delta` (or to `set_to`) when
    every condition holds in the pre-state. Conditions may be given as text,
    `"distance >= 1"`."""

    variable: str
    delta: float | None = None
    set_to: float | None = None
    conditions: tuple[Precondition, ...] = ()
    source: Literal["declared", "learned"] = "declared"
    tally: Tally = field(default_factory=Tally, repr=False)
    exceptions: set = field(default_factory=set, repr=False)

    def __post_init__(self) -> None:
        if self.delta is None and self.set_to is None:
            raise SpecError(f"effect on {self.variable!r} needs a delta or a set_to value")
        self.conditions = tuple(Precondition.parse(c) if isinstance(c, str) else c
                                for c in self.conditions)

    def outcome(self, value: float) -> float:
        """The variable's new value from `value` (before clipping to its bounds)."""
        return value + self.delta if self.delta is not None else self.set_to

    @property
    def observed(self) -> int:
        return self.tally.observed

    @property
    def predicted(self) -> int:
        return self.tally.predicted

    @property
    def reliability(self) -> float:
        return (self.tally.observed + 1) / (self.tally.predicted + 2)

    def _change(self) -> str:
        if self.delta is not None:
            return f"{self.variable} {self.delta:+g}"
        return f"{self.variable} := {self.set_to:g}"

    def __str__(self) -> str:
        when = " and ".join(map(str, self.conditions)) or "always"
        return f"{self._change()} if {when}"

    def __repr__(self) -> str:
        args = [repr(self.variable)]
        if self.delta is not None:
            args.append(f"delta={self.delta!r}")
        if self.set_to is not None:
            args.append(f"set_to={self.set_to!r}")
        if self.conditions:
            args.append(f"conditions={tuple(str(c) for c in self.conditions)!r}")
        if self.source != "declared":
            args.append(f"source={self.source!r}")
        return f"Effect({', '.join(args)})"


class _Outcome:
    """One learned effect before induction: a variable, its outcome readings and the rows of
    the operator's transition memory where it happened. Induction turns it into `Effect`s that
    share its tally."""

    __slots__ = ("index", "variable", "delta", "set_to", "support", "tally", "effects",
                 "induction")

    def __init__(self, index: int, variable: str, before: float, after: float, row: int):
        self.index, self.variable = index, variable
        self.delta: float | None = after - before
        self.set_to: float | None = after
        self.support = {row}
        self.tally = Tally()
        self.effects: list[Effect] = []
        # the rows induced so far, as of (rows, readings, the memory's replacements)
        self.induction: tuple[Any, int, tuple, int] | None = None

    def __getstate__(self) -> tuple[None, dict]:
        """The outcome without its induction memo (`_induced`: rebuilt from the memory when
        next asked), so that a pickled table holds what it learned, not what it can
        recompute."""
        return None, {name: getattr(self, name) for name in self.__slots__
                      if name != "induction" and hasattr(self, name)}

    def __setstate__(self, state: tuple[None, dict]) -> None:
        for name, value in state[1].items():
            setattr(self, name, value)
        self.induction = None

    def accepts(self, before: float, after: float) -> bool:
        return ((self.delta is not None and before + self.delta == after)
                or (self.set_to is not None and self.set_to == after))

    def add(self, row: int, before: float, after: float) -> bool:
        """Count `row` as a success; True when that contradicted (dropped) a reading."""
        self.support.add(row)
        narrowed = False
        if self.delta is not None and before + self.delta != after:
            self.delta, narrowed = None, True
        if self.set_to is not None and self.set_to != after:
            self.set_to, narrowed = None, True
        return narrowed


class _Transitions:
    """The distinct pre-states one operator was applied in, each with its latest post-state
    and how many times in a row that post-state was seen there, and both as growing arrays
    for induction (row r of `array()` and `post_array()`). `replaced` counts the rows whose
    post-state changed: what induction learned from a row before may then be wrong."""

    replaced = 0  # (a class default: a table pickled before the count has none)

    def __init__(self, width: int, confirmations: int):
        self.confirmations = confirmations
        self.rows: dict[State, int] = {}
        self.pres: list[State] = []
        self.posts: list[State] = []
        self.repeats: list[int] = []
        self._array = np.empty((64, width))
        self._posts = np.empty((64, width))

    def record(self, pre: State, post: State) -> tuple[int, str | None]:
        """(row, what it taught): "new" (a pre-state not seen before), "replaced" (a
        different post-state than last time), "confirmed" (the same post-state for the
        `confirmations`-th time in a row), or None (nothing new)."""
        row = self.rows.get(pre)
        if row is None:
            row = self.rows[pre] = len(self.pres)
            self.pres.append(pre)
            self.posts.append(post)
            self.repeats.append(1)
            if row == len(self._array):
                self._array = np.concatenate([self._array, np.empty_like(self._array)])
                self._posts = np.concatenate([self._posts, np.empty_like(self._posts)])
            self._array[row], self._posts[row] = pre, post
            return row, "new"
        if self.posts[row] == post:
            self.repeats[row] += 1
            return row, "confirmed" if self.repeats[row] == self.confirmations else None
        self.posts[row], self.repeats[row] = post, 1
        self._posts[row] = post
        self.replaced += 1
        return row, "replaced"

    def array(self) -> np.ndarray:
        return self._array[:len(self.pres)]

    def post_array(self) -> np.ndarray:
        return self._posts[:len(self.pres)]


_CONFIRMED = 2
"""The applications in a row with the same failure that make it an exception of its state in a
table over child activities still learning (`PlannedActivity`'s; `DifferenceTable.confirmations`,
which is 1 for a world's table: deterministic effectors, where one failure is a fact). After
one, the effect still predicts there: a child activity still learning fails once where its
operator works (Arm's `arm_height+1` child ran out of patience once at height 18 with the
block held), and a planner that believed the exception would never apply the operator in that
state again, so nothing would refute it. There it planned around it, opening the gripper (which dropped the block) before the last two rises, in every lift
after that, and Obtain's Q-learner never saw Arm lift the block again: 872 of the last 872
trials failed. A second failure in a row confirms it (a success in between starts the count
again). Not in a world's table: there waiting for the second failure of every changed state
cost the learned-table planner 4,512 steps on one of three seeds after the block narrowed to
width 3 (it planned each old grip twice, ran out of plans and explored four trials), against
15 with one failure (`hierarl compare`, adaptation "world: block width 3")."""

_FEW = 8
"""New rows up to which `_induced` tests them one by one in Python rather than as arrays (an
array operation costs microseconds whatever its length; most inductions see one new row)."""

_Rule = tuple[tuple[_Test, ...], "float | None", "float | None", set, Effect]
"""An effect compiled for prediction: tests, delta, set_to, exceptions, the effect."""


def _clip(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


class DifferenceTable:
    """An operator-difference table over one state space.

    Parameters
    ----------
    space : StateSpace
    operators : sequence of str
        The operators' names (a world's effector names).
    effects : mapping of operator name to a sequence of `Effect`, optional
        The declared entries; empty for a table that is to be learned.
    preconditions : "intersection" or "tree"
        How learned effects' preconditions are induced (`induction.py`).
    confirmations : int
        How many applications in a row with the same failure make it an exception of its
        state: 1 for a world's effectors (deterministic), `_CONFIRMED` for operators that
        are child activities still learning (it says why).
    """

    def __init__(self, space: StateSpace, operators: Sequence[str],
                 effects: Mapping[str, Sequence[Effect]] | None = None, *,
                 preconditions: Literal["intersection", "tree"] = "intersection",
                 confirmations: int = 1):
        if preconditions not in INDUCERS:
            raise SpecError(f"preconditions={preconditions!r} is unknown; valid methods are "
                            f"{sorted(INDUCERS)}")
        self.space = space
        self.operators = tuple(operators)
        if (isinstance(confirmations, bool) or not isinstance(confirmations, int)
                or confirmations < 1):
            raise SpecError(f"confirmations must be an integer >= 1, got {confirmations!r}")
        self.preconditions, self.confirmations = preconditions, confirmations
        self._declared: dict[str, list[Effect]] = {op: [] for op in self.operators}
        self._outcomes: dict[str, list[_Outcome]] = {op: [] for op in self.operators}
        self._memory = {op: _Transitions(len(space), confirmations) for op in self.operators}
        self._tests: dict[Effect, tuple[_Test, ...]] = {}
        for op, entries in (effects or {}).items():
            self._check_operator(op)
            for effect in entries:
                if effect.variable not in space:
                    raise SpecError(f"effect of {op!r} on {effect.variable!r}: no such state "
                                    f"variable; valid variables are {space.names}")
                self._tests[effect] = _compile(space, effect.conditions)
                self._declared[op].append(effect)
        self._dirty: set[str] = set()
        self._version = 0
        self._compiled_version = -1
        self._rules: dict[str, list[tuple[int, float, float, tuple[_Rule, ...]]]] = {}
        self._steps: list[tuple[float, float]] = []
        self._doubtful: set[Effect] = set()

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_model(cls, world: World, states: Iterable[Sequence[float]] | None = None, *,
                   preconditions: Literal["intersection", "tree"] = "intersection"
                   ) -> "DifferenceTable":
        """The table induced from `world.model` applied to `states` with every effector.

        `states=None` probes every state reachable from the world's `start_states()`.
        """
        table = cls(world.space, [e.name for e in world.effectors], preconditions=preconditions)
        if states is None:
            starts = world.start_states()
            if starts is None:
                raise SpecError(f"{world.name} does not enumerate its start states; pass the "
                                f"states to probe")
            states = _reachable(world, starts)
        for state in states:
            state = tuple(state)
            for e in world.effectors:
                table.observe(state, e.name, world.model(state, e.index))
        return table

    # -- learning -----------------------------------------------------------------------
    def observe(self, pre: Sequence[float], operator: str, post: Sequence[float]) -> None:
        """Learn from one transition: reliability counts, effects, exceptions."""
        pre, post = tuple(pre), tuple(post)
        self._check_operator(operator)
        if self._compiled_version != self._version:
            self._compile()  # without inducing: counts are against the table as it stood
        self._count(pre, operator, post)
        row, taught = self._memory[operator].record(pre, post)
        if taught is None:
            return
        if taught == "replaced":  # the world is not deterministic here: forget what it taught
            for outcome in self._outcomes[operator]:
                outcome.support.discard(row)
        if taught != "confirmed":  # a confirmation changes no effect, only what is excepted
            for i, (before, after) in enumerate(zip(pre, post)):
                if before != after:
                    self._explain(operator, i, pre, row, after)
            self._except_declared(operator, pre, post)
        if self._outcomes[operator]:
            self._dirty.add(operator)

    def _count(self, pre: State, operator: str, post: State) -> None:
        for i, low, high, rules in self._rules[operator]:
            for tests, delta, set_to, exceptions, effect in rules:
                if _holds(pre, tests) and not (exceptions and pre in exceptions):
                    effect.tally.predicted += 1
                    y = pre[i] + delta if delta is not None else set_to
                    effect.tally.observed += _clip(y, low, high) == post[i]

    def _explain(self, operator: str, i: int, pre: State, row: int, after: float) -> None:
        """Attribute the change of variable `i` to an effect, learning one if none fits."""
        var = self.space.variables[i]
        before = pre[i]
        for effect in self._declared[operator]:
            if (effect.variable == var.name and _holds(pre, self._tests[effect])
                    and pre not in effect.exceptions
                    and _clip(effect.outcome(before), var.low, var.high) == after):
                return
        for outcome in self._outcomes[operator]:
            if outcome.index == i and outcome.accepts(before, after):
                if outcome.add(row, before, after):
                    self._version += 1
                return
        self._outcomes[operator].append(_Outcome(i, var.name, before, after, row))
        self._version += 1

    def _except_declared(self, operator: str, pre: State, post: State) -> None:
        for effect in self._declared[operator]:
            i = self.space.index(effect.variable)
            var = self.space.variables[i]
            if (_holds(pre, self._tests[effect]) and pre not in effect.exceptions
                    and _clip(effect.outcome(pre[i]), var.low, var.high) != post[i]):
                effect.exceptions.add(pre)
                self._version += 1

    def _induce(self) -> None:
        """Re-induce the conditions of the learned effects of every operator seen since."""
        for operator in sorted(self._dirty):
            memory = self._memory[operator]
            for outcome in self._outcomes[operator]:
                conjunctions, residue = self._induced(outcome, memory)
                exceptions = {memory.pres[r] for r in residue.tolist()
                              if memory.repeats[r] >= self.confirmations}
                old = [(e.conditions, e.delta, e.set_to, e.exceptions) for e in outcome.effects]
                new = [(c, outcome.delta, outcome.set_to, exceptions) for c in conjunctions]
                if old == new:
                    continue
                for effect in outcome.effects:
                    del self._tests[effect]
                outcome.effects = [Effect(outcome.variable, outcome.delta, outcome.set_to, c,
                                          "learned", outcome.tally, set(exceptions))
                                   for c in conjunctions]
                for effect in outcome.effects:
                    self._tests[effect] = _compile(self.space, effect.conditions)
                self._version += 1
        self._dirty.clear()

    def _induced(self, outcome: _Outcome, memory: _Transitions) -> tuple[list, np.ndarray]:
        """The induced conditions of `outcome` over the operator's memory, and the rows of the
        failures they leave over (`induction.py`). The rows induced before are not looked at
        again (`_incremental`: the induction over the new rows only) while what they taught
        stands: a row's success, its post-state and so whether it agrees with the outcome's
        readings change only when its post-state is replaced or a reading is dropped, and then
        every row is induced afresh."""
        states, posts = memory.array(), memory.post_array()
        readings = (outcome.delta, outcome.set_to)
        done = getattr(outcome, "induction", None)  # none in a table pickled before it
        if done is None or done[2] != readings or done[3] != memory.replaced:
            done = (_incremental(self.preconditions, self.space), 0)
        inducer, start = done[0], done[1]
        support = outcome.support
        if len(states) - start > _FEW:
            success = np.fromiter((r in support for r in range(start, len(states))), bool,
                                  len(states) - start)
            failed = ~success & ~self._consistent(outcome, states[start:], posts[start:])
            inducer.add(states[start:][success], states[start:][failed],
                        np.flatnonzero(failed) + start)
        elif start < len(states):  # most inductions: a row or two, tested one by one
            i = outcome.index
            success = [r for r in range(start, len(states)) if r in support]
            fails = [r for r in range(start, len(states)) if r not in support
                     and not self._agrees(outcome, memory.pres[r][i], memory.posts[r][i])]
            if success or fails:
                inducer.add(states[success], states[fails], np.array(fails, dtype=np.intp))
        outcome.induction = (inducer, len(states), readings, memory.replaced)
        return inducer.result()

    def _agrees(self, outcome: _Outcome, before: float, after: float) -> bool:
        """`_consistent` of one row: its variable went from `before` to `after`."""
        var = self.space.variables[outcome.index]
        return ((outcome.delta is not None
                 and _clip(before + outcome.delta, var.low, var.high) == after)
                or (outcome.set_to is not None
                    and _clip(outcome.set_to, var.low, var.high) == after))

    def _consistent(self, outcome: _Outcome, pres: np.ndarray, posts: np.ndarray) -> np.ndarray:
        """For every row of the operator's memory (`pres`, `posts`), whether its transition
        agrees with `outcome` although the variable did not change: the outcome, clipped to the
        variable's bounds, is the value it kept (a move past a bound, a set-to of the value it
        had); one array operation, since induction asks it of every row for every outcome
        (row by row it was 90 % of a plan-learned agent's time on the fetch world). Such a row
        is no evidence against the effect, so it must not be a failure that induction
        excludes: were it one, the one
        state where `arm+1` met the top would make a face of the successes' box a
        precondition (`aperture == 10` if every rise so far was with an open gripper), and a
        planner that trusts it opens the gripper before every rise, which only ever confirms
        it."""
        var = self.space.variables[outcome.index]
        before, after = pres[:, outcome.index], posts[:, outcome.index]
        agrees = np.zeros(len(before), dtype=bool)
        if outcome.delta is not None:
            agrees |= np.clip(before + outcome.delta, var.low, var.high) == after
        if outcome.set_to is not None:
            agrees |= np.clip(outcome.set_to, var.low, var.high) == after
        return agrees

    # -- use ----------------------------------------------------------------------------
    @property
    def version(self) -> int:
        """Increases whenever an effect, a condition, a reading or an exception changes, i.e.
        whenever a prediction may have changed (a plan made before may no longer hold)."""
        self._refresh()
        return self._version

    def _refresh(self) -> None:
        """Induce what was observed since, and recompile the rules if anything changed."""
        if self._dirty:
            self._induce()
        if self._compiled_version != self._version:
            self._compile()

    def predict(self, state: Sequence[float], operator: str) -> State:
        """The state the table expects `operator` to lead to from `state` (a tuple)."""
        if self._dirty or self._compiled_version != self._version:
            self._refresh()
        if type(state) is not tuple:
            state = tuple(state)
        try:
            rules = self._rules[operator]
        except KeyError:
            self._check_operator(operator)
            raise
        out = list(state)
        for i, low, high, entries in rules:
            for tests, delta, set_to, exceptions, _ in entries:
                if _holds(state, tests) and not (exceptions and state in exceptions):
                    y = state[i] + delta if delta is not None else set_to
                    out[i] = low if y < low else high if y > high else y
                    break
        return tuple(out)

    def effects(self, operator: str) -> list[Effect]:
        """The operator's effects, declared then learned (current conditions)."""
        self._check_operator(operator)
        self._refresh()
        return self._current(operator)

    def _current(self, operator: str) -> list[Effect]:
        return self._declared[operator] + [e for o in self._outcomes[operator] for e in o.effects]

    def _rules_on(self, index: int) -> list[tuple[str, Effect, tuple[_Test, ...], bool]]:
        """(operator, effect, compiled conditions, doubtful) of every effect on variable
        `index`, in prediction order: the planner's index from differences to operators.
        `doubtful`: the effect had failed more often than it worked (reliability below 1/2)
        when the rules were last compiled. Frozen there like the prediction order, it changes
        only with `version`, so what a planner derives from it is a function of the version, as
        its memos need; every counted failure changes the version (an exception, or a learned
        effect re-induced from the new row), so it is never stale after a failure."""
        self._refresh()
        doubtful = self._doubtful
        return [(op, rule[4], rule[0], rule[4] in doubtful) for op in self.operators
                for i, _, _, rules in self._rules[op] if i == index for rule in rules]

    def step_sizes(self, variable: str) -> tuple[float, float]:
        """The largest increase and decrease of `variable` one step can make, by the table
        (a set-to counts for the most it could move the variable within its bounds)."""
        self._refresh()
        return self._steps[self.space.index(variable)]

    def _compile(self) -> None:
        self._rules, self._doubtful = {}, set()
        steps = [[0.0, 0.0] for _ in self.space]
        for op in self.operators:
            by_var: dict[int, list[Effect]] = {}
            for effect in self._current(op):
                by_var.setdefault(self.space.index(effect.variable), []).append(effect)
            compiled = []
            for i in sorted(by_var):
                var = self.space.variables[i]
                ranked = sorted(by_var[i], key=lambda e: -e.reliability)
                compiled.append((i, var.low, var.high, tuple(
                    (self._tests[e], e.delta, e.set_to, e.exceptions, e) for e in ranked)))
                for e in ranked:
                    if e.reliability < 0.5:
                        self._doubtful.add(e)
                    up, down = ((e.delta, -e.delta) if e.delta is not None
                                else (e.set_to - var.low, var.high - e.set_to))
                    steps[i][0] = max(steps[i][0], up)
                    steps[i][1] = max(steps[i][1], down)
            self._rules[op] = compiled
        self._steps = [(up, down) for up, down in steps]
        self._compiled_version = self._version

    def _check_operator(self, operator: str) -> None:
        if operator not in self._declared:
            raise SpecError(f"the difference table has no operator {operator!r}; valid "
                            f"operators are {list(self.operators)}")

    def describe(self) -> str:
        """The table as text: one line per effect, with its reliability counts."""
        lines = []
        for op in self.operators:
            lines.append(f"{op}:")
            for e in self.effects(op):
                lines.append(f"  {e}  [{e.source}, {e.observed}/{e.predicted}]")
        return "\n".join(lines)

    def __len__(self) -> int:
        """The number of effects."""
        return sum(len(self.effects(op)) for op in self.operators)

    def __repr__(self) -> str:
        return (f"DifferenceTable(space, operators={list(self.operators)!r}, "
                f"preconditions={self.preconditions!r})")


def _reachable(world: World, starts: Iterable[Sequence[float]]) -> list[State]:
    """Every state reachable from `starts` under the world's model, starts first."""
    order = list(dict.fromkeys(tuple(s) for s in starts))
    seen = set(order)
    todo = deque(order)
    while todo:
        state = todo.popleft()
        for e in world.effectors:
            nxt = world.model(state, e.index)
            if nxt not in seen:
                seen.add(nxt)
                order.append(nxt)
                todo.append(nxt)
    return order
