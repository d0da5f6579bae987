"""The comparison report (`write_report`): built from a small comparison directory of REAL runs
(a sweep for the main and sensitivity stores, trial runs tagged before/after a goal change for
the adaptation store, a trained policy pickle), then checked against the run files."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from hierarl.activities import PersistentExecutor, QSpec
from hierarl.activities.hierarchy import Hierarchy
from hierarl.approximators import LinearLMS
from hierarl.errors import SpecError
from hierarl.examples import obtain
from hierarl.experiments.agents import PlannerFactory
from hierarl.experiments.report import write_report
from hierarl.experiments.results import group_results
from hierarl.experiments.spec import ExperimentSpec
from hierarl.experiments.store import RunStore, RunWriter, run_id
from hierarl.experiments.sweep import run_sweep
from hierarl.experiments.trials import TrialRun
from hierarl.worlds import GripperBlock

WORLD = {"kind": "gripper", "start_distance": [1, 6], "start_arm": [0, 4]}
AGENTS = {"q": {"kind": "hierarchy", "spec": {"approximator": "LinearLMS"}},
          "plan": {"kind": "planner", "mode": "declared"}}
BLOCK, TRIALS, AT = 10, 30, 20
NEW_GOAL = {"gripping": 1, "block_elevation": 10.0}


def _world() -> GripperBlock:
    return GripperBlock(start_distance=(1, 6), start_arm=(0, 4))


def _adaptation_store(directory: Path, seeds: int = 2, after: int = 20) -> None:
    """Runs of both agents trained AT trials on the paper's goal, then `after` trials on
    NEW_GOAL (the hierarchy keeps its learners, the planner gets the new goal), written as
    `hierarl compare` does: one run per agent and seed, trials tagged with their phase."""
    spec = QSpec(approximator=LinearLMS)
    for label in ("q", "plan"):
        for seed in range(seeds):
            world = _world()
            agent = obtain(world) if label == "q" else PlannerFactory("declared")
            before = TrialRun(world, agent, AT, seed, spec=spec if label == "q" else None)
            while not before.done:
                before.step()
            if label == "q":
                changed = PersistentExecutor(Hierarchy(obtain(world, elevation=10), world), spec,
                                             np.random.default_rng([seed, 1]))
                changed.adopt_learners(before.executor)
            else:
                changed = before.executor
                changed.goal = dict(NEW_GOAL)
            rest = TrialRun(world, lambda w, rng, max_steps: changed, after, [seed, 1])
            while not rest.done:
                rest.step()
            config = {"label": label, "point": {},
                      "change": {"at": AT, "name": "goal: lift only to 10"}}
            with RunWriter(directory, run_id(config, seed), config, seed) as writer:
                writer.write_trials([{**r, "phase": "before"} for r in before.records])
                writer.write_trials([{**r, "trial": AT + r["trial"], "phase": "after"}
                                     for r in rest.records])
                writer.finish(None)


def build_comparison(root: Path) -> Path:
    """A whole comparison directory as `hierarl compare` writes it, small enough for a test."""
    base = {"world": WORLD, "agents": AGENTS, "trials": TRIALS, "block": BLOCK, "seeds": 2}
    run_sweep(ExperimentSpec.model_validate({"name": "main", **base}), root / "main",
              backend="sequential")
    # q_limit 0.5 is below one step's distance reduction: those runs diverge at once
    sens = {**base, "agents": {"q": AGENTS["q"]},
            "sweep": {"agents.q.spec.alpha": [0.1, 0.3], "agents.q.spec.q_limit": [1e6, 0.5]}}
    run_sweep(ExperimentSpec.model_validate({"name": "sensitivity", **sens}), root / "sensitivity",
              backend="sequential")
    _adaptation_store(root / "adapt-lift")
    world = _world()
    policy = TrialRun(world, obtain(world), TRIALS, [0, 0], spec=QSpec(approximator=LinearLMS))
    while not policy.done:
        policy.step()
    (root / "policies").mkdir()
    policy.save(root / "policies" / "q.pkl")
    (root / "comparison.json").write_text(json.dumps({
        "schema": 1, "name": "test comparison", "world": "gripper, start distance 1-6",
        "block": BLOCK, "main": "main", "sensitivity": "sensitivity",
        "adaptations": [{"name": "goal: lift only to 10", "dir": "adapt-lift", "kind": "goal",
                         "at": AT, "description": "the goal becomes block_elevation = 10"}],
        "policies": {"q": "policies/q.pkl"},
        "plan_start": {"aperture": 7, "gripping": -1, "arm_height": 3, "distance": 5,
                       "block_elevation": 0},
        "timing": {"wall_seconds": 12.5}}))
    return root


@pytest.fixture(scope="module")
def comparison(tmp_path_factory) -> Path:
    return build_comparison(tmp_path_factory.mktemp("comparison"))


@pytest.fixture(scope="module")
def report(comparison) -> tuple[Path, Path]:
    return write_report(comparison, comparison / "report.html")
