"""The flow-shapes procedure (reward shapes and the controller on `Advection`) and the
energy-conservation belief."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from hierarl import SpecError
from hierarl.domains.advection.belief import energy_belief
from hierarl.domains.advection.world import Advection
from hierarl.experiments.procedures import load_experiment, run_experiment, write_summary
from hierarl.experiments.procedures.flow_control import (FLOW_SHAPES, FlowCell, FlowControlSpec,
                                                         QSettings, ShapeSpec)
from hierarl.experiments.store import RunStore
from hierarl.experiments.trials import TrialRun, block_means
from hierarl.shaping import BeliefCritic, ContinuityPenalty, CostReward, PotentialShaping

from _support import resumed_records, without_wall_times


def _curves(out) -> dict[tuple[str, int], list[float]]:
    """(label, seed index) -> the run's cost reduction per episode, for every finished run."""
    return {(r.config["label"], r.config["index"]): [t["measure"]["cost_reduction"]
                                                     for t in r.trials]
            for r in RunStore(out).results()}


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


def test_the_procedure_measures_learners_and_controller(tmp_path):
    spec = FlowControlSpec(name="tiny", world={"n_cells": 100}, trials=6, block=2,
                           budgets=[2, 6], seeds=2,
                           learners={"gaussian-negative": ShapeSpec()})
    result = run_experiment(spec, tmp_path / "a", backend="sequential")
    assert result.ok and len(result.computed) == 4
    run_experiment(spec, tmp_path / "b", backend="sequential")
    runs = _curves(tmp_path / "a")
    assert runs == _curves(tmp_path / "b") and all(len(c) == 6 for c in runs.values())
    assert all(max(runs["controller", k]) >= 0.95 for k in range(2))
    summary = write_summary(spec, tmp_path / "a")
    assert list(summary.data["agents"]) == ["gaussian-negative", "controller"]
    table = next(b for b in summary.document.blocks if hasattr(b, "rows"))
    assert [row[0] for row in table.rows] == ["gaussian-negative", "controller"]
    best = summary.data["agents"]["controller"]["best"]["6"]
    assert best["n"] == 2 and best["mean"] == pytest.approx(np.mean(
        [max(block_means(runs["controller", k], 2)) for k in range(2)]))
    assert "controller" in (tmp_path / "a" / "summary.md").read_text()


def test_seed_index_k_is_the_stream_seed_k_for_every_agent():
    """The stream of seed index k is `SeedSequence([seed, k])`, whatever the agent's label:
    the same forcing sequence for every agent at k (common random numbers)."""
    spec = FlowControlSpec(name="s", trials=2, seed=3, seeds=2,
                           learners={"a": ShapeSpec(), "b": ShapeSpec(sign="positive")})
    cells = FLOW_SHAPES.cells(spec)
    starts = {}
    for cell in cells:
        records: list[dict] = []
        cell.execute(records)
        assert all(r["seed"] == [3, cell.index] for r in records)
        starts.setdefault(cell.index, []).append([r["start"] for r in records])
    assert all(s == group[0] for group in starts.values() for s in group)
    assert starts[0][0] != starts[1][0]


def test_a_cell_stores_only_its_own_config():
    spec = FlowControlSpec(name="own", trials=2, learners={"q": ShapeSpec(),
                                                           "p": ShapeSpec(algorithm="PPO")})
    other = spec.model_copy(update={"name": "renamed", "budgets": [1, 2], "block": 1,
                                    "seeds": 9, "ppo": spec.ppo.model_copy(
                                        update={"n_steps": 64})})
    q = {c.label: c.run_id for c in FLOW_SHAPES.cells(spec) if c.index == 0}
    assert {c.label: c.run_id for c in FLOW_SHAPES.cells(other) if c.index == 0}["q"] == q["q"]
    controller = FlowCell.of(spec, "controller", 0).stored_config()
    assert "q" not in controller and "ppo" not in controller and "shape" not in controller
    assert FlowCell.of(spec.model_copy(update={"alpha": 0.5}), "controller", 0).run_id \
        == FlowCell.of(spec, "controller", 0).run_id


def test_spec_file_loads_and_errors_name_the_file_and_field(tmp_path):
    spec = load_experiment("experiments/flow_control.toml")
    assert "gaussian-negative-belief" in spec.learners and spec.controller
    assert spec.procedure == "flow-shapes" and len(FLOW_SHAPES.cells(spec)) == 11 * 5
    bad = tmp_path / "bad.toml"
    bad.write_text('procedure = "flow-shapes"\nname = "x"\n[learners.a]\nshape = "cubic"\n')
    with pytest.raises(SpecError, match=r"bad.toml(.|\n)*learners.a.shape"):
        load_experiment(bad)
    bad.write_text('procedure = "flow-shapes"\nname = "x"\n[learners.controller]\n')
    with pytest.raises(SpecError, match="learners.controller"):
        load_experiment(bad)


