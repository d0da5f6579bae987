"""Running a hierarchy: the paper's two control designs.

`PersistentExecutor` is the design Utgoff & Cohen settled on: a selected sub-activity keeps
control until its goal holds or `patience` consecutive applications of its own operators fail to
reach a new minimum distance to its goal; then the parent backs up Q for that operator with the
reward accumulated over the child's whole execution. Under `QSpec.no_progress="exclude"` an
activity does not apply an operator again at a state where it already applied it since its last
new minimum distance (unless every candidate there was), which ends the cycles of no-progress
applications a root that never gives up can otherwise repeat until a cap. `StepwiseExecutor` is their first design,
kept to reproduce why it failed: the whole path of activities is re-selected from the root at
every primitive step, so an activity's experience is a string of one-step fragments with
"unexplained jumps" between them.

An activity with a `learner` (`Activity(..., learner=Plans())`, or named in the executor's
`learners`) is not a Q-learner: its `ActivityLearning` makes the control that runs it, such as
`hierarl.planner.Plans`, which plans over its operators and acts from the policy induced from
its plans. The persistent executor runs it as any other activity, one decision per operator
application (`Executor.apply`), and the stepwise one refuses it (a plan needs control to
persist between steps).

Both bound a trial in primitive steps and in decisions (an application that takes no step still
costs a decision), so no policy can loop forever. Reaching the root goal ends the trial at once;
every active activity then backs up what it has seen so far.
"""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING, Callable, Literal, Mapping, Protocol

import numpy as np

from hierarl.activities.activity import (Activity, Target, bound_params, compile_goal,
                                         resolve_goal)
from hierarl.activities.compiled import LOOPS
from hierarl.activities.exploration import greedy
from hierarl.activities.hierarchy import Hierarchy, as_binding
from hierarl.activities.learner import ActivityLearner, QSpec
from hierarl.errors import SpecError
from hierarl.state import MappedState
from hierarl.agent import TrialOutcome
from hierarl.worlds.base import Effector, State, World

if TYPE_CHECKING:
    from hierarl.activities.compiled import CompiledLoop

__all__ = ["PersistentExecutor", "StepwiseExecutor", "Executor", "CONTROLS", "ActivityLearning",
           "ActivityControl"]

HierarchyBuilder = Callable[[World], Activity]
"""Builds a hierarchy's root activity over a world: `hierarl.examples.obtain`, or a user's."""


class ActivityControl(Protocol):
    """How one activity of an executor reaches its goals other than by Q-learning (made by an
    `ActivityLearning`): `execute` runs one invocation through `Executor.apply`; `begin_trial`
    and `trial_info` are its counts for the trial's record; `adopt` takes over what another
    control of the same activity learned (a retargeted run), True if it did."""

    name: str

    def execute(self, executor: "Executor", node: "_Node", goal: tuple[float, ...],
                params: dict, root: bool) -> None: ...

    def begin_trial(self) -> None: ...

    def trial_info(self) -> dict: ...

    def adopt(self, other: "ActivityControl") -> bool: ...


class ActivityLearning(Protocol):
    """Settings that make an `ActivityControl` for one compiled activity: `Activity(...,
    learner=...)`. The activities know the protocol only; `hierarl.planner.Plans` is one."""

    def control(self, node: "_Node", space, rng: np.random.Generator) -> ActivityControl: ...


class _Op:
    """A compiled operator: an effector number, or a child node and the bindings to pass it."""

    __slots__ = ("name", "effector", "child", "bindings")

    def __init__(self, name: str, effector: int | None = None, child: "_Node | None" = None,
                 bindings: tuple = ()):
        self.name, self.effector, self.child, self.bindings = name, effector, child, bindings

    def child_params(self, params: dict) -> dict:
        """The child's parameters: bound values, with the parent's `Param`s looked up."""
        return bound_params(self.bindings, params) if self.bindings else _NO_PARAMS


_NO_PARAMS: dict = {}


