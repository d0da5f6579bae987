"""The world protocol: what learners and planners may know about a world.

A world is a state space, a set of named primitive effectors, and a transition function.
Learners see it only through `reset`, `step` and `space`; planners that are allowed a model also
call `model`, the same transition as `step` but pure. `min_steps` is the oracle behind efficiency.

A world knows nothing of activities, learners or planners.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Mapping, Sequence

import numpy as np

from hierarl.errors import WorldError
from hierarl.state import StateSpace

if TYPE_CHECKING:
    from hierarl.worlds.kernel import WorldKernel

__all__ = ["Effector", "Element", "World", "State", "GoalValues"]

State = tuple
"""A state: one float per variable of the world's `StateSpace`, in its order."""

GoalValues = Mapping[str, float]
"""A resolved goal: variable name -> required value."""


@dataclass(frozen=True)
class Effector:
    """A primitive operator: one switch of one effector, applied by `World.step(index)`."""

    name: str
    index: int
    doc: str = ""

    def __repr__(self) -> str:
        return f"Effector({self.name!r})"


class Element:
    """One thing present in a world now: `Element("obstruction", at=12, height=5)`.

    Elements compare by kind and attributes, so an agent can tell that the list changed.
    """

    __slots__ = ("kind", "attrs")

    def __init__(self, kind: str, **attrs: float) -> None:
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "attrs", dict(attrs))

    def __getattr__(self, name: str) -> float:
        try:
            return self.attrs[name]
        except KeyError:
            raise AttributeError(f"{self.kind} element has no attribute {name!r}; it has "
                                 f"{sorted(self.attrs)}") from None

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("elements are immutable")

    def __reduce__(self) -> tuple:
        # rebuilt by the constructor: pickle's default would hash a half-built element (as a
        # dict key, e.g. a world's obstacles) before its slots are set
        return (_element, (self.kind, self.attrs))

    def _key(self) -> tuple:
        return (self.kind, tuple(sorted(self.attrs.items())))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Element) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        attrs = "".join(f", {k}={v!r}" for k, v in self.attrs.items())
        return f"Element({self.kind!r}{attrs})"


def _element(kind: str, attrs: dict) -> Element:
    return Element(kind, **attrs)


