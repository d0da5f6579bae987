"""Validating an activity tree against a world, its networkx graph, and its rendering.

`Hierarchy(root, world)` checks everything that can be wrong before a single step is taken,
each failure a `HierarchyError` that names the activity and what would be valid:

* a cycle (an activity that is, directly or not, its own operator);
* a goal variable the world does not have;
* a numeric goal or binding outside its variable's bounds;
* an effector the world does not have;
* a binding for a parameter the child does not have, or a parameter left unbound;
* two different activities with one name.
"""

from __future__ import annotations

from typing import Iterator

import networkx as nx

from hierarl.activities.activity import Activity, Binding, Delta, Param, Target, _Bound
from hierarl.errors import HierarchyError
from hierarl.state import StateVar
from hierarl.worlds.base import Effector, World

__all__ = ["Hierarchy", "as_binding", "require_world"]


def as_binding(op: object, parent: str) -> "Binding | Effector":
    """An operator as declared, normalised: an `Activity` becomes its `Binding` with no values."""
    if isinstance(op, Activity):
        return Binding(op, {})
    if isinstance(op, (Binding, Effector)):
        return op
    raise HierarchyError(
        f"activity {parent!r}: operator {op!r} is not an Effector, an Activity or a Binding")


def _check_number(activity: str, var: StateVar, value: Target, what: str) -> None:
    if isinstance(value, (int, float)) and not var.low <= value <= var.high:
        raise HierarchyError(
            f"activity {activity!r}: {what} {var.name}={value} is outside the variable's "
            f"bounds [{var.low:g}, {var.high:g}]")


class Hierarchy:
    """A validated activity tree over one world.

    Attributes
    ----------
    root : Activity
    world : World
    activities : dict[str, Activity]
        Every activity reachable from the root, by name, parents before children.
    graph : networkx.MultiDiGraph
        Nodes are `("activity", name)` and `("effector", name)` (an intended-change activity
        may share its effector's name); an edge parent -> child per operator, with the binding
        in its `binding` attribute.
    """

    def __init__(self, root: Activity, world: World):
        if not isinstance(root, Activity):
            raise HierarchyError(f"the root must be an Activity, got {root!r}")
        self.root, self.world = root, world
        self.activities: dict[str, Activity] = {}
        self.graph = nx.MultiDiGraph()
        self._collect(root)
        try:
            cycle = nx.find_cycle(self.graph, ("activity", root.name))
        except nx.NetworkXNoCycle:
            cycle = None
        if cycle:
            path = " -> ".join([cycle[0][0][1]] + [e[1][1] for e in cycle])
            raise HierarchyError(
                f"activity {cycle[0][0][1]!r} is its own operator through the cycle {path}; "
                f"a hierarchy must be a tree (or a DAG) of activities over effectors")
        if root.params:
            raise HierarchyError(
                f"root activity {root.name!r} has unbound goal parameters {sorted(root.params)}; "
                f"give the root numbers, Maximize or Minimize")
        for act in self.activities.values():
            self._check_goal(act)
        for act in self.activities.values():
            self._check_operators(act)

    def _collect(self, root: Activity) -> None:
        stack = [root]
        while stack:
            act = stack.pop()
            known = self.activities.get(act.name)
            if known is act:
                continue
            if known is not None:
                raise HierarchyError(
                    f"two different activities are named {act.name!r}; names must be unique")
            self.activities[act.name] = act
            node = ("activity", act.name)
            self.graph.add_node(node, kind="activity", doc=act.doc)
            for op in act.operators:
                op = as_binding(op, act.name)
                if isinstance(op, Effector):
                    self.graph.add_node(("effector", op.name), kind="effector", doc=op.doc)
                    self.graph.add_edge(node, ("effector", op.name), binding=None)
                else:
                    self.graph.add_edge(node, ("activity", op.activity.name), binding=op.values)
                    stack.append(op.activity)

    def _check_goal(self, act: Activity) -> None:
        space = self.world.space
        for name, target in act.goal.items():
            if name not in space:
                raise HierarchyError(
                    f"activity {act.name!r}: goal variable {name!r} is not a state variable of "
                    f"{self.world.name}; valid variables are {space.names}")
            _check_number(act.name, space[name], target, "goal")

    def _check_operators(self, act: Activity) -> None:
        space = self.world.space
        for op in act.operators:
            op = as_binding(op, act.name)
            if isinstance(op, Effector):
                valid = [e.name for e in self.world.effectors]
                if op not in self.world.effectors:
                    raise HierarchyError(
                        f"activity {act.name!r}: effector {op.name!r} does not belong to "
                        f"{self.world.name}; its effectors are {valid}")
                continue
            child = op.activity
            missing = sorted(child.params - set(op.values))
            if missing:
                raise HierarchyError(
                    f"activity {act.name!r} uses {child.name!r} without binding its goal "
                    f"parameter(s) {missing}; write {child.name.lower()}.bind("
                    + ", ".join(f"{m}=..." for m in missing) + ")")
            for pname, value in op.values.items():
                var = next(space[n] for n, t in child.goal.items() if t == Param(pname))
                if isinstance(value, Param) and value.name not in act.params:
                    raise HierarchyError(
                        f"activity {act.name!r} binds {child.name}({pname}={value!r}) but has "
                        f"no parameter {value.name!r}; its parameters are {sorted(act.params) or 'none'}")
                _check_number(act.name, var, value, f"binding {child.name}({pname}=...) sets")

    def walk(self) -> Iterator[tuple[int, str, tuple[str, str], bool]]:
        """(depth, operator label, graph node, first time seen) depth-first from the root.

        A shared activity (the six moves under every middle-level activity) is expanded only
        the first time it appears.
        """
        seen: set[tuple[str, str]] = set()

        def visit(node: tuple[str, str], label: str, depth: int):
            first = node not in seen
            seen.add(node)
            yield depth, label, node, first
            if first and node[0] == "activity":
                for op in self.activities[node[1]].operators:
                    op = as_binding(op, node[1])
                    child = (("effector", op.name) if isinstance(op, Effector)
                             else ("activity", op.activity.name))
                    yield from visit(child, op.name, depth + 1)
        yield from visit(("activity", self.root.name), self.root.name, 0)

    def render_text(self) -> str:
        """The tree as indented text with each activity's goal; shared subtrees appear once."""
        lines = []
        for depth, label, (kind, name), first in self.walk():
            text = f"{'  ' * depth}{label}"
            if kind == "activity":
                if first:
                    goal = ", ".join(f"{k}={_fmt(v)}" for k, v in self.activities[name].goal.items())
                    text += f"  {{{goal}}}"
                else:
                    text += "  (as above)"
            lines.append(text)
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"Hierarchy({self.root.name!r}, {self.world!r})"


def _fmt(t: Target) -> str:
    if isinstance(t, Delta):
        return f"{'+' if t.k >= 0 else ''}{t.k:g} from invocation"
    if isinstance(t, Param):
        return f"Param({t.name!r})"
    if isinstance(t, _Bound):
        return repr(t)
    return f"{t:g}"


def require_world(world: object, cls: type, builder: str) -> None:
    """`HierarchyError` unless `world` is a `cls` (or a variant of it): a hierarchy builder
    names the variables and effectors of its own world, and on another world would fail with
    whatever attribute it lacks first."""
    if not isinstance(world, cls):
        name = getattr(world, "name", type(world).__name__)
        raise HierarchyError(f"hierarchy {builder!r} is declared over {cls.__name__} worlds "
                             f"(and their variants); got the {name} world "
                             f"({type(world).__name__})")
