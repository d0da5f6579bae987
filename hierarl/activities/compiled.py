"""The compiled decision loop: a hierarchy of Q-learners as flat arrays, run by numba.

`PersistentExecutor` spends about 30 microseconds of CPU per decision in the Python loop, and
almost none of it in arithmetic: five to seven `predict_one` calls (one per operator),
`learn_one`'s NLMS step and ring-buffer writes, epsilon-greedy selection and the loop's own
bookkeeping are each a few Python calls on 6-9 floats (issue 15). `CompiledLoop` compiles the
executor's hierarchy once into flat tables -- per activity its operators, bindings, goal rules,
mapped-state layout and spec; per (activity, operator) its tree, laid out by
`approximators.tree_arrays.TreeArrays`, which shares each leaf's arrays with the Python tree --
and runs each trial in `_loop_kernel.run`, which is `PersistentExecutor._execute` decision for
decision without a Python call per decision.

Records are identical to the Python loop's, not close: every Q value is the same correctly
rounded sum (`math.fsum` of the products, ported), every update the same IEEE operations in
the same order, every random draw the same draw from the run's own generator (numba draws from
the generator's bit generator as numpy does; no block draws, so the stream and every
documented table stay as they are), and the split search is the Python one: when a leaf's
countdown reaches its check the kernel returns, Python runs `ObliqueLinearTree._check` on the
tree written back, and the kernel goes on. A leaf that has split is routed in compiled code
too (its hyperplanes are in the tables).

Which loop runs is the executor's `loop` (`HierarchicalQ.loop`, `run_trials(loop=...)`):
"auto" (the default) runs compiled where `unsupported` finds nothing against it and in Python
otherwise, "python" always in Python (the reference implementation), "compiled" compiled or a
`SpecError` naming what stands in the way. Compiled are: `PersistentExecutor` itself, over a
world with a compiled transition (`World.kernel`, e.g. `GripperBlock`), where every activity
is a plain `ActivityLearner` with `ObliqueLinearTree` approximators, `EpsilonGreedy`
exploration and a named reward ("distance-reduction" or "step-cost"). Anything else -- a
plan-learned activity, a shaping reward or another callable, `MemoryGuidedLearner`, another
approximator or exploration, the stepwise executor, a world without a kernel, no numba -- runs
in Python.

The Python trees are current after every trial (`TreeArrays.save_dirty`), so a checkpoint
pickles them and not these arrays (dropped from the executor's pickle, rebuilt after a load),
and code that reads a learner between trials sees what the Python loop would have left. Code
that changes a learner between trials must replace it (`adopt_learners`, `retarget`) or its
list of approximators rather than edit its trees in place: a replaced learner or list is
noticed and the tables rebuilt, an edited tree is not.
"""

from __future__ import annotations

import operator
import sys
from collections import namedtuple
from typing import TYPE_CHECKING

import numpy as np

from hierarl._numba import numba_missing, type_once
from hierarl.activities.activity import Param
from hierarl.activities.exploration import EpsilonGreedy
from hierarl.activities.learner import REWARDS, ActivityLearner
from hierarl.agent import TrialOutcome
from hierarl.errors import DivergenceError
from hierarl.state import _Bound

if TYPE_CHECKING:
    from hierarl.activities.control import PersistentExecutor
    from hierarl.worlds.base import State

__all__ = ["LOOPS", "CompiledLoop", "unsupported"]

LOOPS = ("auto", "python", "compiled")
"""The executor's `loop` choices: compiled where supported, always Python, always compiled."""

_MAX_OPERATORS = 62  # the exclusions of one state are a bit mask in an int64

Tables = namedtuple("Tables", ["caps", "act", "actf", "ops", "binds", "bind_value", "rules",
                               "rulef", "other_var", "scaling"])
"""The hierarchy, which `_loop_kernel` reads and never writes: `caps` (step and decision caps,
the root); per activity a row of `act` (ints) and `actf` (floats); per (activity, operator) a
row of `ops` (effector, child, tree) and of `binds` / `bind_value` (how the child's parameters
are bound); per (activity, goal variable) a row of `rules` / `rulef` (`compile_goal`'s rule
and the mapped state's variable); per activity its non-goal variables (`other_var`) and its
features' `scaling`. `_loop_kernel` names the columns."""