class _Node:
    """A compiled activity: its mapped state, goal rules, learner (a Q-learner, or for an
    activity with its own `ActivityLearning` the control it made, `control`), operators and
    patience."""

    def __init__(self, activity: Activity, world_space, spec: QSpec):
        self.activity, self.name, self.spec = activity, activity.name, spec
        self.mapped = MappedState(world_space, list(activity.goal), scaled=spec.state == "mapped-scaled")
        self.rules = compile_goal(activity, world_space)
        # the intended-change activities (one Delta goal) are invoked once per primitive step
        self._delta = self.rules[0][1:] if len(self.rules) == 1 and self.rules[0][0] == "delta" else None
        self.ops: list[_Op] = []
        self.learner: ActivityLearner | None = None
        self.control: ActivityControl | None = None
        self.reward = spec.reward_fn
        # a reward that declares `sees_states` (hierarl.shaping) is also given (state, next_state)
        self.reward_states = bool(getattr(self.reward, "sees_states", False))
        self.patience = spec.patience

    def goal(self, state: State, params: dict) -> tuple[float, ...]:
        """The goal values of this activity when invoked at `state` with `params`."""
        if self._delta is not None:
            i, k, lo, hi = self._delta
            v = state[i] + k
            return (lo if v < lo else hi if v > hi else v,)
        return resolve_goal(self.rules, state, params)

    def holds(self, state: State, params: dict) -> bool:
        """Whether this activity's goal, invoked now with `params`, already holds."""
        return self.mapped.achieved(state, self.goal(state, params))


