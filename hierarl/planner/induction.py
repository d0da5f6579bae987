"""Inducing an effect's preconditions from the pre-states where it did and did not occur.

Both methods take the successes `S` (pre-states where the effect occurred) and the failures `F`
(pre-states where its operator was applied and it did not), one row per state, and return
conjunctions of `Precondition`s (an effect holds where any of them holds) plus the failures
that no conjunction excludes (the table remembers those states as exceptions).

* `intersection`: the intersection of the successful pre-states, i.e. for every variable the
  range of values seen when the effect happened (the most specific conjunction that covers every
  success), refined by the failures: of the box's faces, only those needed to exclude a failure
  are kept, chosen greedily, the face that excludes most remaining failures first. So a
  variable that never mattered in any failure is dropped, and values never seen generalise
  (`arm+1` raises the arm at every height below 20, not just those met so far), while a
  surprise adds a failure, and failures add the face that excludes them: a face must exclude
  at least two (`_EVIDENCE`), and a failure no such face excludes is left over (the table
  excepts its state once the failure repeats there).
* `tree`: a scikit-learn `DecisionTreeClassifier` grown to purity over successes against
  failures; every leaf that predicts the effect becomes one conjunction (the path's thresholds,
  made integral for discrete variables), so a disjunctive condition becomes several effects.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from hierarl.planner.conditions import Precondition
from hierarl.state import StateSpace

__all__ = ["intersection", "decision_tree", "INDUCERS"]

Conjunctions = list[tuple[Precondition, ...]]
Inducer = Callable[[np.ndarray, np.ndarray, StateSpace], tuple[Conjunctions, np.ndarray]]


def _number(x: float) -> float:
    """`x` as an int where it is integral, so that conditions read `distance >= 1`."""
    return int(x) if float(x).is_integer() else float(x)


def _box(space: StateSpace, low: np.ndarray, high: np.ndarray) -> tuple[Precondition, ...]:
    """The conjunction `low <= x <= high`, leaving out faces at the variables' own bounds."""
    conditions = []
    for var, lo, hi in zip(space, low, high):
        if lo == hi:
            conditions.append(Precondition(var.name, "==", _number(lo)))
            continue
        if lo > var.low:
            conditions.append(Precondition(var.name, ">=", _number(lo)))
        if hi < var.high:
            conditions.append(Precondition(var.name, "<=", _number(hi)))
    return tuple(conditions)


def _no_evidence() -> tuple[Conjunctions, np.ndarray]:
    """No conjunction for an effect that no remembered pre-state supports any more (the world
    changed and every state where it occurred has since shown another outcome): the effect is
    dropped until it is seen again."""
    return [], np.arange(0)


_EVIDENCE = 2
"""The failures a face of the box must exclude to become a precondition. One failure is left to
the table instead (an exception of its own state, `DifferenceTable.confirmations`): a child
activity still learning may fail once where its operator works (the arm's child that ran out
of patience at distance 0 made `distance >= 6` a precondition of every rise), and a planner
that believes such a face never applies the operator outside it again, so nothing would ever
refute it."""


def intersection(successes: np.ndarray, failures: np.ndarray,
                 space: StateSpace) -> tuple[Conjunctions, np.ndarray]:
    """The successes' bounding box, cut down to the faces that exclude failures (greedy)."""
    box = _Intersection(space)
    box.add(successes, failures, np.arange(len(failures)))
    return box.result()


class _Rows:
    """A growing 2-D array of rows with their labels (capacity doubled as it fills, so that
    appending a row costs the row, not the array)."""

    def __init__(self, width: int):
        self._rows = np.empty((16, width))
        self._labels = np.empty(16, dtype=np.intp)
        self.n = 0

    def append(self, rows: np.ndarray, labels: np.ndarray) -> None:
        end = self.n + len(rows)
        if end > len(self._rows):
            size = max(end, 2 * len(self._rows))
            self._rows = np.concatenate([self._rows[:self.n], np.empty(
                (size - self.n, self._rows.shape[1]))])
            self._labels = np.concatenate([self._labels[:self.n], np.empty(
                size - self.n, dtype=np.intp)])
        self._rows[self.n:end], self._labels[self.n:end] = rows, labels
        self.n = end

    @property
    def rows(self) -> np.ndarray:
        return self._rows[:self.n]

    @property
    def labels(self) -> np.ndarray:
        return self._labels[:self.n]


