"""Advection in `hierarl compare`: a world judged by its own trial measure (the fraction of the
oracle's cost reduction, higher is better) instead of step efficiency, labelled as such, with
the report's numbers equal to what the run files hold."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hierarl.errors import SpecError
from hierarl.experiments.compare import ComparisonSpec, load_comparison, run_comparison
from hierarl.experiments.report import learning_cost, write_report
from hierarl.experiments.results import COST_REDUCTION, EFFICIENCY, quality_of
from hierarl.domains.advection import AdvectionSpec
from hierarl.experiments.spec import BaselineSpec, CancellingControllerSpec
from hierarl.experiments.store import RunStore
from hierarl.worlds import GripperBlock
from hierarl.domains.advection.world import Advection

AGENTS = {"controller": {"kind": "cancelling-controller"},
          "q": {"kind": "hierarchy", "name": "hierarl.domains.advection.hierarchies:cancel",
                "spec": {"state": "mapped", "approximator": "ObliqueLinearTree",
                         "reward": {"kind": "cost", "shape": "gaussian"}}}}
TINY = {"name": "tiny-advection", "world": {"kind": "advection", "n_cells": 100},
        "agents": AGENTS, "trials": 4, "block": 2, "max_steps": 100, "seeds": 2}


def _metric(page: str, key: str) -> str:
    found = re.search(rf'data-metric="{re.escape(key)}"[^>]*>([^<]*)<', page)
    assert found, key
    return found.group(1)


def test_a_tiny_advection_comparison_reports_what_its_run_files_hold(tmp_path, monkeypatch):
    monkeypatch.setattr(BaselineSpec, "missing", classmethod(lambda cls: "pip install x"))
    spec = ComparisonSpec(**TINY, baselines={"agents": {"ppo": {"kind": "sb3-flow"}}})
    description = run_comparison(spec, tmp_path / "c", n_jobs=1)
    assert description["quality"] == "cost_reduction" and not description["failed"]
    html, md = write_report(tmp_path / "c", tmp_path / "advection.html")
    page = html.read_text()
    runs: dict[str, list] = {}
    for record in RunStore(tmp_path / "c" / "main").results():
        runs.setdefault(record.config["label"], []).append(record)
    assert sorted(runs) == ["controller", "q"]
    for label, records in runs.items():
        finals = []
        for record in records:
            values = [t["measure"]["cost_reduction"] for t in record.trials]
            blocks = [np.mean(values[i:i + 2]) for i in range(0, len(values), 2)]
            finals.append(np.mean(blocks[-10:]))
        assert _metric(page, f"final_mean:{label}") == f"{np.mean(finals):.3f}"
        costs = [learning_cost(r.trials, 2, 0.95, COST_REDUCTION) for r in records]
        expected = "never" if None in costs else f"{np.median(costs):,.0f}"
        assert _metric(page, f"learning_cost:{label}").startswith(expected)
    # labelled as the world's quality, not as efficiency
    assert "Cost reduction curves" in page and "Efficiency curves" not in page
    assert "fraction of the oracle" in page and "minimum steps" not in page
    assert "learning cost (steps until ≥ 0.95 for good)" in page
    assert "Left out (not installed here): ppo" in page
    # rebuilt from the saved runs alone, byte for byte
    again, _ = write_report(tmp_path / "c", tmp_path / "again.html")
    assert again.read_bytes() == html.read_bytes()


def test_the_spec_file_loads_and_declares_the_controller_the_learners_and_ppo():
    spec = load_comparison("experiments/compare_advection.toml")
    assert isinstance(spec.world, AdvectionSpec)
    assert any(isinstance(a, CancellingControllerSpec) for a in spec.agents.values())
    assert [a.kind for a in spec.baselines.agents.values()] == ["sb3-flow"]
    assert spec.max_steps == spec.world.build().episode_steps


def test_adaptation_cases_are_refused_on_a_world_without_a_step_oracle():
    case = {"change": {"name": "goal", "at": 2, "goal": {"cost": 0.0}}}
    with pytest.raises(ValueError, match="adaptation"):
        ComparisonSpec(**TINY, adaptation={"trials": 4, "cases": [case]})


@pytest.mark.parametrize("model, kwargs, field", [
    (AdvectionSpec, {"n_cells": 10}, "n_cells"),
    (CancellingControllerSpec, {"samples": 1}, "samples")])
def test_bad_fields_name_the_field(model, kwargs, field):
    with pytest.raises(ValueError, match=field):
        model(**kwargs)


def test_each_world_has_its_quality():
    assert quality_of(GripperBlock()) is EFFICIENCY
    assert quality_of(Advection(n_cells=100)) is COST_REDUCTION

    class Odd(GripperBlock):
        quality = "happiness"

    with pytest.raises(SpecError, match="happiness"):
        quality_of(Odd())


@given(st.lists(st.floats(-2.0, 1.0), min_size=1, max_size=30), st.integers(1, 5))
def test_learning_cost_counts_the_steps_before_the_quality_stays_at_its_level(values, block):
    trials = [{"steps": 100, "efficiency": None, "measure": {"cost_reduction": v}}
              for v in values]
    cost = learning_cost(trials, block, 0.5, COST_REDUCTION)
    means = [np.mean(values[i:i + block]) for i in range(0, len(values), block)]
    if means[-1] < 0.5:
        assert cost is None
    else:
        first = cost // (100 * block)
        assert cost % (100 * block) == 0
        assert all(m >= 0.5 for m in means[first:])
        assert first == 0 or means[first - 1] < 0.5


def test_learning_cost_reads_efficiency_as_lower_is_better():
    efficiency = [{"steps": 10, "efficiency": e} for e in (3.0, 1.2, 1.0, 1.1)]
    assert learning_cost(efficiency, 1, 1.5, EFFICIENCY) == 10
    reduction = [{"steps": 10, "measure": {"cost_reduction": v}} for v in (0.2, 0.96, 0.99, 0.9)]
    assert learning_cost(reduction, 1, 0.95, COST_REDUCTION) is None
    assert learning_cost(reduction, 1, 0.9, COST_REDUCTION) == 10


def test_the_comparison_json_names_the_quality_and_old_directories_read_as_efficiency(tmp_path):
    spec = ComparisonSpec(**{**TINY, "agents": {"controller": AGENTS["controller"]},
                             "trials": 2, "seeds": 1})
    run_comparison(spec, tmp_path / "c", n_jobs=1)
    meta = json.loads((tmp_path / "c" / "comparison.json").read_text())
    assert meta["quality"] == "cost_reduction"
    meta["quality"] = "joy"
    (tmp_path / "c" / "comparison.json").write_text(json.dumps(meta))
    with pytest.raises(SpecError, match="quality 'joy'"):
        write_report(tmp_path / "c")


def test_the_ppo_spec_builds_the_flow_agent_with_its_shape():
    from hierarl.baselines import SB3Flow
    from hierarl.experiments.spec import FlowBaselineSpec
    from hierarl.shaping import CostReward

    agent = FlowBaselineSpec(reward={"kind": "cost", "shape": "exponential",
                                     "sign": "positive"}, n_steps=64).build()
    assert isinstance(agent, SB3Flow) and agent.continuous and agent.n_steps == 64
    assert agent.reward == CostReward("exponential", "positive")
    with pytest.raises(ValueError, match="algorithm"):
        FlowBaselineSpec(algorithm="DQN")  # a continuous actuator needs PPO
    assert FlowBaselineSpec(algorithm="DQN", continuous=False).build().algorithm == "DQN"
