"""The published result of Utgoff & Cohen (1998), the improved default and the paper's first
(stepwise) control design: `experiments/utgoff_cohen_1998.toml` at full length over 5 seeds,
and `experiments/utgoff_cohen_1998_stepwise.toml` (200 trials, 5 seeds).

Slow (~20 CPU-minutes; run with `python -m pytest -m slow -k reproduction`). The stepwise
configuration has its own spec of 200 trials because about 9 in 10 of its trials end at the
1,000-step cap: 2,000 of them cost ~25 CPU-minutes per seed, two CPU-hours for this test.
"""

from pathlib import Path

import numpy as np
import pytest

from hierarl.experiments.procedures import load_experiment, run_experiment
from hierarl.experiments.results import group_results
from hierarl.experiments.store import RunStore

pytestmark = pytest.mark.slow

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def _rows(spec_file: str, out: Path) -> dict:
    """Per agent: the per-seed final efficiency (last 10 blocks of 50, or every block of a
    shorter run), the first block and the failed trials from trial 500 on."""
    spec = load_experiment(EXPERIMENTS / spec_file, ["seeds=5"])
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


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    return _rows("utgoff_cohen_1998.toml", tmp_path_factory.mktemp("utgoff"))


@pytest.fixture(scope="module")
def stepwise(tmp_path_factory):
    return _rows("utgoff_cohen_1998_stepwise.toml", tmp_path_factory.mktemp("stepwise"))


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


def test_stepwise_control_learns_worse_than_persistent(rows, stepwise):
    # at equal experience (the same 200 trials from the same starts), on every seed
    assert all(s > p for s, p in zip(stepwise["paper-stepwise"]["per_seed"],
                                     stepwise["paper"]["per_seed"]))
    # and after 200 trials it is still worse than persistent control after 2,000, on every seed
    assert stepwise["paper-stepwise"]["last_blocks_mean"] > rows["paper"]["last_blocks_mean"]
    assert all(s > p for s, p in zip(stepwise["paper-stepwise"]["per_seed"],
                                     rows["paper"]["per_seed"]))