Run = namedtuple("Run", [
    "state", "root_goal", "counters", "invocations", "order", "fi", "ff", "goal",
    "param_kind", "param_value", "x", "state_before", "tried_state", "tried_mask", "past",
    "q", "q_sub", "cand", "x_next", "partials", "out", "out_value"])
"""One trial's state: the world's state, the root goal, counters, invocations (and the order
of first invocation), the frames (`fi` / `ff` rows and their goals, parameters, features and
start states), the exclusions, the learners' `q_bound` counts (`past`), scratch, results."""


def unsupported(executor: "PersistentExecutor") -> str | None:
    """Why `executor` cannot run in the compiled loop, or None where it can."""
    from hierarl.activities.control import PersistentExecutor
    from hierarl.approximators.tree import ObliqueLinearTree

    missing = numba_missing()
    if missing:
        return missing
    if type(executor) is not PersistentExecutor:
        return (f"{type(executor).__name__} is not PersistentExecutor itself (the compiled "
                f"loop is its control)")
    world = executor.world
    if world.kernel() is None:
        return (f"the {world.name} world ({type(world).__name__}) has no compiled transition "
                f"(World.kernel)")
    rewards = {REWARDS["distance-reduction"], REWARDS["step-cost"]}
    learners, trees = set(), set()
    for name, node in executor.nodes.items():
        learner = node.learner
        where = f"activity {name!r}"
        if node.control is not None:
            return f"{where} learns by {executor.learning(name)!r}, not by Q"
        if type(learner) is not ActivityLearner:
            return f"{where} has a {type(learner).__name__}, not an ActivityLearner"
        if node.reward not in rewards:
            return f"{where} has reward {node.reward!r}, not a named one ({sorted(REWARDS)})"
        explore = getattr(learner._select, "__self__", None)
        if type(explore) is not EpsilonGreedy:
            return f"{where} explores by {explore or learner._select!r}, not EpsilonGreedy"
        if len(node.ops) > _MAX_OPERATORS:
            return f"{where} has {len(node.ops)} operators, more than {_MAX_OPERATORS}"
        if len(node.mapped.goal_index) > 2 and sys.version_info >= (3, 12):
            return (f"{where} has {len(node.mapped.goal_index)} goal variables, whose distance "
                    f"Python >= 3.12 sums compensated")
        approximators = learner.approximators
        if len(approximators) != len(node.ops):
            return f"{where} has {len(approximators)} approximators for {len(node.ops)} operators"
        for a in approximators:
            if type(a) is not ObliqueLinearTree:
                return f"{where} approximates by {type(a).__name__}, not ObliqueLinearTree"
            if getattr(a, "n_features_in_", None) != node.mapped.n_features:
                return f"{where} has a tree not allocated for its {node.mapped.n_features} features"
        if learner in learners or not trees.isdisjoint(map(id, approximators)):
            return f"{where} shares its learner or trees with another activity"
        learners.add(learner)
        trees.update(map(id, approximators))
    return None


def _identity(executor: "PersistentExecutor") -> tuple:
    """The objects a compiled loop was built from -- the world, the hierarchy, the generator,
    each learner and its list of approximators -- any of them replaced means rebuild (checked
    before every trial, so the trees inside a list are not: replace the list)."""
    learners = [node.learner for node in executor.nodes.values()]
    return (executor.world, executor.nodes, executor.rng, *learners,
            *[getattr(learner, "approximators", None) for learner in learners])


def same_identity(a: tuple, b: tuple) -> bool:
    """Whether two `_identity` tuples hold the very same objects."""
    return len(a) == len(b) and all(map(operator.is_, a, b))


