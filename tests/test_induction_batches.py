"""The intersection inducer over rows that arrive in batches (`induction._Intersection`, what a
learned `DifferenceTable` re-induces with as its memory grows): the same conditions and the
same failures left over as the greedy over all rows at once, whatever the batches."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierarl.planner.induction import _EVIDENCE, _box, _Intersection, intersection
from hierarl.state import StateSpace, StateVar

SPACE = StateSpace([StateVar("a", 0, 4), StateVar("b", 0, 4), StateVar("c", 0, 2)])
# 32 variables: 64 faces, whose patterns do not fit in one integer (keyed by their bytes)
WIDE = StateSpace([StateVar("a", 0, 4), StateVar("b", 0, 4), StateVar("c", 0, 2)]
                  + [StateVar(f"v{i}", 0, 1) for i in range(29)])


def _greedy_over_all(successes: np.ndarray, failures: np.ndarray, space: StateSpace = SPACE):
    """The greedy as first written: faces counted over every remaining failure row."""
    if not len(successes):
        return [], []
    width = len(space)
    low, high = successes.min(axis=0), successes.max(axis=0)
    remaining = np.arange(len(failures))
    keep_low, keep_high = np.zeros(width, dtype=bool), np.zeros(width, dtype=bool)
    while remaining.size:
        rest = failures[remaining]
        below, above = rest < low, rest > high
        counts = np.concatenate([below.sum(axis=0), above.sum(axis=0)])
        face = int(np.argmax(counts))
        if counts[face] < _EVIDENCE:
            break
        if face < width:
            keep_low[face] = True
            remaining = remaining[~below[:, face]]
        else:
            keep_high[face - width] = True
            remaining = remaining[~above[:, face - width]]
    box = _box(space, np.where(keep_low, low, space.low), np.where(keep_high, high, space.high))
    return [box], remaining.tolist()


_row = st.tuples(st.integers(0, 4), st.integers(0, 4), st.integers(0, 2))


@pytest.mark.parametrize("space", [SPACE, WIDE], ids=["3 variables", "32 variables"])
@given(rows=st.lists(st.tuples(_row, st.booleans()), max_size=80),
       cuts=st.lists(st.integers(1, 40), max_size=20))
@settings(max_examples=200, deadline=None)
def test_batches_give_the_greedy_over_all_rows(space, rows, cuts):
    """Rows (state, success?) fed in batches of the sizes `cuts` (then the rest), asking for
    the result after every batch as a table does: each answer is the greedy's over the rows
    so far, residue named by the rows' labels. (In the wide space the rows' other variables
    are 0 or, from the row's own numbers, 1.)"""
    if space is WIDE:
        rows = [(r + tuple((r[0] + r[1] + i) % 2 for i in range(29)), ok) for r, ok in rows]
    box = _Intersection(space)
    done = 0
    sizes = [*cuts, len(rows)]
    for size in sizes:
        batch = rows[done:done + size]
        if not batch and done < len(rows):
            continue
        labels = np.arange(done, done + len(batch))
        states = np.array([r for r, _ in batch], dtype=float).reshape(-1, len(space))
        success = np.array([ok for _, ok in batch], dtype=bool)
        box.add(states[success], states[~success], labels[~success])
        done += len(batch)
        so_far = rows[:done]
        s = np.array([r for r, ok in so_far if ok], dtype=float).reshape(-1, len(space))
        f = np.array([r for r, ok in so_far if not ok], dtype=float).reshape(-1, len(space))
        f_labels = [i for i, (_, ok) in enumerate(so_far) if not ok]
        expected, residue = _greedy_over_all(s, f, space)
        conjunctions, got = box.result()
        assert conjunctions == expected
        assert sorted(got.tolist()) == sorted(f_labels[i] for i in residue)
        if done >= len(rows):
            break


@given(rows=st.lists(st.tuples(_row, st.booleans()), max_size=40))
@settings(max_examples=100, deadline=None)
def test_intersection_is_the_greedy_over_all_rows(rows):
    s = np.array([r for r, ok in rows if ok], dtype=float).reshape(-1, len(SPACE))
    f = np.array([r for r, ok in rows if not ok], dtype=float).reshape(-1, len(SPACE))
    conjunctions, residue = intersection(s, f, SPACE)
    expected, expected_residue = _greedy_over_all(s, f)
    assert conjunctions == expected
    assert residue.tolist() == expected_residue
