"""State variables, state spaces, and the paper's mapped (overshoot/undershoot) state.

A state is a tuple (on hot paths) or 1-D array of floats, ordered as its `StateSpace`. User code
names variables (`space.arm_height`), never bare indices.

`MappedState` is the one transformation of the state vector that Utgoff & Cohen allow: every
non-goal variable passes through, every goal variable `s_i` with goal value `g_i` becomes the pair
overshoot `max(s_i - g_i, 0)` and undershoot `max(g_i - s_i, 0)`. Because the goal is folded into
the features, one Q function serves every binding of a goal-parameterized activity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator, Sequence

import numpy as np

from hierarl._transient import Transient
from hierarl.errors import HierarchyError, WorldError

__all__ = ["StateVar", "StateSpace", "MappedState", "Maximize", "Minimize"]


class _Bound:
    """`Maximize` / `Minimize`: a target at a variable's upper / lower bound (a goal value that
    needs no number, so it holds for any range: "the block as high as it goes")."""

    def __init__(self, name: str, upper: bool):
        self._name, self.upper = name, upper

    def __repr__(self) -> str:
        return self._name

    def __reduce__(self) -> str:
        return self._name


Maximize = _Bound("Maximize", upper=True)
Minimize = _Bound("Minimize", upper=False)


@dataclass(frozen=True)
class StateVar:
    """One named state variable with its bounds.

    `discrete` variables take integer values. A goal on a variable holds when its value is
    within `tolerance` of the goal value: 0 (exact, up to float rounding) by default, which a
    continuous variable moved in steps of other sizes can never meet -- declare the precision
    a goal on it needs (e.g. half a step), or an activity with that goal can never end.
    """

    name: str
    low: float
    high: float
    discrete: bool = True
    doc: str = ""
    tolerance: float = 0.0

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise WorldError(f"state variable name {self.name!r} must be a Python identifier")
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise WorldError(
                f"state variable {self.name!r}: bounds must be finite with low < high, "
                f"got low={self.low}, high={self.high}"
            )
        if not (isinstance(self.tolerance, (int, float)) and math.isfinite(self.tolerance)
                and 0 <= self.tolerance < self.high - self.low):
            raise WorldError(f"state variable {self.name!r}: tolerance must be a finite number "
                             f">= 0 and below the span {self.high - self.low:g}, got "
                             f"{self.tolerance!r}")

    @property
    def span(self) -> float:
        """`high - low`, the scale used to normalise mapped features."""
        return self.high - self.low

    def clip(self, value: float) -> float:
        """`value` clipped into `[low, high]`."""
        return min(max(value, self.low), self.high)


class StateSpace:
    """An ordered tuple of `StateVar`s, addressable by name or attribute."""

    def __init__(self, variables: Sequence[StateVar]):
        self.variables: tuple[StateVar, ...] = tuple(variables)
        self._index = {v.name: i for i, v in enumerate(self.variables)}
        if len(self._index) != len(self.variables):
            raise WorldError(f"duplicate state variable names in {[v.name for v in variables]}")
        self.low = np.array([v.low for v in self.variables])
        self.high = np.array([v.high for v in self.variables])

    def __getattr__(self, name: str) -> StateVar:
        # only called for names not found normally; must not touch attributes that may be
        # missing (during unpickling `variables` is not there yet)
        index = self.__dict__.get("_index")
        if index is None:
            raise AttributeError(name)
        if name in index:
            return self.__dict__["variables"][index[name]]
        raise AttributeError(f"state space has no variable {name!r}; it has {list(index)}")

    def __len__(self) -> int:
        return len(self.variables)

    def __iter__(self) -> Iterator[StateVar]:
        return iter(self.variables)

    def __contains__(self, var: object) -> bool:
        name = var.name if isinstance(var, StateVar) else var
        return name in self._index and (not isinstance(var, StateVar) or self[name] == var)

    def __getitem__(self, name: str) -> StateVar:
        return self.variables[self.index(name)]

    def __repr__(self) -> str:
        return f"StateSpace({list(self.variables)!r})"

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.variables]

    def index(self, var: "StateVar | str") -> int:
        """Position of `var` (a `StateVar` or its name); `HierarchyError` naming the valid ones."""
        name = var.name if isinstance(var, StateVar) else var
        try:
            return self._index[name]
        except KeyError:
            raise HierarchyError(
                f"unknown state variable {name!r}; valid variables are {self.names}"
            ) from None

    def as_dict(self, state: Sequence[float]) -> dict[str, float]:
        """The state as `{name: value}`, for records and messages."""
        return {v.name: float(x) for v, x in zip(self.variables, state)}

    def validate(self, state: Sequence[float]) -> None:
        """Raise `WorldError` unless `state` has one in-bounds finite value per variable."""
        if len(state) != len(self.variables):
            raise WorldError(f"state has {len(state)} values, the space has {len(self)}: {self.names}")
        for v, x in zip(self.variables, state):
            if not (math.isfinite(x) and v.low <= x <= v.high):
                raise WorldError(f"{v.name}={x} is outside [{v.low}, {v.high}]")


class MappedState(Transient):
    """The mapped state of one activity: its features and its distance to a goal.

    Parameters
    ----------
    space : StateSpace
    goal_vars : sequence of StateVar or names
        The activity's goal variables; each becomes an (overshoot, undershoot) pair.
    scaled : bool
        Divide every feature by its variable's span (and shift non-goal ones by `low`) so that
        all features lie in [0, 1]. The paper used raw values; scaling keeps one linear unit from
        being dominated by the widest variable.
    tolerance : float
        The goal holds when the distance is at most this (float rounding; a goal variable's
        own `StateVar.tolerance` is a dead zone inside `distance`, see there).
    cache_size : int
        Where every variable is discrete, mapped vectors are memoised by (state, goal), up to
        this many (then the memo starts afresh): the same few states recur endlessly in a
        discrete world, and mapping is a large share of a decision's cost. The cached arrays
        are shared, so callers must not modify them. A pickle (a checkpoint) leaves the memo
        out (`hierarl._transient`); it refills as the run goes on.

    Features are ordered: non-goal variables in space order, then one (over, under) pair per goal
    variable in `goal_vars` order. Without tolerances `distance` is the sum of the mapped goal
    values, i.e. the L1 distance over goal variables, in the variables' own units.
    A goal variable with a `tolerance` adds a dead zone: its term is `max(|s_i - g_i| - tol_i,
    0)`, so the distance is 0 -- and the goal holds -- exactly when every goal variable is
    within its tolerance, and the executors' progress and patience tests need no other rule.
    """

    _transient = ("_memo",)

    def __init__(self, space: StateSpace, goal_vars: Sequence["StateVar | str"], *,
                 scaled: bool = False, tolerance: float = 1e-9, cache_size: int = 200_000):
        self.space = space
        self.goal_index = tuple(space.index(v) for v in goal_vars)
        if len(set(self.goal_index)) != len(self.goal_index):
            raise HierarchyError(f"goal variables repeat: {[space.variables[i].name for i in self.goal_index]}")
        self.other_index = tuple(i for i in range(len(space)) if i not in self.goal_index)
        self.scaled = scaled
        self.tolerance = tolerance
        spans = [space.variables[i].span for i in self.other_index]
        lows = [space.variables[i].low for i in self.other_index]
        for i in self.goal_index:
            spans += [space.variables[i].span] * 2
            lows += [0.0, 0.0]
        self._scale = 1.0 / np.array(spans)
        self._offset = np.array(lows)
        self._pairs = tuple(zip(self.goal_index, range(len(self.goal_index))))
        slack = tuple(space.variables[i].tolerance for i in self.goal_index)
        exact = not any(slack)
        # one and two exact goal variables are the common cases: spelled out, they cost a third
        self._single = self.goal_index[0] if exact and len(self.goal_index) == 1 else None
        self._double = self.goal_index if exact and len(self.goal_index) == 2 else None
        self._slack_pairs = None if exact else tuple(zip(self.goal_index, range(len(self.goal_index)),
                                                         slack))
        self._memo: dict | None = {} if all(v.discrete for v in space) and cache_size else None
        self._cache_size = cache_size

    @property
    def n_features(self) -> int:
        return len(self.other_index) + 2 * len(self.goal_index)

    @property
    def feature_names(self) -> list[str]:
        names = [self.space.variables[i].name for i in self.other_index]
        for i in self.goal_index:
            n = self.space.variables[i].name
            names += [f"{n}_over", f"{n}_under"]
        return names

    def map(self, state: Sequence[float], goal: Sequence[float]) -> np.ndarray:
        """Mapped feature vector of `state` for goal values `goal` (aligned with `goal_vars`).

        `state` and `goal` must be tuples where the memo is on (every variable discrete).
        """
        memo = self._memo
        if memo is None:
            return self._map(state, goal)
        key = (state, goal)
        x = memo.get(key)
        if x is None:
            if len(memo) >= self._cache_size:
                memo.clear()
            x = memo[key] = self._map(state, goal)
            x.flags.writeable = False
        return x

    def _map(self, state: Sequence[float], goal: Sequence[float]) -> np.ndarray:
        feats = [state[i] for i in self.other_index]
        for i, j in self._pairs:
            d = state[i] - goal[j]
            feats.append(d if d > 0.0 else 0.0)
            feats.append(-d if d < 0.0 else 0.0)
        x = np.array(feats, dtype=np.float64)
        if self.scaled:
            x -= self._offset
            x *= self._scale
        return x

    def distance(self, state: Sequence[float], goal: Sequence[float]) -> float:
        """Sum over goal variables of |s_i - g_i| (less each variable's tolerance, at least 0):
        the paper's progress measure."""
        if self._slack_pairs is not None:
            return sum(max(abs(state[i] - goal[j]) - tol, 0.0) for i, j, tol in self._slack_pairs)
        if self._single is not None:
            return abs(state[self._single] - goal[0])
        if self._double is not None:
            i, j = self._double
            return abs(state[i] - goal[0]) + abs(state[j] - goal[1])
        return sum(abs(state[i] - goal[j]) for i, j in self._pairs)

    def achieved(self, state: Sequence[float], goal: Sequence[float]) -> bool:
        """True when the goal holds: the distance is at most `tolerance`."""
        return self.distance(state, goal) <= self.tolerance

    def __repr__(self) -> str:
        goals = [self.space.variables[i].name for i in self.goal_index]
        return f"MappedState(space, goal_vars={goals!r}, scaled={self.scaled})"
