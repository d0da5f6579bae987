"""The named presets at full length on Obtain, over ten seeds (issue #20's targets).

Slow (a few minutes on 2 cores): run with `python -m pytest -m slow -k presets`.
"""

from __future__ import annotations

import numpy as np
import pytest
from joblib import Parallel, delayed

from hierarl.activities import PRESETS
from hierarl.domains.gripper import GripperBlock, obtain
from hierarl.experiments.report import learning_cost
from hierarl.experiments.stats import iqm
from hierarl.experiments.trials import run_trials

pytestmark = pytest.mark.slow

SEEDS = range(10)


def _one(preset: str, seed: int) -> dict:
    result = run_trials(GripperBlock(), obtain, 2000, seed, spec=PRESETS[preset]())
    blocks = result.efficiency_curve(50)
    cost = learning_cost(result.records, 50)
    return {"block10": blocks[9], "last10": float(np.mean(blocks[-10:])),
            "late_failures": sum(not r["success"] for r in result.records if r["trial"] >= 500),
            "cost": np.inf if cost is None else cost}


@pytest.fixture(scope="module")
def runs() -> dict[str, list[dict]]:
    names = ["fast", "default"]
    out = Parallel(n_jobs=2)(delayed(_one)(p, s) for p in names for s in SEEDS)
    return {p: out[i * len(SEEDS):(i + 1) * len(SEEDS)] for i, p in enumerate(names)}


def test_fast_beats_the_plateau_by_trial_500(runs):
    fast = runs["fast"]
    assert iqm([r["block10"] for r in fast]) <= 1.3
    assert iqm([r["last10"] for r in fast]) <= 1.05
    assert iqm([r["cost"] for r in fast]) <= 20_000
    assert sum(r["late_failures"] for r in fast) == 0


def test_default_has_no_failures_after_trial_500(runs):
    assert sum(r["late_failures"] for r in runs["default"]) == 0
    assert iqm([r["last10"] for r in runs["default"]]) <= 1.1