class CompiledLoop:
    """`executor`'s hierarchy compiled into tables, and its trials run by the kernel.

    Build it only where `unsupported(executor)` is None. `identity` is what it was built from
    (`same_identity(loop.identity, _identity(executor))` tells whether it is still valid).
    """

    def __init__(self, executor: "PersistentExecutor"):
        from hierarl._bitgen import addresses
        from hierarl.approximators.tree_arrays import TreeArrays

        self.executor = executor
        self.identity = _identity(executor)
        self.kernel = executor.world.kernel()
        nodes = list(executor.nodes.values())
        self._learners = [node.learner for node in nodes]
        self._names = [node.name for node in nodes]
        self.trees = TreeArrays([a for learner in self._learners for a in learner.approximators])
        self.tables = _tables(executor, nodes)
        self.run_state = _run_state(executor, nodes, self.tables)
        for arrays in (self.tables, self.run_state, self.trees.arrays):
            type_once(arrays)
        self._bitgen = addresses(executor.rng)

    def run_trial(self, start: "State", trial: int) -> TrialOutcome:
        """`Executor.run_trial`, compiled: one trial from `start`, learning as it goes."""
        from hierarl.activities import _loop_kernel as k

        executor, r = self.executor, self.run_state
        world = executor.world
        world.set_state(start)
        r.state[:] = start
        k.begin(self.tables, r)
        try:
            while r.counters[k.DEPTH] > 0:
                status = k.run(self.kernel.address, self.kernel.params, self.tables,
                               self.trees.arrays, r, self._bitgen, trial)
                if status == k.CHECK:
                    self.trees.check(int(r.out[0]), int(r.out[1]))
                elif status == k.DIVERGED:
                    a, op = int(r.out[0]), int(r.out[1])
                    learner = self._learners[a]
                    raise DivergenceError(learner.activity, learner.operator_names[op], trial,
                                          float(r.out_value[0]))
        finally:
            self._save()
            world.state = self.kernel.state(r.state)
        c = r.counters
        steps, decisions, done = int(c[k.STEPS]), int(c[k.DECISIONS]), bool(c[k.FINISHED])
        invocations = {self._names[a]: int(r.invocations[a])
                       for a in r.order[:c[k.INVOKED]].tolist()}
        # what the Python loop leaves on the executor
        executor._trial, executor._steps, executor._decisions = trial, steps, decisions
        executor._done = done
        executor._root_goal = tuple(r.root_goal.tolist())
        return TrialOutcome(steps, decisions, done, invocations, {})

    def _save(self) -> None:
        """Write what the kernel changed back into the Python learners and trees."""
        self.trees.save_dirty()
        for learner, (last, run) in zip(self._learners, self.run_state.past.tolist()):
            if learner._past != (last, run):
                learner._past = (last, run)


