"""`MeansEnds`: GPS-style means-ends analysis over a difference table, inside a complete search.

**Means-ends analysis** (Newell & Simon's GPS). To achieve a set of conditions: take the
largest difference (the unmet condition that needs most steps, by the table's largest step for
its variable); choose an operator whose table entry reduces it, cheapest first (its repeats
plus the steps its unmet preconditions need), doubtful entries last (below); if its
preconditions do not hold, achieve them first, as a subgoal, recursively; then apply it while it
keeps reducing the difference. Two checks keep the recursion honest:

* loop check: a subgoal already being pursued further up is not pursued again, no plan visits a
  state twice, and goal and subgoals nest at most `max_depth` levels deep;
* clobber check: a step may not undo a condition of the current subgoal that already holds.

Every application is simulated with `table.predict`, so the plan is a sequence of predicted
states; when a route fails, its steps are taken back and the next route is tried.

**Doubtful entries last.** A route through an effect that has failed more often than it worked
(reliability below 1/2, `DifferenceTable`) is tried after every other route, whatever its cost,
and the estimate regresses through it only where nothing else reduces the difference. Cost
alone trusts an entry that is cheap because it is wrong: after the gripper's block narrows
(width 4 to 3) induction learns, besides the new grip, grips from single successes whose
conditions leave out a variable that no failure needed to exclude it ("opening from aperture 2
at the block grips", without "arm_height == 0": its three failures were excluded by the
aperture and distance faces). Such an entry is the cheapest way to `gripping` from most starts
(it saves lowering the arm); its simulated plan grips in mid-air and lifts the block short of
the goal, so means-ends analysis failed and every plan was an A* search (335 of 399 plans in
400 trials), whose plans grip correctly and so never try the wrong entry: nothing refuted it.
Its record said so: each of its 3 predictions, made under its earlier, broader conditions, had
failed (a learned effect keeps its outcome's counts across re-induction), reliability 0.2.
Tried last, it leaves the reliable routes first, and means-ends analysis plans from every start
once the table has seen the new grip (2 to 5 searches in 400 trials). Where no entry has failed
more often than it worked (the declared table in its own world) the order is cost, then table
order, as before, so those plans are unchanged. A plain expected cost (cost / reliability for
every entry that ever failed) was measured too: it also reorders near-ties among entries that
fail rarely (a learned table's grip at 27/28), which made one of 900 unchanged-world trials of
the learned-table planner two steps longer, and left 4 to 10 searches after the change.

**Backbone.** Means-ends analysis is fast and its plans explain themselves, but it is not
complete: a goal may need a difference to grow before it can shrink. So when it fails, a
best-first (A*) search over `table.predict` from the same state takes over; its heuristic is
the table's means-ends estimate (`_estimate`: the repeats of the first route for every
unmet condition plus, once per variable, the conditions those operators need, regressed the
same way). The estimate is exact on the gripper world and an upper bound on nothing in
general, so search plans are optimal only where it is admissible; the search is complete within
`max_expansions` expansions either way, which also bounds means-ends analysis (in predictions
and routes tried: a route whose preconditions recurse into subgoals that fail predicts nothing,
and on a learned table of many conditional effects those failures multiply, measured at seconds
per plan on a plan-learned activity's table before routes were charged), so `plan` always
returns or raises in bounded time.

**A goal on a derived quantity** (a rod's tip, an arm's end effector) has no difference the
table can reduce; `plan(state, goal, region)` plans by the backbone alone toward the states
where it holds, under an admissible bound from the table (`region.py` says why), so those plans
are optimal under the table.

**Memos.** A plan and an estimate are functions of the table as it stands (`table.version`),
the start state and the goal (whether an entry is doubtful is read as the table compiled it at
that version, never from the live counts, which successes change without a new version), so
both are remembered until the table changes: the estimate per
(goal, state), which A* asks for every state it reaches and again for the same states in the
next search, and the plan (or the `PlanningError`) per (start, goal, region). A trial agent
plans from a few recurring start states; where its table no longer fits the world (a changed
world, before the table has learned the change) means-ends analysis fails and every plan is an
A* search, so without the memos each trial paid for a whole search again. Both are caches, left
out of pickles (`hierarl._transient`), and each is emptied when it reaches `_MEMO_SIZE` entries.

**Failure.** An unreachable goal, or one the bound does not reach, raises `PlanningError`
naming the difference that could not be reduced: a goal value outside its variable's bounds; a
difference no operator in the table reduces (found before any search); or the difference left
at the closest state the search reached.
"""