class Executor:
    """Compiles a hierarchy into learners and runs trials; subclasses choose the control.

    Parameters
    ----------
    hierarchy : Hierarchy
    spec : QSpec
        The spec of every activity that declares none of its own.
    rng : numpy.random.Generator
        The only source of exploration randomness.
    max_steps : int
        Primitive-step cap per trial; a trial that hits it is recorded as a failure.
    max_decisions : int or None
        Decision cap per trial (default 10 x `max_steps`): an operator application, or for the
        stepwise executor a path selected from the root.
    builder : callable, optional
        Builds the root over another world when the run is retargeted (`retarget`); default:
        the same root activity.
    learners : mapping of str to ActivityLearning
        Activities (by name; "*" for every activity) to learn by these instead of Q,
        overriding their own `learner`.
    loop : "auto", "python" or "compiled"
        Which implementation runs the trials (`hierarl.activities.compiled`): "auto" the
        compiled loop where the configuration allows it (numba installed, a world with a
        compiled transition, plain Q-learners with `ObliqueLinearTree`s, `EpsilonGreedy` and
        a named reward, persistent control) and the Python loop otherwise; "python" always
        the Python loop, the reference; "compiled" the compiled loop or a `SpecError` saying
        what stands in the way. Both give identical records.
    """

    def __init__(self, hierarchy: Hierarchy, spec: QSpec, rng: np.random.Generator,
                 max_steps: int = 1000, max_decisions: int | None = None,
                 builder: HierarchyBuilder | None = None,
                 learners: "Mapping[str, ActivityLearning] | None" = None,
                 loop: Literal["auto", "python", "compiled"] = "auto"):
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
            raise SpecError(f"max_steps must be an integer >= 1, got {max_steps!r}")
        if loop not in LOOPS:
            raise SpecError(f"loop: got {loop!r}; valid values are {list(LOOPS)}")
        self.loop = loop
        self.hierarchy, self.world, self.rng = hierarchy, hierarchy.world, rng
        self.spec, self.builder = spec, builder
        self.learners = dict(learners or {})
        unknown = sorted(set(self.learners) - set(hierarchy.activities) - {"*"})
        if unknown:
            raise SpecError(f"learners: no activity named {unknown} in hierarchy "
                            f"{hierarchy.root.name!r}; its activities are "
                            f"{list(hierarchy.activities)}")
        self.max_steps = max_steps
        self.max_decisions = max_decisions or 10 * max_steps
        self.nodes: dict[str, _Node] = {}
        for name, act in hierarchy.activities.items():
            self.nodes[name] = _Node(act, self.world.space, act.spec or spec)
        for name, node in self.nodes.items():
            for op in node.activity.operators:
                op = as_binding(op, name)
                if isinstance(op, Effector):
                    node.ops.append(_Op(op.name, effector=op.index))
                else:
                    node.ops.append(_Op(op.name, child=self.nodes[op.activity.name],
                                        bindings=tuple(op.values.items())))
            learning = self.learning(name)
            if learning is not None:
                node.control = learning.control(node, self.world.space, rng)
            else:
                node.learner = ActivityLearner(name, [o.name for o in node.ops],
                                               node.mapped.n_features, node.spec)
        self.root = self.nodes[hierarchy.root.name]

    def learning(self, name: str) -> "ActivityLearning | None":
        """How activity `name` learns, where not by Q: its entry in `learners` (or the "*"
        entry), else its own `learner`."""
        return self.learners.get(name, self.learners.get(
            "*", self.hierarchy.activities[name].learner))

    def adopt_learners(self, other: "Executor") -> list[str]:
        """Take over `other`'s learned Q functions for every activity of the same name whose
        mapped state has the same features; returns the names taken over.

        This is how a policy meets a changed goal: the goal is folded into the mapped state, so
        a Q function learned for one binding of a goal answers for another without relearning
        (whether it answers *well* is what the adaptation experiment measures).
        """
        return self._adopt(other.nodes)

    def _adopt(self, nodes: dict[str, _Node]) -> list[str]:
        taken = []
        for name, node in self.nodes.items():
            theirs = nodes.get(name)
            if (theirs is None or theirs.mapped.feature_names != node.mapped.feature_names
                    or [o.name for o in theirs.ops] != [o.name for o in node.ops]
                    or (theirs.control is None) != (node.control is None)):
                continue
            if node.control is not None:
                if not node.control.adopt(theirs.control):
                    continue
            else:
                node.learner = theirs.learner
            taken.append(name)
        return taken

    def retarget(self, world: World, goal: "Mapping[str, Target] | None" = None) -> list[str]:
        """Rebuild the hierarchy over `world` (its root from `builder`, or the same root),
        with the root's goal replaced by `goal` if given, taking over every learned Q function
        of an activity it still has (`adopt_learners`); returns the names taken over.

        The executor keeps its generator and caps, so the run's random stream goes on."""
        root = self.builder(world) if self.builder is not None else self.hierarchy.root
        if goal is not None:
            root = Activity(root.name, goal=dict(goal), operators=root.operators,
                            spec=root.spec, doc=root.doc, learner=root.learner)
        previous = self.nodes
        Executor.__init__(self, Hierarchy(root, world), self.spec, self.rng,
                          max_steps=self.max_steps, max_decisions=self.max_decisions,
                          builder=self.builder, learners=self.learners, loop=self.loop)
        return self._adopt(previous)

    def root_goal(self, state: State) -> dict[str, float]:
        """The root activity's goal, resolved at `state`, as {variable: value}."""
        return dict(zip(self.hierarchy.root.goal, self.root.goal(state, _NO_PARAMS)))

    def run_trial(self, start: State, trial: int) -> TrialOutcome:
        """Run one trial from `start` (learning as it goes) until the root goal or a cap."""
        self.world.set_state(start)
        self._trial, self._steps, self._decisions = trial, 0, 0
        self._invocations: Counter[str] = Counter()
        self._root_goal = self.root.goal(start, _NO_PARAMS)
        self._root_achieved = self.root.mapped.achieved
        self._done = self._root_achieved(start, self._root_goal)
        controls = [node.control for node in self.nodes.values() if node.control is not None]
        for c in controls:
            c.begin_trial()
        if not self._done:
            self._run_root()
        info = {"activities": {c.name: c.trial_info() for c in controls}} if controls else {}
        return TrialOutcome(self._steps, self._decisions, self._done, dict(self._invocations),
                            info)

    def apply(self, node: _Node, k: int, params: dict) -> State:
        """Apply `node`'s operator `k` now, as one decision: its effector, or its child
        activity (goal resolved with `node`'s invocation `params`) under this executor's
        control; the state after. How a plan-learned activity acts."""
        op = node.ops[k]
        self._decisions += 1
        if op.effector is not None:
            return self._primitive(op.effector)
        child_params = op.child_params(params)
        state = self.world.state
        self._execute(op.child, op.child.goal(state, child_params), child_params)
        return self.world.state

    def interrupted(self) -> bool:
        """Whether the trial is over: the root goal holds, or a cap was hit."""
        return self._done or self._exhausted()

    def _execute(self, node: _Node, goal: tuple, params: dict,
                 root: bool = False) -> None:  # pragma: no cover - abstract
        raise NotImplementedError(f"{type(self).__name__} runs no sub-activity on request")

    def evaluate(self, start: State, rng: np.random.Generator) -> TrialOutcome:
        """One greedy episode from `start` with learning paused: the operator of highest
        value at every choice (ties broken by `rng`), no Q function updated, the executor's
        own generator untouched (the evaluation protocol, `experiments.evaluation.probe`).

        Rewards are still computed on the way, so a shaping term that keeps a history (or
        trains a network: curiosity) advances: test a copy, as the probe does. Only for a
        hierarchy of one activity (the flow learners' `Cancel`): with sub-activities it is
        not implemented, and the SpecError says to test with learning on instead."""
        if len(self.nodes) > 1:
            raise SpecError(f"{type(self).__name__}: greedy evaluation with learning paused is "
                            f"implemented for one-activity hierarchies only, this one has "
                            f"{sorted(self.nodes)}; test it with learning on (learn=True, a "
                            f"spec's `test_learning = true`)")
        learners = {name: node.learner for name, node in self.nodes.items()}
        try:
            for node in self.nodes.values():
                node.learner = _Paused(node.learner, rng)
            return self.run_trial(start, 0)
        finally:
            for name, node in self.nodes.items():
                node.learner = learners[name]

    def _run_root(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _choose(self, node: _Node, q: list[float], state: State, params: dict,
                excluded: "set[int] | None" = None) -> int | None:
        """The operator `node` applies next, among its candidates (QSpec.operators) less
        `excluded` (unless that excludes them all); None when no candidate is left (every
        sub-activity's goal already holds)."""
        if node.spec.operators == "all":
            candidates = list(range(len(node.ops)))
        else:
            candidates = [k for k, op in enumerate(node.ops) if op.effector is not None
                          or not op.child.holds(state, op.child_params(params))]
            if not candidates:
                return None
        if excluded:
            allowed = [k for k in candidates if k not in excluded]
            if allowed:
                candidates = allowed
            else:
                excluded.clear()  # every candidate was tried without progress: start over
        if len(candidates) == len(node.ops):
            return node.learner.select(q, self.rng, self._trial)
        return candidates[node.learner.select([q[k] for k in candidates], self.rng, self._trial)]

    def _primitive(self, effector: int) -> State:
        state = self.world.step(effector)
        self._steps += 1
        self._done = self._root_achieved(state, self._root_goal)
        return state

    def _exhausted(self) -> bool:
        return self._steps >= self.max_steps or self._decisions >= self.max_decisions


class _Paused:
    """An activity's learner with learning paused, for `Executor.evaluate`: its values,
    greedy selection (ties broken by the test's generator) and no update."""

    def __init__(self, learner: ActivityLearner, rng: np.random.Generator):
        self.values, self._rng = learner.values, rng

    def select(self, q: list[float], rng: np.random.Generator, trial: int) -> int:
        return greedy(q, self._rng)

    def update(self, *args: object) -> None:
        """Learning is paused: nothing is backed up."""


class PersistentExecutor(Executor):
    """Persistence-based control: stay in a sub-activity until its goal or `patience` failures.

    Its trials run in the compiled loop (`hierarl.activities.compiled`) where `loop` allows
    and the configuration supports it, else in `_execute` below, the reference: the records
    are the same either way."""

    def __init__(self, hierarchy: Hierarchy, spec: QSpec, rng: np.random.Generator,
                 **settings: object):
        super().__init__(hierarchy, spec, rng, **settings)
        self._compiled: "tuple | None" = None  # (identity, CompiledLoop or None, reason)
        if self.loop == "compiled":
            self._compiled_loop()  # refuse now, not at the first trial

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_compiled"] = None  # arrays over the learners, rebuilt after a load
        return state

    def run_trial(self, start: State, trial: int) -> TrialOutcome:
        if self.loop != "python":
            loop = self._compiled_loop()
            if loop is not None:
                return loop.run_trial(start, trial)
        self._compiled = None  # the Python loop moves the learners on: rebuild after it
        return super().run_trial(start, trial)

    def loop_in_use(self) -> tuple[str, str | None]:
        """Which loop the next trial runs, "compiled" or "python", and why not compiled
        where it is the Python one (None under loop="python", which asks for it)."""
        if self.loop == "python":
            return "python", None
        loop = self._compiled_loop()
        return ("compiled", None) if loop is not None else ("python", self._compiled[2])

    def _compiled_loop(self) -> "CompiledLoop | None":
        """The compiled loop of this executor as it is now (rebuilt when a learner, the
        hierarchy or the world was replaced), or None where it is unsupported ("auto"); a
        `SpecError` with the reason under loop="compiled"."""
        from hierarl.activities.compiled import (CompiledLoop, _identity, same_identity,
                                                 unsupported)

        identity = _identity(self)
        if self._compiled is None or not same_identity(self._compiled[0], identity):
            reason = unsupported(self)
            self._compiled = (identity, None if reason else CompiledLoop(self), reason)
        _, loop, reason = self._compiled
        if loop is None and self.loop == "compiled":
            raise SpecError(f"loop='compiled' cannot run this hierarchy: {reason}; use "
                            f"loop='auto' (Python where unsupported) or loop='python'")
        return loop

    def _run_root(self) -> None:
        self._execute(self.root, self._root_goal, {}, root=True)

    def _execute(self, node: _Node, goal: tuple, params: dict, root: bool = False) -> None:
        # the innermost loop of every run: locals instead of attribute lookups, no helper calls
        self._invocations[node.name] += 1
        if node.control is not None:
            node.control.execute(self, node, goal, params, root)
            return
        world, rng, trial = self.world, self.rng, self._trial
        step, root_goal, root_achieved = world.step, self._root_goal, self._root_achieved
        max_steps, max_decisions = self.max_steps, self.max_decisions
        features, distance, tol = node.mapped.map, node.mapped.distance, node.mapped.tolerance
        values, select, update = node.learner.values, node.learner.select, node.learner.update
        every_operator = node.spec.operators == "all"
        ops, reward, patience = node.ops, node.reward, node.patience
        reward_states = node.reward_states
        gamma_on = node.spec.gamma > 0.0
        # no_progress="exclude": {state: operators applied there} since the last new minimum
        tried: dict[State, set[int]] | None = {} if node.spec.no_progress == "exclude" else None
        state = world.state
        dist = distance(state, goal)
        best, fails = dist, 0
        while (dist > tol and not self._done and self._steps < max_steps
               and self._decisions < max_decisions):
            x = features(state, goal)
            q = values(x)
            here = tried.get(state) if tried else None
            i = (select(q, rng, trial) if every_operator and not here
                 else self._choose(node, q, state, params, here))
            if i is None:
                return
            op = ops[i]
            self._decisions += 1
            steps_before, state_before = self._steps, state
            if op.effector is not None:
                state = step(op.effector)
                self._steps += 1
                self._done = root_achieved(state, root_goal)
            else:
                child_params = op.child_params(params)
                self._execute(op.child, op.child.goal(state, child_params), child_params)
                state = world.state
            steps = self._steps - steps_before
            new = distance(state, goal)
            reached = new <= tol
            r = (reward(dist, new, steps, state_before, state) if reward_states
                 else reward(dist, new, steps))
            update(x, i, q[i], r,
                   features(state, goal) if gamma_on and not reached else None,
                   steps, reached, trial)
            dist = new
            if new < best:
                best, fails = new, 0
                if tried:
                    tried.clear()
                continue
            if tried is not None:
                tried.setdefault(state_before, set()).add(i)
            if not root:
                fails += 1
                if fails >= patience:
                    return


class StepwiseExecutor(Executor):
    """The paper's first design: re-select the whole path from the root at every step."""

    def __init__(self, hierarchy: Hierarchy, spec: QSpec, rng: np.random.Generator,
                 **settings):
        super().__init__(hierarchy, spec, rng, **settings)
        if self.loop == "compiled":
            raise SpecError("loop='compiled' runs persistent control only; the stepwise "
                            "executor runs in Python (loop='auto' or 'python')")
        own = [name for name, node in self.nodes.items() if node.control is not None]
        if own:
            raise SpecError(f"activities {own} have their own learner (such as Plans), which "
                            f"needs the persistent executor (control='persistent'): stepwise "
                            f"control re-selects every activity at every primitive step, so "
                            f"no plan could be followed")

    def _run_root(self) -> None:
        root, world = self.root, self.world
        while not self._done and not self._exhausted():
            state = path_start = world.state
            path = []
            node, goal, params = root, self._root_goal, _NO_PARAMS
            self._decisions += 1  # one decision: one path selected from the root
            while True:
                self._invocations[node.name] += 1
                x = node.mapped.map(state, goal)
                q = node.learner.values(x)
                i = self._choose(node, q, state, params)
                if i is None:
                    break  # no candidate left here: a decision without a step
                path.append((node, goal, x, i, q[i], node.mapped.distance(state, goal)))
                op = node.ops[i]
                if op.effector is not None:
                    state = self._primitive(op.effector)
                    break
                params = op.child_params(params)
                child_goal = op.child.goal(state, params)
                if op.child.mapped.achieved(state, child_goal):
                    break  # nothing to do: a decision without a step
                node, goal = op.child, child_goal
            if not path:
                return  # the root has no candidate: the trial cannot go on
            steps = 1 if path[-1][0].ops[path[-1][3]].effector is not None else 0
            for node, goal, x, i, old, dist in path:
                new = node.mapped.distance(state, goal)
                reached = new <= node.mapped.tolerance
                x_next = node.mapped.map(state, goal) if node.spec.gamma > 0 and not reached else None
                r = (node.reward(dist, new, steps, path_start, state) if node.reward_states
                     else node.reward(dist, new, steps))
                node.learner.update(x, i, old, r, x_next, steps, reached, self._trial)


CONTROLS: dict[str, type[Executor]] = {"persistent": PersistentExecutor,
                                       "stepwise": StepwiseExecutor}
"""The paper's two control designs, by name: its final (persistence) and its first."""