def test_overrides_are_validated():
    """`hierarl run --set` (the old runner's `--set`); a value that is not TOML is now taken as
    a bare string, as every `hierarl run` override is, so it fails on the field's type."""
    with pytest.raises(SpecError, match="gamma"):
        load_experiment("experiments/flow_control.toml", ["gamma='high'"])
    with pytest.raises(SpecError, match="gamma"):
        load_experiment("experiments/flow_control.toml", ["gamma=[1"])
    with pytest.raises(SpecError, match="budgets"):
        load_experiment("experiments/flow_control.toml", ["budgets=[]"])
    assert load_experiment("experiments/flow_control.toml", ["gamma=0.9"]).gamma == 0.9


def test_a_failing_learner_keeps_its_episodes_and_is_labelled(tmp_path):
    spec = FlowControlSpec(name="diverge", world={"n_cells": 100}, trials=4, block=2,
                           budgets=[4], seeds=1, controller=False,
                           learners={"huge": ShapeSpec(shape="linear", scale=1e-9)})
    result = run_experiment(spec, tmp_path, backend="loky", n_jobs=2)
    assert result.ok  # a divergence is a result of the spec: the cell completes
    (record,) = RunStore(tmp_path).results()
    assert record.summary["error"] is not None and "diverged" in record.summary["error"]
    assert record.summary["episodes"] == len(record.trials) < 4
    summary = write_summary(spec, tmp_path)
    assert summary.data["agents"]["huge"]["failed"] == 1
    assert "1/1 runs diverged or failed" in (tmp_path / "summary.md").read_text()


@pytest.mark.slow
def test_controller_reaches_95_percent_before_any_learner_reaches_50(tmp_path):
    """The issue's claim on experiments/flow_control.toml, over 2 seeds (~2 min on 2 cores)."""
    spec = load_experiment("experiments/flow_control.toml", ["seeds=2"])
    run_experiment(spec, tmp_path, n_jobs=2)
    runs = _curves(tmp_path)

    def first(values, level):
        blocks = block_means(values, spec.block)
        return next(((b + 1) * spec.block for b, v in enumerate(blocks) if v >= level), None)

    controller = [first(c, 0.95) for (label, _), c in runs.items() if label == "controller"]
    learners = [first(c, 0.5) for (label, _), c in runs.items() if label != "controller"]
    assert len(controller) == 2 and None not in controller
    assert len(learners) == 20 and all(x is None or x > max(controller) for x in learners)


def test_tile_coded_learner_runs_over_the_mapped_bounds():
    spec = FlowControlSpec(name="tiles", world={"n_cells": 100}, trials=3, block=1,
                           budgets=[3], seeds=1, controller=False, approximator="tiles",
                           learners={"gaussian-negative-belief": ShapeSpec(belief=5.0)})
    (cell,) = FLOW_SHAPES.cells(spec)
    records: list[dict] = []
    summary, _ = cell.execute(records)
    assert summary["error"] is None and len(records) == 3
    assert all(np.isfinite(r["measure"]["cost_reduction"]) for r in records)


def test_a_belief_shaped_run_pickles_and_resumes_to_identical_numbers(tmp_path):
    shape = ShapeSpec(belief=5.0, continuity=1.0)

    def run() -> TrialRun:
        world = Advection(n_cells=100)
        return TrialRun(world, QSettings().learner(shape, world, 4), 4, [0, 1],
                        max_steps=world.episode_steps)

    whole = run()
    while not whole.done:
        whole.step()
    resumed = resumed_records(run, 2, tmp_path / "run.pkl")
    assert [r["measure"] for r in resumed] == [r["measure"] for r in whole.records]
    assert without_wall_times(resumed) == without_wall_times(whole.records)
    belief = energy_belief(Advection(n_cells=100))
    assert pickle.loads(pickle.dumps(belief)) == belief


def test_ppo_learners_are_left_out_where_the_extra_is_missing(monkeypatch, tmp_path):
    from hierarl.experiments.spec import BaselineSpec
    from hierarl.extras import EXTRAS

    hint = EXTRAS["baselines"].install
    monkeypatch.setattr(BaselineSpec, "missing", classmethod(lambda cls: hint))
    spec = FlowControlSpec(name="no-extra", world={"n_cells": 100}, trials=2, block=1,
                           budgets=[2], seeds=1,
                           learners={"ppo": ShapeSpec(algorithm="PPO"), "q": ShapeSpec()})
    assert spec.left_out() == {"ppo": hint}
    assert {c.label for c in FLOW_SHAPES.cells(spec)} == {"q", "controller"}
    run_experiment(spec, tmp_path, backend="sequential")
    write_summary(spec, tmp_path)
    assert f"Left out (Stable-Baselines3 is not installed): ppo; install it with {hint}" \
        in (tmp_path / "summary.md").read_text()
    ppo = load_experiment("experiments/flow_control_ppo.toml")
    assert ppo.left_out().keys() == set(ppo.learners)
    assert {c.label for c in FLOW_SHAPES.cells(ppo)} == {"controller"}


def test_the_ppo_settings_must_name_ppo():
    with pytest.raises(ValueError, match="ppo.algorithm must be 'PPO'"):
        FlowControlSpec(name="x", learners={"a": ShapeSpec(algorithm="PPO")},
                        ppo={"algorithm": "DQN"})
