"""Declaring activities: goals, goal targets, operators and goal bindings.

An `Activity` is a goal over some state variables plus the operators it may use to reach it:
primitive effectors or other activities, each possibly with its goal parameters bound. This
module only declares; `hierarchy.py` validates a tree against a world and `control.py` runs it.

Goal targets:

* a number: the variable must take that value;
* `Maximize` / `Minimize`: the variable's upper / lower bound;
* `Param("name")`: a value the parent supplies when it invokes the activity (`bind`);
* `Delta(k)`: the value the variable had when the activity was invoked, plus `k`.

A resolved target is clipped to its variable's range: a `Delta(-1)` at the lower bound is the
bound itself, which the activity has already reached, instead of a goal it could never reach.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Mapping, Sequence, Union

from hierarl.errors import HierarchyError
from hierarl.state import Maximize, Minimize, StateVar, _Bound
from hierarl.worlds.base import Effector

if TYPE_CHECKING:
    from hierarl.activities.control import ActivityLearning
    from hierarl.activities.learner import QSpec
    from hierarl.state import StateSpace

__all__ = ["Activity", "Binding", "Maximize", "Minimize", "Param", "Delta", "Target", "Operator",
           "compile_goal", "resolve_goal", "bound_params"]


@dataclass(frozen=True)
class Param:
    """A goal value bound by the parent at invocation: `arm.bind(height=0)`."""

    name: str

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise HierarchyError(f"Param name {self.name!r} must be a Python identifier")


@dataclass(frozen=True)
class Delta:
    """A goal relative to the state at invocation: the value then plus `k`."""

    k: float


Target = Union[int, float, _Bound, Param, Delta]
"""What a goal may ask of one variable."""


def _check_target(owner: str, var: str, target: object) -> None:
    if isinstance(target, bool) or not isinstance(target, (int, float, _Bound, Param, Delta)):
        raise HierarchyError(
            f"activity {owner!r}: goal for {var!r} is {target!r}; a target is a number, "
            f"Maximize, Minimize, Param('name') or Delta(k)"
        )


class Activity:
    """An activity: a goal, the operators that may reach it, and how to learn to use them.

    Parameters
    ----------
    name : str
        Unique within a hierarchy; used in records, errors and the CLI.
    goal : mapping of StateVar (or variable name) to target
        The variables this activity is about and what they must become.
    operators : sequence of Effector, Activity or Binding
        The activity's operators, fixed for its life (as in the paper). An `Activity` given
        directly is invoked with no bindings.
    spec : QSpec, optional
        The eight Q-learning specifications; `None` means the executor's default spec.
    doc : str
        What the activity is for, shown by `hierarl show`.
    learner : ActivityLearning, optional
        How the activity learns to use its operators other than by Q-learning under `spec`
        (None, the default): `hierarl.planner.Plans()` plans over them with a difference
        table learned online and acts from the policy induced from its plans that reached the
        goal, while its parent and children stay what they are (`control.ActivityLearning`
        is the protocol; the activities know no planner).
    """

    def __init__(self, name: str, goal: Mapping["StateVar | str", Target],
                 operators: Sequence["Operator"], spec: "QSpec | None" = None, doc: str = "",
                 learner: "ActivityLearning | None" = None):
        if not isinstance(name, str) or not name:
            raise HierarchyError(f"activity name must be a non-empty string, got {name!r}")
        self.name = name
        if not goal:
            raise HierarchyError(f"activity {name!r} has an empty goal; give at least one variable")
        self.goal: dict[str, Target] = {}
        for var, target in goal.items():
            key = var.name if isinstance(var, StateVar) else var
            if not isinstance(key, str):
                raise HierarchyError(f"activity {name!r}: goal keys are StateVars or names, got {var!r}")
            _check_target(name, key, target)
            self.goal[key] = target
        self.operators: list[Operator] = list(operators)
        if not self.operators:
            raise HierarchyError(
                f"activity {name!r} has no operators; give effectors, activities or bindings")
        if learner is not None and not callable(getattr(learner, "control", None)):
            raise HierarchyError(f"activity {name!r}: learner {learner!r} is not an "
                                 f"ActivityLearning (it has no control(node, space, rng)); "
                                 f"give None (Q-learning) or e.g. hierarl.planner.Plans()")
        self.spec = spec
        self.doc = doc
        self.learner = learner

    @property
    def params(self) -> frozenset[str]:
        """Names of the goal parameters a parent must bind."""
        return frozenset(t.name for t in self.goal.values() if isinstance(t, Param))

    def bind(self, **values: Target) -> "Binding":
        """This activity as an operator, with goal parameters bound to `values`."""
        return Binding(self, values)

    def __repr__(self) -> str:
        ops = ", ".join(o.name for o in self.operators)
        learner = "" if self.learner is None else f", learner={self.learner!r}"
        return f"Activity({self.name!r}, goal={self.goal!r}, operators=[{ops}]{learner})"


class Binding:
    """An activity used as an operator, with some or all of its goal parameters bound.

    Bound values are numbers, `Maximize` / `Minimize`, or a `Param` of the parent (passing the
    parent's own parameter down).
    """

    def __init__(self, activity: Activity, values: Mapping[str, Target]):
        if not isinstance(activity, Activity):
            raise HierarchyError(f"only activities can be bound, got {activity!r}")
        unknown = sorted(set(values) - activity.params)
        if unknown:
            raise HierarchyError(
                f"activity {activity.name!r} has no goal parameter(s) {unknown}; "
                f"its parameters are {sorted(activity.params) or 'none'}"
            )
        for k, v in values.items():
            if isinstance(v, Delta):
                raise HierarchyError(f"activity {activity.name!r}: binding {k}={v!r}; bind a "
                                     f"number, Maximize, Minimize or a Param of the parent")
            _check_target(activity.name, k, v)
        self.activity = activity
        self.values: dict[str, Target] = dict(values)

    def params_for(self, parent_params: Mapping[str, Target]) -> dict:
        """The child's parameters when its parent was invoked with `parent_params`."""
        return bound_params(self.values.items(), parent_params)

    @property
    def name(self) -> str:
        """`Arm(height=0)`: how this operator appears in records and trees."""
        if not self.values:
            return self.activity.name
        args = ", ".join(f"{k}={v!r}" for k, v in self.values.items())
        return f"{self.activity.name}({args})"

    def __repr__(self) -> str:
        args = "".join(f", {k}={v!r}" for k, v in self.values.items())
        return f"{self.activity.name}.bind({args.lstrip(', ')})"


Operator = Union[Effector, Activity, Binding]
"""What an activity may apply: a primitive effector or a (bound) sub-activity."""


def bound_params(bindings: Iterable[tuple[str, Target]], params: Mapping[str, Target]) -> dict:
    """A child's parameters from its binding: bound values, the parent's `Param`s looked up."""
    return {k: params[v.name] if isinstance(v, Param) else v for k, v in bindings}


def compile_goal(activity: "Activity", space: "StateSpace") -> tuple:
    """How to compute `activity`'s goal at invocation, one rule per goal variable:
    ("const", v), ("delta", index, k, low, high) or ("param", name, low, high).

    Compiled once, resolved (`resolve_goal`) at every invocation, by the executors and the
    hierarchical planner alike; targets are clipped to their variable's range."""
    rules = []
    for name, target in activity.goal.items():
        var = space[name]
        if isinstance(target, _Bound):
            rules.append(("const", var.high if target.upper else var.low))
        elif isinstance(target, Delta):
            rules.append(("delta", space.index(name), target.k, var.low, var.high))
        elif isinstance(target, Param):
            rules.append(("param", target.name, var.low, var.high))
        else:
            rules.append(("const", var.clip(float(target))))
    return tuple(rules)


def resolve_goal(rules: tuple, state: Sequence[float], params: Mapping[str, Target]) -> tuple[float, ...]:
    """The goal values of compiled `rules` at `state` with the invocation's `params`."""
    goal = []
    for rule in rules:
        kind = rule[0]
        if kind == "const":
            goal.append(rule[1])
        elif kind == "delta":
            _, i, k, lo, hi = rule
            goal.append(min(max(state[i] + k, lo), hi))
        else:
            _, p, lo, hi = rule
            v = params[p]
            goal.append((hi if v.upper else lo) if isinstance(v, _Bound) else min(max(v, lo), hi))
    return tuple(goal)