from __future__ import annotations

import heapq
import itertools
import math
from typing import Callable, Mapping, NamedTuple, Sequence

from hierarl._transient import Transient
from hierarl.errors import PlanningError, SpecError
from hierarl.planner.conditions import Precondition, _compile, _gap, _holds, _Test
from hierarl.planner.plan import Difference, Plan, PlanStep, Subgoal
from hierarl.planner.region import GoalRegion
from hierarl.planner.table import DifferenceTable, Effect
from hierarl.worlds.base import State

__all__ = ["MeansEnds"]

_MEMO_SIZE = 200_000
"""Most states (or plans) one memo remembers; a memo that reaches it starts afresh."""
_GOALS = 64
"""Most goals whose estimates are remembered at once."""

_Route = tuple[bool, float, int, int, str, Effect, tuple[_Test, ...]]
"""(doubtful, cost, table order, repeats, operator, effect, its compiled preconditions)."""


class _Searched(NamedTuple):
    """What one A* run found: the path as (state, operator) pairs (None: none), the state
    closest to the goal by the heuristic, the expansions, and whether the bound ran out."""

    path: "list[tuple[State, str]] | None"
    closest: State
    expansions: int
    exhausted: bool


class _Exhausted(Exception):
    """Means-ends analysis used up its prediction budget."""


