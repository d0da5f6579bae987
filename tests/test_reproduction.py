"""The published result of Utgoff & Cohen (1998), the improved default and the paper's first
(stepwise) control design, at full length: `experiments/utgoff_cohen_1998.toml` over 5 seeds.

Slow (a few minutes on 2 cores): run with `python -m pytest -m slow`.
"""

from pathlib import Path

import numpy as np
import pytest

from hierarl.experiments.procedures import load_experiment, run_experiment
from hierarl.experiments.results import group_results
from hierarl.experiments.store import RunStore

pytestmark = pytest.mark.slow

SPEC = Path(__file__).resolve().parents[1] / "experiments" / "utgoff_cohen_1998.toml"


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    """Per agent: the per-seed final efficiency (last 10 blocks of 50), the first block and
    the failed trials from trial 500 on."""
    out = tmp_path_factory.mktemp("utgoff")
    spec = load_experiment(SPEC, ["seeds=5"])
    assert run_experiment(spec, out, n_jobs=2).ok
    failures: dict[str, int] = {}
    for record in RunStore(out).results():
        label = record.config["label"]
        failures[label] = failures.get(label, 0) + sum(not t["success"]
                                                       for t in record.trials[500:])
    return {r.label: {"per_seed": [f for _, f in sorted(zip(r.seeds, r.final))],
                      "last_blocks_mean": float(r.final.mean()),
                      "falls": bool(np.all(r.curves[:, 0] > r.final)),
                      "failures_after_500": failures[r.label]}
            for r in group_results(RunStore(out), spec.block)}


def test_faithful_preset_settles_near_two_like_the_paper(rows):
    paper = rows["paper"]
    assert 1.4 <= paper["last_blocks_mean"] <= 2.6
    assert paper["falls"]
    assert paper["failures_after_500"] == 0


def test_default_beats_the_paper(rows):
    assert rows["default"]["last_blocks_mean"] <= 1.2
    # once learned, a failure is rare: at most 1 in 5,000 trials after trial 500 (a root
    # Lift/Lower oscillation under gamma 0 can still reach the step cap; docs/design-notes.md)
    assert rows["default"]["failures_after_500"] <= 5 * 1500 / 5000


def test_stepwise_control_learns_worse_than_persistent(rows):
    assert rows["paper-stepwise"]["last_blocks_mean"] > rows["paper"]["last_blocks_mean"]
    assert all(s > p for s, p in zip(rows["paper-stepwise"]["per_seed"], rows["paper"]["per_seed"]))