def _tables(executor: "PersistentExecutor", nodes: list) -> Tables:
    """The hierarchy's tables (`Tables`), activities numbered in `executor.nodes` order."""
    from hierarl.activities import _loop_kernel as k

    number = {node.name: a for a, node in enumerate(nodes)}
    space = executor.world.space
    n = len(nodes)
    width_k = max(len(node.ops) for node in nodes)
    width_g = max(len(node.rules) for node in nodes)
    width_f = max(node.mapped.n_features for node in nodes)
    slots = [sorted(node.activity.params) for node in nodes]  # a parameter's slot: its rank
    width_p = max(1, max(len(x) for x in slots))
    t = Tables(
        caps=np.array([executor.max_steps, executor.max_decisions, number[executor.root.name]],
                      np.int64),
        act=np.zeros((n, 13), np.int64), actf=np.zeros((n, 7)),
        ops=np.full((n, width_k, 3), -1, np.int64),
        binds=np.zeros((n, width_k, width_p, 2), np.int64),
        bind_value=np.zeros((n, width_k, width_p)),
        rules=np.zeros((n, width_g, 3), np.int64), rulef=np.zeros((n, width_g, 4)),
        other_var=np.zeros((n, len(space)), np.int64), scaling=np.zeros((n, width_f, 2)))
    tree = 0
    for a, node in enumerate(nodes):
        mapped, spec, learner = node.mapped, node.spec, node.learner
        explore = learner._select.__self__
        t.act[a] = [len(node.ops), len(slots[a]), len(node.rules),
                    any(space.variables[i].tolerance for i in mapped.goal_index),
                    len(mapped.other_index), mapped.n_features, mapped.scaled,
                    spec.operators == "all", spec.no_progress == "exclude", node.patience,
                    0 if node.reward is REWARDS["distance-reduction"] else 1,
                    learner.spec.q_bound_trials, explore.decay_trials or 0]
        t.actf[a] = [mapped.tolerance, learner._terminal, learner._gamma, learner._limit,
                     learner._bound, explore.epsilon, explore.final_epsilon or 0.0]
        for i, op in enumerate(node.ops):
            t.ops[a, i, k.TREE] = tree
            tree += 1
            if op.effector is not None:
                t.ops[a, i, k.EFFECTOR] = op.effector
                continue
            c = number[op.child.name]
            t.ops[a, i, k.CHILD] = c
            values = dict(op.bindings)
            for p, name in enumerate(slots[c]):
                value = values[name]
                if isinstance(value, _Bound):
                    t.binds[a, i, p, k.KIND] = k.MAXIMIZE if value.upper else k.MINIMIZE
                elif isinstance(value, Param):  # passes the parent's own parameter down
                    t.binds[a, i, p] = (k.PARENT, slots[a].index(value.name))
                else:
                    t.binds[a, i, p, k.KIND] = k.NUMBER
                    t.bind_value[a, i, p] = value
        for g, rule in enumerate(node.rules):
            if rule[0] == "const":
                t.rules[a, g, k.RULE] = k.CONST
                t.rulef[a, g, k.VALUE] = rule[1]
            elif rule[0] == "delta":
                _, i, step, lo, hi = rule
                t.rules[a, g, [k.RULE, k.INDEX]] = (k.DELTA, i)
                t.rulef[a, g, [k.VALUE, k.LO, k.HI]] = (step, lo, hi)
            else:
                _, name, lo, hi = rule
                t.rules[a, g, [k.RULE, k.INDEX]] = (k.PARAM, slots[a].index(name))
                t.rulef[a, g, [k.LO, k.HI]] = (lo, hi)
        for g, i in enumerate(mapped.goal_index):
            t.rules[a, g, k.GOAL_VAR] = i
            t.rulef[a, g, k.SLACK_TOL] = space.variables[i].tolerance
        t.other_var[a, :len(mapped.other_index)] = mapped.other_index
        t.scaling[a, :mapped.n_features, k.OFFSET] = mapped._offset
        t.scaling[a, :mapped.n_features, k.SCALE] = mapped._scale
    return t


def _run_state(executor: "PersistentExecutor", nodes: list, t: Tables) -> Run:
    """A trial's arrays, sized for this hierarchy and these caps."""
    n, s = len(nodes), len(executor.world.space)
    depth = n + 1  # no activity is its own descendant, so no deeper stack
    width_k, width_g = t.ops.shape[1], t.rules.shape[1]
    width_f, width_p = t.scaling.shape[1], t.binds.shape[2]
    entries = executor.max_decisions + 1  # an exclusion per decision at most
    return Run(
        state=np.zeros(s), root_goal=np.zeros(width_g), counters=np.zeros(8, np.int64),
        invocations=np.zeros(n, np.int64), order=np.zeros(n, np.int64),
        fi=np.zeros((depth, 8), np.int64), ff=np.zeros((depth, 4)),
        goal=np.zeros((depth, width_g)), param_kind=np.zeros((depth, width_p), np.int64),
        param_value=np.zeros((depth, width_p)), x=np.zeros((depth, width_f)),
        state_before=np.zeros((depth, s)), tried_state=np.zeros((entries, s)),
        tried_mask=np.zeros(entries, np.int64),
        past=np.array([node.learner._past for node in nodes], np.int64).reshape(n, 2),
        q=np.zeros(width_k), q_sub=np.zeros(width_k), cand=np.zeros(width_k, np.int64),
        x_next=np.zeros(width_f),
        partials=np.zeros(max(64, width_f + 1)), out=np.zeros(2, np.int64),
        out_value=np.zeros(1))
