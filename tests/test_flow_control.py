"""The flow-control runner and the energy-conservation belief."""

from __future__ import annotations

import numpy as np
import pytest

from hierarl import SpecError
from hierarl.experiments.flow_control import (FlowControlSpec, ShapeSpec, load, run_flow_control,
                                              summarise)
from hierarl.shaping import BeliefCritic, ContinuityPenalty, CostReward, PotentialShaping
from hierarl.domains.advection.belief import energy_belief
from hierarl.domains.advection.world import Advection


def test_energy_belief_is_zero_for_the_extrapolated_cancelling_control():
    world = Advection()
    belief = energy_belief(world)
    state = world.reset(np.random.default_rng(0))
    control = world.space.index("control")
    assert belief(state, world.apply(0.0)) > 0.0 or abs(state[5]) < 1e-9
    # a wave linear in x over the three probes nearest the actuator: exact extrapolation
    probes = world.positions["probes"]
    fake = tuple(0.1 * x for x in probes) + (0.0, 0.0)
    arriving = 0.1 * world.positions["actuator"]
    after = list(fake)
    after[control] = -world.speed * arriving
    assert belief(fake, tuple(after)) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(SpecError, match="Advection"):
        energy_belief(object())


def test_shape_specs_build_the_declared_rewards():
    world = Advection(n_cells=100)
    assert isinstance(ShapeSpec().build(world, 0.0), CostReward)
    assert isinstance(ShapeSpec(continuity=1.0).build(world, 0.0), ContinuityPenalty)
    both = ShapeSpec(continuity=1.0, belief=2.0).build(world, 0.0)
    assert isinstance(both, BeliefCritic) and isinstance(both.base, ContinuityPenalty)
    assert isinstance(ShapeSpec(potential=1.0).build(world, 0.9), PotentialShaping)


def test_runner_measures_learners_and_controller(tmp_path):
    spec = FlowControlSpec(name="tiny", world={"n_cells": 100}, trials=6, block=2,
                           budgets=[2, 6], seeds=2,
                           learners={"gaussian-negative": ShapeSpec()})
    runs = run_flow_control(spec, tmp_path)
    assert (tmp_path / "runs.jsonl").read_text().count("\n") == 4
    again = run_flow_control(spec)
    assert [r["cost_reduction"] for r in runs] == [r["cost_reduction"] for r in again]
    controller = [r for r in runs if r["label"] == "controller"]
    assert all(max(r["cost_reduction"]) >= 0.95 for r in controller)
    table = summarise(spec, runs)
    assert table.count("\n") == 4 and "controller" in table and "gaussian-negative" in table


def test_spec_file_loads_and_errors_name_the_file(tmp_path):
    spec = load("experiments/flow_control.toml")
    assert "gaussian-negative-belief" in spec.learners and spec.controller
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[learners.a]\nshape = "cubic"\n')
    with pytest.raises(SpecError, match="bad.toml"):
        load(bad)


def test_a_failing_learner_keeps_its_episodes_and_is_labelled():
    spec = FlowControlSpec(name="diverge", world={"n_cells": 100}, trials=4, block=2,
                           budgets=[4], seeds=1, controller=False,
                           learners={"huge": ShapeSpec(shape="linear", scale=1e-9)})
    runs = run_flow_control(spec, n_jobs=2)
    assert runs[0]["error"] is not None and "diverged" in runs[0]["error"]
    assert "1/1 runs diverged or failed" in summarise(spec, runs)


@pytest.mark.slow
def test_controller_reaches_95_percent_before_any_learner_reaches_50():
    """The issue's claim on experiments/flow_control.toml, over 2 seeds (~2 min on 2 cores)."""
    spec = load("experiments/flow_control.toml").model_copy(update={"seeds": 2})
    runs = run_flow_control(spec, n_jobs=2)

    def first(values, level):
        blocks = [np.mean(values[i:i + spec.block]) for i in range(0, len(values), spec.block)]
        return next(((b + 1) * spec.block for b, v in enumerate(blocks) if v >= level), None)

    controller = [first(r["cost_reduction"], 0.95) for r in runs if r["label"] == "controller"]
    learners = [first(r["cost_reduction"], 0.5) for r in runs if r["label"] != "controller"]
    assert None not in controller
    assert all(x is None or x > max(controller) for x in learners)


def test_command_line_overrides_are_validated(capsys):
    from hierarl.experiments.flow_control import main

    with pytest.raises(SpecError, match="gamma"):
        main(["experiments/flow_control.toml", "--set", "gamma='high'"])
    with pytest.raises(SpecError, match="not TOML"):
        main(["experiments/flow_control.toml", "--set", "gamma=[1"])


def test_tile_coded_learner_runs_over_the_mapped_bounds():
    spec = FlowControlSpec(name="tiles", world={"n_cells": 100}, trials=3, block=1,
                           budgets=[3], seeds=1, controller=False, approximator="tiles",
                           learners={"gaussian-negative-belief": ShapeSpec(belief=5.0)})
    (run,) = run_flow_control(spec)
    assert run["error"] is None and len(run["cost_reduction"]) == 3


def test_a_belief_shaped_run_pickles_and_resumes_to_identical_numbers(tmp_path):
    import pickle

    from hierarl.experiments.flow_control import _learner
    from hierarl.activities import HierarchicalQ
    from hierarl.experiments.trials import TrialRun

    spec = FlowControlSpec(name="resume", world={"n_cells": 100}, trials=4,
                           learners={"both": ShapeSpec(belief=5.0, continuity=1.0)})

    def run() -> TrialRun:
        world = spec.build_world()
        agent, qspec = _learner(spec, spec.learners["both"], world)
        return TrialRun(world, HierarchicalQ(agent, qspec), spec.trials, [0, 1],
                        max_steps=world.episode_steps)

    whole = run()
    while not whole.done:
        whole.step()
    part = run()
    part.step(), part.step()
    part.save(tmp_path / "run.pkl")
    resumed = TrialRun.load(tmp_path / "run.pkl")
    while not resumed.done:
        resumed.step()
    measures = [r["measure"] for r in whole.records]
    assert [r["measure"] for r in resumed.records] == measures
    belief = energy_belief(spec.build_world())
    assert pickle.loads(pickle.dumps(belief)) == belief


def test_ppo_learners_are_left_out_where_the_extra_is_missing(monkeypatch):
    from hierarl.extras import EXTRAS

    INSTALL_HINT = EXTRAS["baselines"].install
    from hierarl.experiments.spec import BaselineSpec

    monkeypatch.setattr(BaselineSpec, "missing", classmethod(lambda cls: INSTALL_HINT))
    spec = FlowControlSpec(name="no-extra", world={"n_cells": 100}, trials=2, block=1,
                           budgets=[2], seeds=1,
                           learners={"ppo": ShapeSpec(algorithm="PPO"), "q": ShapeSpec()})
    assert spec.left_out() == {"ppo": INSTALL_HINT}
    runs = run_flow_control(spec)
    assert {r["label"] for r in runs} == {"q", "controller"}
    assert f"Left out (Stable-Baselines3 is not installed): ppo; install it with " \
           f"{INSTALL_HINT}" in summarise(spec, runs)
    assert load("experiments/flow_control_ppo.toml").left_out().keys() == {
        label for label in load("experiments/flow_control_ppo.toml").learners}


def test_the_ppo_settings_must_name_ppo():
    with pytest.raises(ValueError, match="ppo.algorithm must be 'PPO'"):
        FlowControlSpec(name="x", learners={"a": ShapeSpec(algorithm="PPO")},
                        ppo={"algorithm": "DQN"})