class _Intersection:
    """`intersection` over rows that arrive in batches, each `add` costing its batch rather
    than every row so far: a learned table re-induces an effect's conditions whenever its
    operator meets a new pre-state, and recomputing over the whole memory each time was most of
    a plan-learned agent's time on the fetch world (16,596 inductions over 4,800 rows on
    average in one run; the agent's memory grows by a row in most steps).

    Why the result equals `intersection` over all rows added: the box is the successes' min
    and max, which batches update exactly; and the greedy choice of faces depends on a failure
    only through which faces it lies beyond (its *pattern*), so it runs on the distinct
    patterns with their counts -- the same integer counts per face, the same first-maximum
    choice, the same failures left over. The patterns are regrouped only when a success
    widens the box. `add` takes row labels for the failures, and `result` names the residue by
    them (for `intersection`, their indices).

    And the greedy is not run again for new failures that all lie beyond the first face it
    chose: that face gains each of them and no other face gains more, so it is still the first
    maximum; it excludes them, and the rest of the greedy sees the same failures as before, so
    the faces and the residue stay what they were. (Most new failures of a learned effect are
    of that kind: states where the face that mattered first -- holding the block, say -- does
    not hold.)
    """

    def __init__(self, space: StateSpace):
        self.space = space
        self.low: np.ndarray | None = None  # the successes' box; None before the first
        self.high: np.ndarray | None = None
        self._failures = _Rows(len(space))
        self._group = np.empty(16, dtype=np.intp)  # each failure's pattern
        self._patterns = np.empty((0, 2 * len(space)), dtype=bool)
        self._counts = np.empty(0, dtype=np.intp)
        self._ids: dict[int | bytes, int] = {}
        self._bits = (1 << np.arange(2 * len(space), dtype=np.int64)
                      if 2 * len(space) <= 62 else None)
        self._result: tuple[Conjunctions, np.ndarray] | None = None
        self._first: int | None = None  # the first face the greedy chose (None: none)

    def add(self, successes: np.ndarray, failures: np.ndarray, labels: np.ndarray) -> None:
        """More rows: successes (pre-states where the effect occurred) and failures, with
        the failures' labels."""
        widened = False
        if len(successes):
            low, high = successes.min(axis=0), successes.max(axis=0)
            if self.low is not None:
                low, high = np.minimum(self.low, low), np.maximum(self.high, high)
            widened = not (self.low is not None and np.array_equal(low, self.low)
                           and np.array_equal(high, self.high))
            self.low, self.high = low, high
        start = self._failures.n
        if len(failures):
            self._failures.append(failures, labels)
        if self.low is None:
            return
        if widened:  # every failure's pattern may have changed
            self._ids.clear()
            self._patterns = self._patterns[:0]
            self._counts = self._counts[:0]
            self._classify(0)
        elif len(failures):
            beyond = self._classify(start)
            if self._first is not None and bool(beyond[:, self._first].all()):
                return  # beyond the first face: the same faces, the same residue
        else:
            return
        self._result = None

    def _classify(self, start: int) -> np.ndarray:
        """The pattern of every failure from `start` on: the faces of the box it lies beyond
        (returned, a row per failure)."""
        failures = self._failures.rows[start:]
        beyond = np.concatenate([failures < self.low, failures > self.high], axis=1)
        # a pattern's key: its bits as one integer (its bytes where they do not fit in one)
        keys = (beyond @ self._bits if self._bits is not None
                else np.packbits(beyond, axis=1))
        if len(keys) <= 32:  # a few new failures: np.unique costs more than it saves
            distinct, first = keys, np.arange(len(keys))
            inverse = first
        else:  # each distinct pattern once
            distinct, first, inverse = np.unique(keys, return_index=True, return_inverse=True,
                                                 axis=None if self._bits is not None else 0)
        order = np.argsort(first, kind="stable")  # ids in the order failures first show them
        ids = np.empty(len(distinct), dtype=np.intp)
        new: list[np.ndarray] = []
        for u in order.tolist():
            key = int(distinct[u]) if self._bits is not None else bytes(distinct[u])
            group = self._ids.get(key)
            if group is None:
                group = self._ids[key] = len(self._ids)
                new.append(beyond[first[u]])
            ids[u] = group
        groups = ids[inverse.reshape(-1)]
        if new:
            self._patterns = np.concatenate([self._patterns, np.array(new)])
            self._counts = np.concatenate([self._counts, np.zeros(len(new), dtype=np.intp)])
        np.add.at(self._counts, groups, 1)
        if len(self._group) < self._failures.n:
            self._group = np.concatenate([self._group[:start], np.empty(
                2 * self._failures.n - start, dtype=np.intp)])
        self._group[start:self._failures.n] = groups
        return beyond

    def result(self) -> tuple[Conjunctions, np.ndarray]:
        """(the conjunctions, the labels of the failures no kept face excludes)."""
        if self.low is None:
            return _no_evidence()
        if self._result is None:
            width = len(self.space)
            patterns, counts = self._patterns, self._counts
            alive = np.ones(len(counts), dtype=bool)
            keep = np.zeros(2 * width, dtype=bool)
            self._first = None
            while alive.any():
                per_face = counts[alive] @ patterns[alive]
                face = int(np.argmax(per_face))
                if per_face[face] < _EVIDENCE:
                    break  # no face excludes two of the rest: they stay exceptions (states)
                keep[face] = True
                alive &= ~patterns[:, face]
                if self._first is None:
                    self._first = face
            lows = np.where(keep[:width], self.low, self.space.low)
            highs = np.where(keep[width:], self.high, self.space.high)
            self._result = ([_box(self.space, lows, highs)],
                            self._failures.labels[alive[self._group[:self._failures.n]]])
        return self._result