class MeansEnds(Transient):
    """A means-ends planner over `table`.

    Parameters
    ----------
    table : DifferenceTable
        The planner's model; it may change between calls (learning), never during one.
    max_expansions : int
        Bound on the work of one `plan` call: predictions and routes tried for means-ends
        analysis, then state expansions for the search.
    max_depth : int, optional
        Most levels of goal and nested subgoals (1: the goal alone; default: twice the
        number of state variables).
    search_only : bool
        Skip means-ends analysis and plan by the best-first backbone alone. Largest-difference
        -first is optimal while the differences are independent (the plain gripper); where an
        element couples them (an obstruction the arm must stay above) it may take a detour.
    """

    def __init__(self, table: DifferenceTable, *, max_expansions: int = 20_000,
                 max_depth: int | None = None, search_only: bool = False):
        for name, value in (("max_expansions", max_expansions), ("max_depth", max_depth)):
            if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                      or value < 1):
                raise SpecError(f"MeansEnds {name} must be an integer >= 1, got {value!r}")
        self.table = table
        self.max_expansions = max_expansions
        self.max_depth = max_depth if max_depth is not None else 2 * len(table.space)
        self.search_only = search_only
        self._version = -1
        self._routes: list[list[tuple[str, Effect, tuple[_Test, ...], bool]]] = []
        self._steps: list[tuple[float, float]] = []
        self._estimates: dict[tuple, dict[State, tuple]] = {}  # goal -> state -> estimate
        self._successors: dict[State, tuple[tuple[str, State], ...]] = {}
        self._plans: dict[tuple, "Plan | PlanningError"] = {}

    _transient = ("_estimates", "_successors", "_plans")

    def __repr__(self) -> str:
        return (f"MeansEnds({self.table!r}, max_expansions={self.max_expansions}, "
                f"max_depth={self.max_depth}, search_only={self.search_only})")

    # -- the public call ----------------------------------------------------------------
    def plan(self, state: Sequence[float], goal: Mapping[str, float],
             region: GoalRegion | None = None) -> Plan:
        """A plan from `state` to a state where every `goal` variable has its value, or, for
        a goal on a derived quantity, to a state of its `region` (`GoalRegion`: A* under
        the region's admissible bound, so the plan is a shortest one under the table).

        The same call at the same table version returns the same plan (the same `Plan`
        object, or raises the same `PlanningError` again): see the module's "Memos"."""
        state = tuple(state)
        self._sync()
        key = (state, tuple(goal.items()), region)
        found = self._plans.get(key)
        if found is None:
            try:
                found = (self._plan_region(state, region) if region is not None
                         else self._plan(state, goal))
            except PlanningError as error:
                found = error
            if len(self._plans) >= _MEMO_SIZE:
                self._plans.clear()
            self._plans[key] = found
        if isinstance(found, PlanningError):
            raise found.with_traceback(None)
        return found

    def _plan(self, state: State, goal: Mapping[str, float]) -> Plan:
        """`plan` toward `goal` on the table's variables: means-ends analysis, else A*."""
        targets = self._targets(state, goal)
        space = self.table.space
        root = Subgoal(tuple(t.source for t in targets))
        if all(_gap(state[t.index], t) == 0 for t in targets):
            return Plan(space, state, goal, [])
        _, blocked, _ = self._estimate(state, targets)
        if blocked is not None:
            test, serves = blocked
            raise PlanningError(
                f"no plan for goal {dict(goal)}: the difference {self._difference(state, test)} "
                f"cannot be reduced, no operator in the table {self._direction(state, test)}"
                + (f" (it is a precondition on the way to {self._difference(state, serves)})"
                   if serves is not test else ""),
                goal=goal, difference=self._difference(state, serves))
        trail: list[PlanStep] = []
        budget = [self.max_expansions]
        try:
            if not self.search_only and self._achieve(state, targets, root, (), trail, {state},
                                                      budget) is not None:
                return Plan(space, state, goal, trail, method="means-ends",
                            expansions=self.max_expansions - budget[0])
        except _Exhausted:
            pass
        return self._search(state, goal, targets, root)

    def estimate(self, state: Sequence[float], goal: Mapping[str, float],
                 region: GoalRegion | None = None) -> float:
        """The table's means-ends estimate of the steps from `state` to `goal` (the search's
        heuristic: exact on the gripper; inf where the table reduces some difference by no
        operator), or for a goal on a derived quantity the `region`'s admissible bound under
        the table (what `plan` searches with toward it). An agent that acts without a plan
        asks it whether a step made the progress the table predicts."""
        self._sync()
        state = tuple(state)
        if region is not None:
            return region.lower_bound(state, self._steps)
        return self._estimate(state, self._targets(state, goal))[0]

    def _targets(self, state: State, goal: Mapping[str, float]) -> tuple[_Test, ...]:
        space = self.table.space
        if not goal:
            raise PlanningError("the goal is empty; give at least one variable and its value, "
                                "e.g. {'gripping': 1}", goal=goal)
        for name, value in goal.items():
            if name not in space:
                raise PlanningError(f"goal variable {name!r} is not a state variable; valid "
                                    f"variables are {space.names}", goal=goal)
            var = space[name]
            if not var.low <= value <= var.high:
                diff = Difference(name, state[space.index(name)], Precondition(name, "==", value))
                raise PlanningError(
                    f"no plan for goal {dict(goal)}: the difference {diff} cannot be reduced, "
                    f"{value:g} is outside {name}'s bounds [{var.low:g}, {var.high:g}]",
                    goal=goal, difference=diff)
        return _compile(space, [Precondition(n, "==", v) for n, v in goal.items()])

    def _sync(self) -> None:
        """Re-read the table's operators per variable after it changed."""
        version = self.table.version
        if version == self._version:
            return
        space = self.table.space
        self._routes = [self.table._rules_on(i) for i in range(len(space))]
        self._steps = [self.table.step_sizes(v.name) for v in space]
        self._version = version
        self._estimates, self._successors, self._plans = {}, {}, {}

    # -- differences and their costs --------------------------------------------------------
    def _difference(self, state: State, test: _Test) -> Difference:
        return Difference(test.source.variable, state[test.index], test.source)

    def _direction(self, state: State, test: _Test) -> str:
        x, name = state[test.index], test.source.variable
        if x < test.low:
            return f"increases {name}"
        if x > test.high:
            return f"decreases {name}"
        return f"changes {name}"

    def _steps_for(self, state: State, test: _Test) -> float:
        """Fewest steps that could meet `test`, by the table's largest step (inf: none)."""
        x = state[test.index]
        gap = _gap(x, test)
        if gap == 0:
            return 0.0
        up, down = self._steps[test.index]
        step = up if x < test.low else down if x > test.high else max(up, down)
        return math.ceil(gap / step - 1e-9) if step > 0 else math.inf

    def _routes_for(self, state: State, test: _Test,
                    others: Sequence[_Test] = ()) -> list[_Route]:
        """The operators whose effects reduce the difference of `test`, cheapest first and
        those through a doubtful effect after all others (module docstring); among equally
        cheap ones, first those whose predicted step also reduces most of the `others` (GPS's
        preference for an operator that removes several differences at once: on an arm whose
        actions move every joint together it is what makes a plan the shortest)."""
        x = state[test.index]
        gap = _gap(x, test)
        var = self.table.space.variables[test.index]
        routes = []
        for order, (op, effect, tests, doubtful) in enumerate(self._routes[test.index]):
            if _gap(var.clip(effect.outcome(x)), test) >= gap:
                continue
            repeats = 1 if effect.delta is None else math.ceil(gap / abs(effect.delta) - 1e-9)
            cost = repeats + sum(self._steps_for(state, p) for p in tests)
            if cost < math.inf:
                routes.append((doubtful, cost, order, repeats, op, effect, tests))
        if others and len(routes) > 1:
            return sorted(routes, key=lambda r: (r[0], r[1],
                                                 -self._also_reduced(state, r[4], others), r[2]))
        routes.sort(key=lambda r: r[:3])
        return routes

    def _also_reduced(self, state: State, op: str, others: Sequence[_Test]) -> int:
        """How many of `others` one step of `op` brings closer, less how many it sets back."""
        nxt = self.table.predict(state, op)
        return sum((_gap(nxt[t.index], t) < g) - (_gap(nxt[t.index], t) > g)
                   for t in others for g in (_gap(state[t.index], t),))

    def _estimate(self, state: State, targets: Sequence[_Test], memo: dict | None = None
                  ) -> tuple[float, "tuple[_Test, _Test] | None", list[tuple[_Test, str, _Test]]]:
        """The means-ends estimate of the steps to meet `targets` from `state`, remembered
        until the table changes (in `memo`, `_estimates_for(targets)` if not given; the
        caller must not modify the trace).

        Returns (estimate, blocked, trace): `blocked` is (an unmet condition no operator
        reduces, the goal condition it serves) or None; `trace` lists (precondition, the
        operator that needs it, the condition that operator reduces), for justifying steps.
        """
        memo = self._estimates_for(targets) if memo is None else memo
        found = memo.get(state)
        if found is None:
            if len(memo) >= _MEMO_SIZE:
                memo.clear()
            found = memo[state] = self._regress(state, targets)
        return found

    def _estimates_for(self, targets: Sequence[_Test]) -> dict[State, tuple]:
        """The memo of `_estimate` for the goal `targets` test (a search takes it once)."""
        goal = tuple(t.source for t in targets)
        memo = self._estimates.get(goal)
        if memo is None:
            if len(self._estimates) >= _GOALS:
                self._estimates.clear()
            memo = self._estimates[goal] = {}
        return memo

    def _regress(self, state: State, targets: Sequence[_Test]
                 ) -> tuple[float, "tuple[_Test, _Test] | None", list[tuple[_Test, str, _Test]]]:
        """`_estimate` computed: the unmet conditions regressed through the cheapest
        operator of each, once per variable."""
        needed = [(t, t) for t in targets if _gap(state[t.index], t) > 0]
        claimed = {t.index for t in targets}
        trace: list[tuple[_Test, str, _Test]] = []
        total = 0.0
        while needed:
            test, serves = needed.pop()
            routes = self._routes_for(state, test)
            if not routes:
                return math.inf, (test, serves), trace
            _, _, _, repeats, op, _, tests = routes[0]
            total += repeats
            for p in tests:
                if p.index not in claimed and _gap(state[p.index], p) > 0:
                    claimed.add(p.index)
                    needed.append((p, serves))
                    trace.append((p, op, test))
        return total, None, trace

    # -- means-ends analysis ------------------------------------------------------------
    def _achieve(self, state: State, targets: tuple[_Test, ...], subgoal: Subgoal,
                 stack: tuple[frozenset, ...], trail: list[PlanStep], visited: set[State],
                 budget: list[int]) -> State | None:
        """Meet every test of `targets` from `state`, appending steps to `trail`; the state
        reached, or None (with `trail` and `visited` as they were)."""
        key = frozenset(t.source for t in targets)
        if key in stack or len(stack) >= self.max_depth:
            return None
        stack = stack + (key,)
        mark = len(trail)
        while True:
            unmet = [t for t in targets if _gap(state[t.index], t) > 0]
            if not unmet:
                return state
            unmet.sort(key=lambda t: -self._steps_for(state, t))
            for test in unmet:
                reached = self._reduce(state, test, targets, subgoal, stack, trail, visited,
                                       budget)
                if reached is not None:
                    state = reached
                    break
            else:
                _rollback(trail, visited, mark)
                return None

    def _reduce(self, state: State, test: _Test, targets: tuple[_Test, ...], subgoal: Subgoal,
                stack: tuple[frozenset, ...], trail: list[PlanStep], visited: set[State],
                budget: list[int]) -> State | None:
        """Reduce the difference of `test` by the first route that works; None if none does."""
        difference = self._difference(state, test)
        others = [t for t in targets if t is not test]
        for _, _, _, _, op, _, tests in self._routes_for(state, test, others):
            if budget[0] <= 0:
                raise _Exhausted
            budget[0] -= 1  # a route tried is work, whether or not it predicts a step
            mark = len(trail)
            s: State | None = state
            if not _holds(s, tests):
                needs = Subgoal(tuple(p.source for p in tests), enables=op,
                                difference=difference, parent=subgoal)
                s = self._achieve(s, tests, needs, stack, trail, visited, budget)
                if s is None:
                    continue
            applied = False
            while _gap(s[test.index], test) > 0 and _holds(s, tests):
                # the clobber check, at every step: a condition met on the way (by an operator
                # that moves several variables) is protected from then on, too
                protected = [p for p in others if _gap(s[p.index], p) == 0]
                if budget[0] <= 0:
                    raise _Exhausted
                budget[0] -= 1
                nxt = self.table.predict(s, op)
                if (_gap(nxt[test.index], test) >= _gap(s[test.index], test) or nxt in visited
                        or any(_gap(nxt[p.index], p) > 0 for p in protected)):
                    break
                trail.append(PlanStep(op, self._difference(s, test), subgoal, nxt))
                visited.add(nxt)
                s, applied = nxt, True
            if applied:
                return s
            _rollback(trail, visited, mark)
        return None

    # -- the complete backbone --------------------------------------------------------------
    def _astar(self, start: State, done: Callable[[State], bool],
               heuristic: Callable[[list[State]], Sequence[float]]) -> _Searched:
        """A* over `table.predict` from `start` to a state where `done` holds; `heuristic`
        estimates a list of states at once (an expansion's successors) and must be 0 wherever
        `done` holds (both of this planner's are: an estimate or bound of 0 steps), so `done`
        is asked only of states estimated at 0. The innermost loop of a search: locals, no
        helper calls beyond the remembered successors and estimates."""
        expand, pop, push, inf = self._expand, heapq.heappop, heapq.heappush, math.inf
        h0 = heuristic([start])[0]
        tie = itertools.count()
        frontier = [(h0, h0, next(tie), start)]
        cost = {start: 0}
        parent: dict[State, tuple[State, str]] = {}
        closed: set[State] = set()
        best = (h0, start)
        expansions, most = 0, self.max_expansions
        while frontier and expansions < most:
            _, h, _, s = pop(frontier)
            if s in closed:
                continue
            if h == 0 and done(s):
                path = []
                while s in parent:
                    s, op = parent[s]
                    path.append((s, op))
                return _Searched(path[::-1], best[1], expansions, False)
            closed.add(s)
            expansions += 1
            if (h, s) < best:
                best = (h, s)
            g = cost[s] + 1
            successors: dict[State, str] = {}
            for op, nxt in expand(s):
                if nxt in successors or nxt in closed or g >= cost.get(nxt, inf):
                    continue
                successors[nxt] = op
            if not successors:
                continue
            for (nxt, op), hn in zip(successors.items(), heuristic(list(successors))):
                if hn == inf:
                    continue
                cost[nxt], parent[nxt] = g, (s, op)
                push(frontier, (g + hn, hn, next(tie), nxt))
        return _Searched(None, best[1], expansions, bool(frontier))

    def _expand(self, state: State) -> tuple[tuple[str, State], ...]:
        """(operator, predicted state) for every operator in table order, remembered until
        the table changes: successive searches expand mostly the same states."""
        found = self._successors.get(state)
        if found is None:
            if len(self._successors) >= _MEMO_SIZE:
                self._successors.clear()
            predict = self.table.predict
            found = self._successors[state] = tuple((op, predict(state, op))
                                                    for op in self.table.operators)
        return found

    def _why(self, searched: _Searched) -> str:
        if searched.exhausted:
            return f"the search bound max_expansions={self.max_expansions} ran out"
        return (f"no sequence of operators in the table reaches it ({searched.expansions} "
                f"states searched)")

    def _search(self, start: State, goal: Mapping[str, float], targets: tuple[_Test, ...],
                root: Subgoal) -> Plan:
        """A* with the means-ends estimate; the plan or `PlanningError`."""
        memo = self._estimates_for(targets)
        estimate = self._estimate

        def heuristic(states: list[State]) -> list[float]:
            return [(memo.get(s) or estimate(s, targets, memo))[0] for s in states]

        searched = self._astar(start, lambda s: all(_gap(s[t.index], t) == 0 for t in targets),
                               heuristic)
        if searched.path is not None:
            return Plan(self.table.space, start, goal,
                        self._justify(searched.path, targets, root),
                        method="search", expansions=searched.expansions)
        closest = searched.closest
        left = [t for t in targets if _gap(closest[t.index], t) > 0]
        difference = self._difference(closest, left[0] if left else targets[0])
        raise PlanningError(
            f"no plan for goal {dict(goal)}: {self._why(searched)}; the difference {difference} "
            f"could not be reduced (closest state reached: "
            f"{self.table.space.as_dict(closest)})", goal=goal, difference=difference)

    def _plan_region(self, start: State, region: GoalRegion) -> Plan:
        """A* toward the states of `region` under its admissible bound (`region.py`); each
        step is justified against the goal state the plan ends in, the regression of the
        goal that the search chose."""
        space = self.table.space
        if region.holds(start):
            return Plan(space, start, region.goal, [])
        if not len(region):
            raise PlanningError(f"no plan for goal {region.goal}: no state of the world meets "
                                f"it", goal=region.goal)
        if region.lower_bound(start, self._steps) == math.inf:
            stuck = [v.name for i, (v, g, x) in enumerate(zip(space, region.states[0], start))
                     if g != x and self._steps[i][int(g < x)] == 0]
            raise PlanningError(
                f"no plan for goal {region.goal}: no goal state can be reached under the "
                f"table; no operator in it changes {stuck} the way the goal state "
                f"{space.as_dict(tuple(region.states[0]))} needs", goal=region.goal)
        searched = self._astar(start, region.holds,
                               lambda states: region.lower_bounds(states, self._steps))
        if searched.path is not None:
            final = (self.table.predict(*searched.path[-1]) if searched.path else start)
            targets = _compile(space, [Precondition(n, "==", v)
                                       for n, v in zip(space.names, final)])
            root = Subgoal(tuple(t.source for t in targets))
            return Plan(space, start, region.goal, self._justify(searched.path, targets, root),
                        method="search", expansions=searched.expansions)
        nearest = region.nearest(searched.closest, self._steps)
        raise PlanningError(
            f"no plan for goal {region.goal}: {self._why(searched)} (closest state reached: "
            f"{space.as_dict(searched.closest)}, nearest goal state to it: "
            f"{space.as_dict(nearest)})", goal=region.goal)

    def _justify(self, path: list[tuple[State, str]], targets: tuple[_Test, ...],
                 root: Subgoal) -> list[PlanStep]:
        """Label each searched step with the difference it reduces: a goal condition, else a
        precondition of the operator the estimate would use next, else the largest goal
        difference left (a detour the estimate did not foresee)."""
        steps = []
        subgoals: dict[tuple[str, frozenset], Subgoal] = {}
        for s, op in path:
            nxt = self.table.predict(s, op)
            better = [t for t in targets if _gap(nxt[t.index], t) < _gap(s[t.index], t)]
            if better:
                steps.append(PlanStep(op, self._difference(s, better[0]), root, nxt))
                continue
            trace = self._estimate(s, targets)[2]
            helped = [(p, user, reduced) for p, user, reduced in trace
                      if _gap(nxt[p.index], p) < _gap(s[p.index], p)]
            if helped:
                p, user, reduced = helped[0]
                conditions = tuple(q for q, u, _ in trace if u == user)
                key = (user, frozenset(q.source for q in conditions))
                serves = subgoals.setdefault(key, Subgoal(
                    tuple(q.source for q in conditions), enables=user,
                    difference=self._difference(s, reduced), parent=root))
                steps.append(PlanStep(op, self._difference(s, p), serves, nxt))
                continue
            left = [t for t in targets if _gap(s[t.index], t) > 0]
            steps.append(PlanStep(op, self._difference(s, max(left, key=lambda t: _gap(
                s[t.index], t))), root, nxt))
        return steps


def _rollback(trail: list[PlanStep], visited: set[State], mark: int) -> None:
    """Take back the steps after `trail[mark]` (a route that failed)."""
    for step in trail[mark:]:
        visited.discard(step.predicted)
    del trail[mark:]