class World(ABC):
    """Base class of every world.

    Subclasses set `space` and `effectors` and implement `_transition`, `_sample_start` and,
    where they have one, a closed-form `min_steps`. Deterministic worlds get a breadth-first
    oracle (`bfs_min_steps`, `goal_distances`) for free.

    Every optional member is declared here with its default (as Gymnasium's `Env` declares
    `render_mode`, `spec` and `metadata`), so that learners, planners and runners ask a world
    directly instead of probing it: `default_goal` (None), `fully_observed` (True),
    `quality` ("efficiency"),
    `trial_measure()` (None), `start_states()` (None), `goal_states(goal)` (None),
    `agent_space_ahead(state)` (None), `kernel()` (None: no compiled transition) and `figure()`
    (a `WorldError`: nothing to draw).
    """

    name: str = "world"
    space: StateSpace
    effectors: tuple[Effector, ...]

    default_goal: GoalValues | None = None
    """The goal of the world's own task, on its variables (or on a quantity it derives, such
    as an arm's target point): what a flat learner or a planner pursues when given no goal.
    None where the world has no task of its own."""

    fully_observed: bool = True
    """Whether the state vector is the whole state, so that `set_state` and `model` accept any
    valid state; False for a world with hidden state (`Advection`'s wave field), whose
    `set_state` accepts only the current observation."""

    quality: str = "efficiency"
    """How a trial is scored: "efficiency" (primitive steps / the oracle's `min_steps`), or
    the key of `trial_measure()` that scores it where the quality is not a step count
    (`Advection`'s "cost_reduction")."""

    def __init__(self) -> None:
        self.state: State = tuple(self.space.low)

    # -- dynamics -----------------------------------------------------------------------
    @abstractmethod
    def _transition(self, state: State, effector: int) -> State:
        """The successor of `state` under effector number `effector` (pure)."""

    @abstractmethod
    def _sample_start(self, rng: np.random.Generator) -> State:
        """A start state drawn from the world's start distribution."""

    def reset(self, rng: np.random.Generator) -> State:
        """Draw a start state from `rng`, make it current and return it."""
        self.state = self._sample_start(rng)
        return self.state

    def set_state(self, state: Sequence[float]) -> State:
        """Make `state` current (validated); for tests, planners and replays."""
        self.space.validate(state)
        self.state = tuple(state)
        return self.state

    def step(self, effector: int) -> State:
        """Apply effector number `effector` to the current state and return the new state."""
        self.state = self._transition(self.state, effector)
        return self.state

    def elements(self) -> list[Element]:
        """The things present now beyond the state vector (an obstruction, a second block).

        The state vector is fixed for learners; a planner reads this list and reasons about
        what appears and disappears (DESIGN §5). Most worlds have none.
        """
        return []

    def model(self, state: Sequence[float], effector: "int | str | Effector") -> State:
        """The state `effector` would lead to from `state`, without changing the world."""
        return self._transition(tuple(state), self.effector(effector).index)

    def effector(self, which: "int | str | Effector") -> Effector:
        """Look an effector up by index, name or value; `WorldError` lists the valid names."""
        if isinstance(which, Effector):
            which = which.index
        if (isinstance(which, (int, np.integer)) and not isinstance(which, bool)
                and 0 <= which < len(self.effectors)):
            return self.effectors[int(which)]
        for e in self.effectors:
            if e.name == which:
                return e
        raise WorldError(
            f"{self.name} has no effector {which!r}; valid effectors are "
            f"{[e.name for e in self.effectors]}"
        )

    # -- goals and the oracle -------------------------------------------------------------
    def goal_holds(self, state: Sequence[float], goal: GoalValues) -> bool:
        """True when `state` meets every variable of `goal`: equal, or within the variable's
        `tolerance` (the same test as the executors' `MappedState`)."""
        space = self.space
        index, variables = space._index, space.variables
        for name, value in goal.items():  # a loop, not all() over generators: every learner
            i = index.get(name)           # and planner asks this once per step
            if i is None:
                i = space.index(name)  # the error naming the valid variables
            if not abs(state[i] - value) <= variables[i].tolerance:
                return False
        return True

    def trial_measure(self) -> dict[str, float] | None:
        """What the trial that just ended achieved, for a world whose quality is not a step
        count (recorded after each trial as `measure`); None for step-counting worlds."""
        return None

    def start_states(self) -> Iterable[State] | None:
        """Every state of the start distribution, for worlds that can enumerate it (the
        planner derives its table from the model over the states reachable from these); None
        where it cannot be enumerated."""
        return None

    def kernel(self) -> "WorldKernel | None":
        """This world's transition compiled for the compiled decision loop
        (`hierarl.worlds.kernel.WorldKernel`, which needs numba), or None: the loop then falls
        back to Python. A world that offers one must return None for a subclass that changes
        `step` or `_transition`, whose kernel it would not be."""
        return None

    def agent_space_ahead(self, state: Sequence[float]) -> np.ndarray | None:
        """The agent-space reading after each effector from `state` (one row per effector),
        for a world with an agent-space that computes it faster than through `model`; None:
        use the model."""
        return None

    def figure(self, *args: object, **kwargs: object) -> object:
        """A matplotlib `Figure` of the world (and, where given, a trajectory); a world that
        draws itself overrides this."""
        raise WorldError(f"the {self.name} world has no figure to render")

    def goal_states(self, goal: GoalValues) -> np.ndarray | None:
        """Every state where `goal` holds, one row each, for a goal on a quantity derived from
        the state (a rod's tip, an arm's end effector): what a planner plans toward when the
        goal is not on state variables it can read (`hierarl.planner.GoalRegion`). None where
        the goal is on state variables, or the world cannot enumerate its states."""
        return None

    def render(self, path: "str | Path", *args: object, **kwargs: object) -> Path:
        """Write the world's `figure(*args, **kwargs)` (a matplotlib `Figure`) to `path`, as
        SVG or PNG by its suffix; a world draws itself by defining `figure`."""
        path = Path(path)
        if path.suffix.lower() not in (".svg", ".png"):
            raise WorldError(f"render path {str(path)!r} must end in .svg or .png")
        self.figure(*args, **kwargs).savefig(path, dpi=100 if path.suffix.lower() == ".png" else None)
        return path

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> int | None:
        """Fewest primitive steps from `state` to a state where `goal` holds (None: unreachable).

        Worlds override this with a closed form where they have one; the default is BFS.
        """
        return self.bfs_min_steps(state, goal)

    def bfs_min_steps(self, state: Sequence[float], goal: GoalValues,
                      max_states: int = 2_000_000) -> int | None:
        """Breadth-first search over `_transition` from `state` until `goal` holds."""
        start = tuple(state)
        if self.goal_holds(start, goal):
            return 0
        seen = {start}
        frontier = deque([(start, 0)])
        n = len(self.effectors)
        while frontier:
            s, depth = frontier.popleft()
            for e in range(n):
                t = self._transition(s, e)
                if t in seen:
                    continue
                if self.goal_holds(t, goal):
                    return depth + 1
                seen.add(t)
                if len(seen) > max_states:
                    raise WorldError(f"{self.name}: BFS gave up after {max_states} states")
                frontier.append((t, depth + 1))
        return None

    def goal_distances(self, goal: GoalValues, starts: Iterable[State]) -> dict[State, int]:
        """Exact steps-to-goal of every state reachable from `starts` (one backward BFS)."""
        import networkx as nx

        graph = nx.DiGraph()
        todo = list({tuple(s) for s in starts})
        seen = set(todo)
        while todo:
            s = todo.pop()
            graph.add_node(s)
            for e in range(len(self.effectors)):
                t = self._transition(s, e)
                if t != s:
                    graph.add_edge(s, t)
                if t not in seen:
                    seen.add(t)
                    todo.append(t)
        sink = ("__goal__",)
        graph.add_edges_from((s, sink) for s in seen if self.goal_holds(s, goal))
        if sink not in graph:
            return {}
        lengths = nx.single_source_shortest_path_length(graph.reverse(copy=False), sink)
        return {s: d - 1 for s, d in lengths.items() if s != sink}

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