class _Refit:
    """Any inducer over rows that arrive in batches, recomputed over all of them when the
    result is asked for (the tree's induction has no cheaper update); rows keep the order they
    were added in, which is what the inducer saw when it was given all rows at once."""

    def __init__(self, space: StateSpace, inducer: "Inducer"):
        self.space, self.inducer = space, inducer
        self._successes = _Rows(len(space))
        self._failures = _Rows(len(space))

    def add(self, successes: np.ndarray, failures: np.ndarray, labels: np.ndarray) -> None:
        self._successes.append(successes, np.zeros(len(successes), dtype=np.intp))
        self._failures.append(failures, labels)

    def result(self) -> tuple[Conjunctions, np.ndarray]:
        conjunctions, residue = self.inducer(self._successes.rows, self._failures.rows,
                                             self.space)
        return conjunctions, self._failures.labels[residue]


def decision_tree(successes: np.ndarray, failures: np.ndarray,
                  space: StateSpace) -> tuple[Conjunctions, np.ndarray]:
    """One conjunction per leaf of a pure decision tree that predicts the effect."""
    from sklearn.tree import DecisionTreeClassifier

    if not len(successes):
        return _no_evidence()
    if not len(failures):
        return [()], np.arange(0)
    x = np.vstack([successes, failures])
    y = np.r_[np.ones(len(successes), dtype=int), np.zeros(len(failures), dtype=int)]
    classifier = DecisionTreeClassifier(random_state=0).fit(x, y)
    tree = classifier.tree_
    discrete = [v.discrete for v in space]
    conjunctions: Conjunctions = []

    def visit(node: int, low: np.ndarray, high: np.ndarray) -> None:
        left, right = tree.children_left[node], tree.children_right[node]
        if left == right:  # a leaf
            if np.argmax(tree.value[node][0]) == 1:
                conjunctions.append(_box(space, low, high))
            return
        i, t = tree.feature[node], tree.threshold[node]
        cut = math.floor(t) if discrete[i] else t
        go_left, go_right = high.copy(), low.copy()
        go_left[i] = min(high[i], cut)
        go_right[i] = max(low[i], cut + 1 if discrete[i] else cut)
        visit(left, low, go_left)
        visit(right, go_right, high)

    visit(0, space.low.astype(float), space.high.astype(float))
    residue = np.flatnonzero(classifier.predict(failures) == 1)
    return conjunctions, residue


INDUCERS: dict[str, Inducer] = {"intersection": intersection, "tree": decision_tree}
"""Precondition induction methods by the name `DifferenceTable(preconditions=...)` takes."""


def _incremental(method: str, space: StateSpace) -> "_Intersection | _Refit":
    """The inducer `method` as an object that takes rows in batches (`add`) and gives what
    the inducer gives for all of them at once (`result`): `_Intersection` for the
    intersection, which updates cheaply, `_Refit` for any other."""
    if method == "intersection":
        return _Intersection(space)
    return _Refit(space, INDUCERS[method])
