"""A learner's run is the same on every install: fresh runs against stored golden records.

The golden files (`tests/golden/obtain-<preset>.jsonl`, written by `tests/golden/make_golden.py`)
hold 150 trials of the Obtain hierarchy on the gripper world, seed 0, with the paper's ATI
configuration and with the default one (in both, trees split, so the least squares, the
hyperplane search and EM all run), and every activity's final Q at a probe input (`*.q.json`),
which shows a difference in the last bit that the records show only once it changed a choice.
The approximators compute in `hierarl.approximators.exact` arithmetic, whose every bit depends
only on its inputs, so records and Q values must match field by field and exactly -- ints and
floats alike -- whatever numpy, scipy, scikit-learn, BLAS or CPU the test runs on. (With the
former BLAS arithmetic, on numpy 2.4.6, the paper's run differed from these files at trial 53
and the default run's Q values in the 16th digit.)

This test fails whenever the learner's arithmetic changes, including on purpose. Then, and only
then, regenerate the files with `python tests/golden/make_golden.py` and say why in the commit.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
from make_golden import GOLDEN_PRESETS, golden_path, golden_run, q_path  # noqa: E402


def _first_difference(stored: list[dict], fresh: list[dict]) -> str | None:
    for s, f in zip(stored, fresh):
        fields = sorted(k for k in set(s) | set(f) if s.get(k) != f.get(k))
        if fields:
            return (f"trial {s.get('trial')}: fields {fields} differ: stored "
                    f"{ {k: s.get(k) for k in fields} }, fresh { {k: f.get(k) for k in fields} }")
    if len(stored) != len(fresh):
        return f"{len(stored)} stored records, {len(fresh)} fresh"
    return None


@pytest.mark.parametrize("preset", GOLDEN_PRESETS)
def test_a_fresh_learner_run_reproduces_its_golden_records(preset):
    stored = [json.loads(line) for line in golden_path(preset).read_text().splitlines()]
    fresh, fresh_q = golden_run(preset)
    difference = _first_difference(stored, fresh)
    assert difference is None, difference
    stored_q = json.loads(q_path(preset).read_text())
    changed = {f"{a}/{op}": (stored_q[a][op], fresh_q.get(a, {}).get(op))
               for a in stored_q for op in stored_q[a]
               if stored_q[a][op] != fresh_q.get(a, {}).get(op)}
    assert not changed, f"final Q values differ (stored, fresh): {changed}"
    assert stored_q == fresh_q


def test_the_golden_runs_learn():
    """Guards against a golden file of a broken learner: the stored runs improve, so matching
    them means matching a learning run, not a degenerate one."""
    for preset in GOLDEN_PRESETS:
        records = [json.loads(line) for line in golden_path(preset).read_text().splitlines()]
        first = sum(r["steps"] for r in records[:30])
        last = sum(r["steps"] for r in records[-30:])
        assert last < 0.75 * first, (preset, first, last)
        assert sum(r["success"] for r in records[-30:]) >= 25, preset
