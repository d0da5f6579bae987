"""`HierarchicalPlanner`: means-ends planning over the same activity hierarchy the learners use.

A declared activity is a planning operator whose **effects are its goal**: `Reach` sets
`distance` to 0, `Arm(height=0)` sets `arm_height` to 0, a `Delta(+1)` activity adds 1 to its
variable, each goal resolved when the operator is invoked, exactly as the executors resolve it
(`compile_goal` / `resolve_goal`, bindings through `Binding.params_for`).

**Goals are not all an operator does.** The goal is what an activity is *for*; what it does on
the way is up to the world: the arm-1 that completes the grip configuration also grips, and
`Arm(height=Maximize)` lifts the block once it is gripped. Obtain's goal (gripping, block
elevation) is reached only through such side effects, so a planner that took the goals for the
whole story would find no operator for either. So every abstract step is **refined** before it
is used: the child's goal is planned from the predicted state, recursively down to the
effectors (`MeansEnds` over the table, restricted to the activity's own effectors), and the
refined plan's predicted final state is the step's outcome. The side effects the table knows
about are thereby predicted, and an abstract plan is one its effectors carry out, as far as
the table can tell (the tests replay the flattened plans in the world).

**Search.** At each level, best-first (A*) over the activity's operators: an operator applied
in a state is its refinement from there; its cost is the refinement's primitive steps, and the
heuristic is the table's means-ends estimate of the primitive steps to the activity's goal
(`MeansEnds._estimate`). Abstract plans are thereby ranked by the length of the primitive plan
they stand for. An operator whose refinement fails from a state is not applicable there; if no
sequence reaches the activity's goal, `PlanningError` names the activity, the difference left
at the closest state, and why its operators failed. One budget of `max_expansions` abstract
expansions bounds a whole `plan` call (each refinement at the bottom is bounded by `MeansEnds`),
so it returns or raises in bounded time.

The result is a `HierarchicalPlan`, a tree of activities whose leaves are primitive `Plan`s; it
flattens to one `Plan` of effector steps whose justification runs up through the hierarchy.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import math
from typing import Mapping, Sequence

from hierarl.activities.activity import Activity
from hierarl.activities.activity import Binding, compile_goal, resolve_goal
from hierarl.activities.hierarchy import Hierarchy, as_binding
from hierarl.errors import HierarchyError, PlanningError
from hierarl.planner.conditions import Precondition, _gap
from hierarl.planner.means_ends import MeansEnds
from hierarl.planner.plan import Difference, Plan, PlanStep, Subgoal, _fmt
from hierarl.planner.table import DifferenceTable
from hierarl.state import StateSpace
from hierarl.worlds.base import Effector, State

__all__ = ["HierarchicalPlanner", "HierarchicalPlan"]


def _goal_text(goal: Mapping[str, float]) -> str:
    return ", ".join(f"{n} = {_fmt(v)}" for n, v in goal.items())


class HierarchicalPlan:
    """An activity's plan: its goal as resolved at `start`, and how it is reached.

    `refinement` is the list of abstract steps (the plans of the child activities invoked, in
    order) or, for an activity over effectors, the primitive `Plan`. `operator` is how the
    parent invoked the activity (`"Arm(height=0)"`; the activity's name at the root);
    `expansions` is the work of this node's own search. `len()` counts primitive steps.
    """

    def __init__(self, space: StateSpace, activity: str, operator: str, start: Sequence[float],
                 goal: Mapping[str, float],
                 refinement: "Sequence[HierarchicalPlan] | Plan", *, expansions: int = 0):
        self.space = space
        self.activity, self.operator = activity, operator
        self.start: State = tuple(start)
        self.goal = dict(goal)
        self.refinement = refinement if isinstance(refinement, Plan) else list(refinement)
        self.expansions = expansions
        self._length = (len(refinement) if isinstance(refinement, Plan)
                        else sum(len(step) for step in self.refinement))

    @property
    def primitive(self) -> bool:
        """True when this activity's steps are effectors (its refinement is a `Plan`)."""
        return isinstance(self.refinement, Plan)

    @property
    def steps(self) -> "list[HierarchicalPlan]":
        """The abstract steps (empty for a primitive node)."""
        return [] if self.primitive else self.refinement

    @property
    def operators(self) -> list[str]:
        """The operators one level down: the abstract steps' names, or the effectors."""
        if self.primitive:
            return self.refinement.operators
        return [step.operator for step in self.refinement]

    @property
    def final(self) -> State:
        """The state the plan is predicted to end in (side effects included)."""
        if self.primitive:
            return self.refinement.final
        return self.refinement[-1].final if self.refinement else self.start

    @property
    def total_expansions(self) -> int:
        """The work of the whole tree: abstract expansions and the leaves' predictions."""
        return self.expansions + sum(step.total_expansions for step in self.steps)

    def __len__(self) -> int:
        return self._length

    # -- flattening ---------------------------------------------------------------------
    def flatten(self) -> Plan:
        """The effector steps, in order, as one `Plan` (method `"hierarchical"`).

        Each step keeps the difference it reduces in its leaf activity, and the subgoal it
        serves is re-rooted under the chain of activities that invoked it ("for
        Arm(height=0) (to reduce gripping -1 -> 1): achieve arm_height == 0"), so
        `Plan.explain()` shows the whole hierarchy and execution monitoring can use the
        predicted states as they are.
        """
        steps: list[PlanStep] = []
        self._collect(Subgoal(self._conditions()), steps)
        return Plan(self.space, self.start, self.goal, steps, method="hierarchical",
                    expansions=self.total_expansions)

    def _conditions(self) -> tuple[Precondition, ...]:
        return tuple(Precondition(n, "==", v) for n, v in self.goal.items())

    def _collect(self, serves: Subgoal, out: list[PlanStep]) -> None:
        if self.primitive:
            memo: dict[int, Subgoal] = {}
            out.extend(dataclasses.replace(step, serves=_reroot(step.serves, serves, memo))
                       for step in self.refinement)
            return
        for step in self.refinement:
            step._collect(Subgoal(step._conditions(), enables=step.operator,
                                  difference=self._served_by(step), parent=serves), out)

    def _served_by(self, step: "HierarchicalPlan") -> Difference:
        """The difference of this goal that `step` reduces, else the first one still unmet
        when it starts (a step that only enables later ones, like Reach for Obtain)."""
        pairs = [(n, v, self.space.index(n)) for n, v in self.goal.items()]
        reduced = [p for p in pairs if abs(step.final[p[2]] - p[1]) < abs(step.start[p[2]] - p[1])]
        unmet = [p for p in pairs if step.start[p[2]] != p[1]]
        name, value, i = (reduced or unmet)[0]
        return Difference(name, step.start[i], Precondition(name, "==", value))

    # -- explaining ---------------------------------------------------------------------
    def explain(self) -> str:
        """The activity tree, one line per abstract step with its goal, the primitive steps it
        covers and its side effects; consecutive identical leaf steps print as one line:

            Reach -> distance = 0 (steps 1-5)
              distance-1 x5 -> distance = 0: loc+1 each (steps 1-5)
        """
        start = ", ".join(f"{n}={_fmt(v)}" for n, v in self.space.as_dict(self.start).items())
        lines = [f"hierarchical plan of {len(self)} steps for {self.activity}: "
                 f"{_goal_text(self.goal)}", f"from {start}"]
        if not len(self):
            return "\n".join(lines + ["  (the goal already holds)"])
        lines.append(f"  {self.operator} -> {_goal_text(self.goal)} ({_span(0, len(self))})")
        self._render_steps(0, 2, lines)
        return "\n".join(lines)

    def _render_steps(self, first: int, depth: int, lines: list[str]) -> None:
        """One line per abstract step (a run of identical primitive steps on one line), each
        followed by its own steps; primitive step numbers start after `first`."""
        runs: list[list[HierarchicalPlan]] = []
        for step in self.steps:
            last = runs[-1][-1] if runs else None
            if (last is not None and step.primitive and last.primitive
                    and step.operator == last.operator and step.operators == last.operators):
                runs[-1].append(step)
            else:
                runs.append([step])
        for run in runs:
            head, end = run[0], run[-1]
            count = sum(len(node) for node in run)
            changed = [f"{v.name} {_fmt(a)} -> {_fmt(b)}" for v, a, b in
                       zip(self.space, head.start, end.final) if a != b and v.name not in end.goal]
            also = f", also {', '.join(changed)}" if changed else ""
            times = f" x{len(run)}" if len(run) > 1 else ""
            text = "  " * depth + f"{head.operator}{times} -> {_goal_text(end.goal)}"
            if head.primitive:
                each = " each" if len(run) > 1 else ""
                lines.append(f"{text}: {_runs(head.operators)}{each} ({_span(first, count)}){also}")
            else:
                lines.append(f"{text} ({_span(first, count)}){also}")
                head._render_steps(first, depth + 1, lines)
            first += count

    def __repr__(self) -> str:
        return (f"HierarchicalPlan(space, {self.activity!r}, {self.operator!r}, "
                f"start={self.start!r}, goal={self.goal!r}, "
                f"refinement=[{', '.join(repr(op) for op in self.operators)}])")


def _reroot(node: Subgoal, root: Subgoal, memo: dict[int, Subgoal]) -> Subgoal:
    """`node`'s chain of subgoals with its root replaced by `root` (shared parents once)."""
    if node.parent is None:
        return root
    if id(node) not in memo:
        memo[id(node)] = dataclasses.replace(node, parent=_reroot(node.parent, root, memo))
    return memo[id(node)]


def _span(first: int, count: int) -> str:
    return f"step {first + 1}" if count == 1 else f"steps {first + 1}-{first + count}"


def _runs(operators: Sequence[str]) -> str:
    """`["arm-1", "arm-1", "loc+1"]` as `"arm-1 x2, loc+1"`."""
    out = []
    for op, group in itertools.groupby(operators):
        n = len(list(group))
        out.append(op if n == 1 else f"{op} x{n}")
    return ", ".join(out)


def _reduces(effect: Mapping[str, float], goal: Mapping[str, float], state: State,
             space: StateSpace) -> bool:
    """Whether setting the variables of `effect` at `state` brings one of `goal` closer."""
    return any(name in goal
               and abs(value - goal[name]) < abs(state[space.index(name)] - goal[name])
               for name, value in effect.items())


class _Level:
    """An activity compiled for planning: its goal rules and its operators, either effector
    names or (binding, child level) pairs."""

    def __init__(self, activity: Activity, space: StateSpace):
        self.name = activity.name
        self.names = tuple(activity.goal)
        self.rules = compile_goal(activity, space)
        ops = [as_binding(op, activity.name) for op in activity.operators]
        self.effectors = tuple(dict.fromkeys(op.name for op in ops if isinstance(op, Effector)))
        self.children: list[tuple[Binding, _Level]] = []
        if self.effectors and not all(isinstance(op, Effector) for op in ops):
            raise HierarchyError(
                f"activity {self.name!r} mixes effectors and activities as operators; "
                f"hierarchical planning refines an activity either into effector steps "
                f"(means-ends) or into activities, so give it one kind")

    def goal(self, state: State, params: dict) -> dict[str, float]:
        """The goal of this activity invoked at `state` with `params`, as {variable: value}."""
        return dict(zip(self.names, resolve_goal(self.rules, state, params)))


class _Exhausted(Exception):
    """The plan call used up its budget of abstract expansions (in the named activity)."""


class HierarchicalPlanner:
    """Plans the root activity's goal over the hierarchy's activities, refining to effectors.

    Parameters
    ----------
    hierarchy : Hierarchy
        The activities; each must have only effectors or only activities as operators.
    table : DifferenceTable
        The model of the effectors (declared, derived or learned); it may change between calls.
    max_expansions : int
        Abstract states expanded over one `plan` call, all levels together; also the bound of
        every primitive refinement (`MeansEnds`).
    """

    def __init__(self, hierarchy: Hierarchy, table: DifferenceTable, *,
                 max_expansions: int = 20_000):
        self.hierarchy, self.table = hierarchy, table
        self._means_ends = MeansEnds(table, max_expansions=max_expansions)
        self.max_expansions = max_expansions
        if table.space.names != hierarchy.world.space.names:
            raise HierarchyError(
                f"the difference table is over {table.space.names}, the hierarchy's world "
                f"{hierarchy.world.name} over {hierarchy.world.space.names}")
        space = table.space
        self._levels = {name: _Level(act, space) for name, act in hierarchy.activities.items()}
        for name, act in hierarchy.activities.items():
            level = self._levels[name]
            missing = [e for e in level.effectors if e not in table.operators]
            if missing:
                raise HierarchyError(
                    f"activity {name!r} uses effector(s) {missing} that the difference table "
                    f"has no entry for; its operators are {list(table.operators)}")
            if not level.effectors:
                level.children = [
                    (op, self._levels[op.activity.name])
                    for op in (as_binding(o, name) for o in act.operators)]
        self._root = self._levels[hierarchy.root.name]
        self._restricted: dict[tuple[str, ...], tuple[int, MeansEnds]] = {}

    def __repr__(self) -> str:
        return (f"HierarchicalPlanner({self.hierarchy!r}, {self.table!r}, "
                f"max_expansions={self.max_expansions})")

    def plan(self, state: Sequence[float], goal: Mapping[str, float] | None = None
             ) -> HierarchicalPlan:
        """A plan of the root activity from `state`: for its own goal, resolved there, or for
        `goal` over the root's operators (a changed goal needs nothing redeclared)."""
        state = tuple(state)
        root = self._root
        goal = dict(goal) if goal is not None else root.goal(state, {})
        self._means_ends._sync()  # the heuristic reads the table's routes
        budget = [self.max_expansions]
        try:
            return self._refine(root, root.name, state, {}, goal, budget)
        except _Exhausted as stop:
            raise PlanningError(
                f"no plan for activity {root.name!r} ({_goal_text(goal)}): the search bound "
                f"max_expansions={self.max_expansions} ran out while planning activity "
                f"{stop.args[0]!r}", goal=goal) from None

    def _refine(self, level: _Level, label: str, state: State, params: dict,
                goal: Mapping[str, float], budget: list[int]) -> HierarchicalPlan:
        """The plan of `level` invoked as `label` at `state`; `PlanningError` naming the
        activity if there is none."""
        if not level.effectors:
            return self._search(level, label, state, params, goal, budget)
        try:
            plan = self._leaf(level.effectors).plan(state, goal)
        except PlanningError as error:
            raise PlanningError(f"activity {level.name!r} cannot reach its goal "
                                f"{_goal_text(goal)}: {error}", goal=goal,
                                difference=error.difference) from error
        return HierarchicalPlan(self.table.space, level.name, label, state, goal, plan,
                                expansions=plan.expansions)

    def _leaf(self, operators: tuple[str, ...]) -> MeansEnds:
        """Means-ends over the table's entries for `operators` only (an activity plans with its
        own effectors), re-taken whenever the table has changed."""
        if set(operators) == set(self.table.operators):
            return self._means_ends
        version = self.table.version
        cached = self._restricted.get(operators)
        if cached is None or cached[0] != version:
            sub = DifferenceTable(self.table.space, operators,
                                  {op: self.table.effects(op) for op in operators})
            cached = self._restricted[operators] = (
                version, MeansEnds(sub, max_expansions=self.max_expansions))
        return cached[1]

    def _search(self, level: _Level, label: str, start: State, params: dict,
                goal: Mapping[str, float], budget: list[int]) -> HierarchicalPlan:
        """A* over `level`'s operators, each applied as its refinement; cost in primitive
        steps, heuristic the table's means-ends estimate for `goal`.

        Successors are evaluated lazily: expanding a state queues one entry per operator at
        the state's own f (a lower bound on its successors' f where the estimate is
        consistent, so A* stays optimal there), and an operator is refined only when its entry
        comes first. Among equal f, states come before operators and *relevant* operators
        (whose goal, as an effect, reduces a difference of `goal`: means-ends selection)
        before the others, so a search that goes straight refines about one operator a step.
        """
        estimator = self._means_ends
        targets = estimator._targets(start, goal)
        h0 = estimator._estimate(start, targets)[0]
        tie = itertools.count()
        # (f, 0 for a state or a relevant operator else 1, h, tie, state, operator or None)
        frontier: list = [(h0, 0, h0, next(tie), start, None)]
        cost = {start: 0}
        parent: dict[State, tuple[State, HierarchicalPlan]] = {}
        closed: set[State] = set()
        failures: dict[str, PlanningError] = {}
        best = (h0, start)
        expansions = 0
        while frontier:
            f, _, h, _, s, pending = heapq.heappop(frontier)
            if pending is not None:
                op, child, child_params, child_goal = pending
                try:
                    step = self._refine(child, op.name, s, child_params, child_goal, budget)
                except PlanningError as error:  # not applicable here
                    failures.setdefault(op.name, error)
                    continue
                nxt, g = step.final, cost[s] + len(step)
                if not len(step) or nxt in closed or g >= cost.get(nxt, math.inf):
                    continue
                hn = estimator._estimate(nxt, targets)[0]
                if hn < math.inf:
                    cost[nxt], parent[nxt] = g, (s, step)
                    heapq.heappush(frontier, (g + hn, 0, hn, next(tie), nxt, None))
                continue
            if s in closed:
                continue
            if all(_gap(s[t.index], t) == 0 for t in targets):
                steps = []
                while s in parent:
                    s, step = parent[s]
                    steps.append(step)
                return HierarchicalPlan(self.table.space, level.name, label, start, goal,
                                        steps[::-1], expansions=expansions)
            if budget[0] <= 0:
                raise _Exhausted(level.name)
            budget[0] -= 1
            closed.add(s)
            expansions += 1
            best = min(best, (h, s))
            for op, child in level.children:
                child_params = op.params_for(params)
                child_goal = child.goal(s, child_params)
                rank = 0 if _reduces(child_goal, goal, s, self.table.space) else 1
                heapq.heappush(frontier, (f, rank, h, next(tie), s,
                                          (op, child, child_params, child_goal)))
        closest = best[1]
        test = next((t for t in targets if _gap(closest[t.index], t) > 0), targets[0])
        difference = Difference(test.source.variable, closest[test.index], test.source)
        failed = "".join(f"; {name} failed: {error}" for name, error in failures.items())
        space = self.table.space
        raise PlanningError(
            f"activity {level.name!r} cannot reach its goal {_goal_text(goal)} from "
            f"{space.as_dict(start)}: no sequence of its operators "
            f"({', '.join(op.name for op, _ in level.children)}) reaches it ({expansions} "
            f"states searched); the difference {difference} could not be reduced (closest "
            f"state reached: {space.as_dict(closest)}){failed}", goal=goal,
            difference=difference)
