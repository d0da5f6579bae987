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
    if not len(successes):
        return _no_evidence()
    width = len(space)
    low, high = successes.min(axis=0), successes.max(axis=0)
    remaining = np.arange(len(failures))
    keep_low = np.zeros(width, dtype=bool)
    keep_high = np.zeros(width, dtype=bool)
    while remaining.size:
        rest = failures[remaining]
        below, above = rest < low, rest > high
        counts = np.concatenate([below.sum(axis=0), above.sum(axis=0)])
        face = int(np.argmax(counts))
        if counts[face] < _EVIDENCE:
            break  # no face excludes two of the rest: they stay exceptions (states)
        if face < width:
            keep_low[face] = True
            remaining = remaining[~below[:, face]]
        else:
            keep_high[face - width] = True
            remaining = remaining[~above[:, face - width]]
    lows = np.where(keep_low, low, space.low)
    highs = np.where(keep_high, high, space.high)
    return [_box(space, lows, highs)], remaining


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
