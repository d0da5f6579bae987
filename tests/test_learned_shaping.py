"""`LearnedShaping`: the paper's L (features; the least-squares and gradient fits; the bound; the
frozen initializer), the greedy-policy returns it regresses, and the shaping-transfer procedure
on a small spec."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from hierarl.errors import SpecError
from hierarl.experiments.procedures import run_experiment, summarize, write_summary
from hierarl.experiments.stats import p_below
from hierarl.experiments.procedures.shaping_transfer import (SHAPING_TRANSFER, ShapingCell,
                                                             ShapingTransferSpec, UniformCell)
from hierarl.shaping import LearnedShaping, greedy_values, sense_ahead
from hierarl.domains.rod import generate_rod_task
from hierarl.worlds import GripperBlock, RodPositioning, World


def test_parameter_counts_are_the_papers():
    assert LearnedShaping(5, "linear").weights.shape == (6,)
    assert LearnedShaping(5, "quadratic").weights.shape == (11,)
    assert not LearnedShaping(5).weights.any()          # all parameters start at 0


@settings(max_examples=10, deadline=None)
@given(st.lists(st.floats(-100, 100), min_size=6, max_size=6), st.integers(0, 2**31))
def test_gradient_descent_recovers_a_linear_target(true_w, seed):
    rng = np.random.default_rng(seed)
    c = rng.uniform(0, 1, size=(100, 5))
    v = true_w[0] + c @ np.array(true_w[1:])
    shaping = LearnedShaping(5, "linear", fit="gradient", step_size=0.1, epochs=100)
    shaping.fit(c, v, rng)
    assert np.abs(shaping.predict(c) - v).max() < 1e-3 * (1 + np.abs(v).max())


def test_one_sample_step_is_the_lms_rule():
    shaping = LearnedShaping(2, "quadratic", fit="gradient", step_size=0.001, epochs=1)
    shaping.fit(np.array([[0.5, 2.0]]), np.array([10.0]), np.random.default_rng(0))
    phi = np.array([1.0, 0.5, 2.0, 0.25, 4.0])
    assert shaping.weights == pytest.approx(0.001 * 10.0 * phi)
    assert shaping.tasks_fitted == 1


def test_initializer_is_frozen_and_reads_ahead():
    world = RodPositioning(20, start=(2, 2, 0), target=(15, 15))
    shaping = LearnedShaping(5, "linear")
    shaping.weights = np.array([1.0, 100.0, 0.0, 0.0, 0.0, 0.0])
    init = shaping.initializer()
    shaping.weights[:] = 0.0                                   # later training: no effect
    row = init(world, (2, 2, 0))
    assert row == pytest.approx(1.0 + 100.0 * world.agent_space_ahead((2, 2, 0))[:, 0])
    # toward the homing beacon on the target looks better than away from it
    assert row[0] > row[1]


def test_sense_ahead_falls_back_to_the_model():
    class NoAhead(RodPositioning):
        """A world with an agent-space and no `agent_space_ahead` of its own (World's None)."""

        agent_space_names = ("a",)
        agent_space_ahead = World.agent_space_ahead

        def __init__(self):
            super().__init__()
            self.world = RodPositioning()

        def agent_space(self, state):
            return self.world.agent_space(state)[:1]

    w = NoAhead()
    got = sense_ahead(w, (2, 2, 0))
    assert got.shape == (4, 1)
    assert got[2, 0] == w.world.agent_space(w.world.model((2, 2, 0), 2))[0]


@settings(max_examples=20, deadline=None)
@given(st.lists(st.floats(-1000, 1000), min_size=11, max_size=11), st.integers(0, 2**31))
def test_least_squares_recovers_a_known_value_function(true_w, seed):
    rng = np.random.default_rng(seed)
    c = rng.uniform(0.9, 1.0, size=(300, 5))               # a narrow band, as in a 10x10 task
    phi = np.concatenate([np.ones((300, 1)), c, c ** 2], axis=1)
    v = phi @ np.array(true_w)
    shaping = LearnedShaping(5, "quadratic", bounded=False)
    shaping.fit(c, v, rng)
    probe = rng.uniform(0.9, 1.0, size=(50, 5))
    truth = np.concatenate([np.ones((50, 1)), probe, probe ** 2], axis=1) @ np.array(true_w)
    assert np.abs(shaping.predict(probe) - truth).max() < 1e-2 * (1 + np.abs(v).max())


def test_least_squares_pools_every_task_so_far():
    rng = np.random.default_rng(3)
    c = rng.uniform(0, 1, size=(200, 5))
    v = 100 + c @ np.array([500.0, -20, 3, 0, 7]) + rng.normal(0, 5, 200)
    stepwise, at_once = LearnedShaping(5), LearnedShaping(5)
    stepwise.fit(c[:100], v[:100], rng)
    stepwise.fit(c[100:], v[100:], rng)
    at_once.fit(c, v, rng)
    assert stepwise.weights == pytest.approx(at_once.weights)
    assert stepwise.tasks_fitted == 2 and stepwise.value_range == at_once.value_range


def test_bounded_predictions_stay_in_the_range_of_values_fitted():
    rng = np.random.default_rng(0)
    c = rng.uniform(0.95, 1.0, size=(100, 5))
    v = 1000 - 20_000 * (1 - c[:, 0])                       # steep, as along a learned path
    bounded, free = LearnedShaping(5), LearnedShaping(5, bounded=False)
    bounded.fit(c, v, rng)
    free.fit(c, v, rng)
    far = np.full((1, 5), 0.3)                              # a 40x40 test task's far corner
    assert free.predict(far)[0] < -100                      # below the value of looping forever
    assert bounded.predict(far)[0] == pytest.approx(v.min())
    inside = c[:10]
    assert bounded.predict(inside) == pytest.approx(free.predict(inside))
    init = bounded.initializer()
    world = RodPositioning(12, start=(0, 0, 0), target=(10, 10))
    row = init(world, (0, 0, 0))
    assert np.all(row >= v.min() - 1e-9) and np.all(row <= v.max() + 1e-9)


def test_one_training_task_cannot_tell_the_beacons_apart():
    """Every signal is 1 - |tip - beacon|^2 / 60^2 in a 10x10 task (no beacon is out of range),
    so [1, c] spans only {1, x, y, |tip|^2}: two directions of the six weights are undetermined
    by one task's data, and identified once a second task moves the distractors."""
    rng = np.random.default_rng(5)
    tasks = [generate_rod_task(rng, 10, "homing") for _ in range(2)]
    mats = [np.column_stack([np.ones(t._free.sum()), t._sense[t._free]]) for t in tasks]
    assert np.linalg.matrix_rank(mats[0], tol=1e-9) == 4
    assert np.linalg.matrix_rank(np.vstack(mats), tol=1e-9) == 6


def test_greedy_values_are_the_greedy_policys_returns():
    world = RodPositioning(8, start=(1, 1, 0), target=(6.0, 6.0))
    depth = world.goal_depths()

    def toward_goal(state):                                 # the optimal policy, by the oracle
        nxt = [world.model(state, e) for e in range(4)]
        return -np.array([depth[world._row(s)] if depth[world._row(s)] >= 0 else 10**6
                          for s in nxt], dtype=float)

    states = [s for s in world._states if world.pose_free(s)][::7]
    kept, values = greedy_values(world, toward_goal, states, gamma=0.99, step_reward=-1.0,
                                 goal_reward=1000.0)
    assert kept and len(kept) == len([s for s in states if depth[world._row(s)] > 0])
    for s, v in zip(kept, values):
        d = int(depth[world._row(s)])
        assert v == pytest.approx(1000.0 * 0.99 ** (d - 1) - sum(0.99 ** i for i in range(d - 1)))
    # a policy that only ever moves forward runs into a wall and stays: no return, dropped
    stuck, _ = greedy_values(world, lambda s: np.array([1.0, 0, 0, 0]), [(4, 1, 18)],
                             gamma=0.99, step_reward=-1.0, goal_reward=1000.0)
    assert stuck == []
    assert world.state == world.start                       # the world itself is not stepped


def test_the_papers_reading_stays_available_by_name():
    paper = LearnedShaping.konidaris_barto_2006()
    assert (paper.fit_method, paper.step_size, paper.epochs, paper.bounded) == (
        "gradient", 0.001, 1, False)
    assert paper.weights.shape == (6,) and not paper.weights.any()
    spec = ShapingTransferSpec(fits=["konidaris-barto-2006"])
    built = ShapingCell.of(spec, "homing", "linear", "konidaris-barto-2006", 0).shaping()
    assert repr(built) == repr(paper)
    assert ShapingCell.of(spec, "homing", "linear", "least-squares", 0).shaping().fit_method == (
        "least-squares")


def test_errors_name_the_field():
    for kwargs, field in (({"n_inputs": 0}, "n_inputs"), ({"n_inputs": 5, "form": "cubic"}, "form"),
                          ({"n_inputs": 5, "step_size": -1.0}, "step_size"),
                          ({"n_inputs": 5, "epochs": 0}, "epochs"),
                          ({"n_inputs": 5, "fit": "newton"}, "fit"),
                          ({"n_inputs": 5, "bounded": 1}, "bounded")):
        with pytest.raises(SpecError, match=field):
            LearnedShaping(**kwargs)
    shaping = LearnedShaping(5)
    with pytest.raises(SpecError, match="values must be finite"):
        shaping.fit(np.zeros((2, 5)), np.array([1.0, np.nan]), np.random.default_rng(0))
    with pytest.raises(SpecError, match="sensations must be finite"):
        shaping.fit(np.full((2, 5), np.inf), np.zeros(2), np.random.default_rng(0))
    with pytest.raises(SpecError, match="\\(n, 5\\)"):
        shaping.fit(np.zeros((2, 4)), np.zeros(2), np.random.default_rng(0))
    with pytest.raises(SpecError, match="agent-space"):
        shaping.fit_task(GripperBlock(), [(4, -1, 0, 1, 0)], np.zeros(1), np.random.default_rng(0))


def _tiny(**kw) -> ShapingTransferSpec:
    fields = dict(seeds=2, evaluate_after=[1], test_episodes=2, test_size=8, train_size=5,
                  train_episodes=10, uniform_values=[0.0], test_max_steps=20_000)
    return ShapingTransferSpec(**{**fields, **kw})


def test_procedure_is_resumable_and_deterministic(tmp_path):
    spec = _tiny()
    run_experiment(spec, tmp_path / "a", backend="sequential")
    run_experiment(spec, tmp_path / "b", backend="loky", n_jobs=2)
    a, b = write_summary(spec, tmp_path / "a").data, write_summary(spec, tmp_path / "b").data
    assert a == b
    homing = a["homing"]
    assert set(homing) == {"uniform 0", "learned linear (least-squares)"}
    assert homing["learned linear (least-squares)"]["first_steps"]["1"]["n"] == 2
    assert (tmp_path / "a" / "summary.md").read_text().count("| homing |") == 2
    assert summarize(spec, tmp_path / "a").data == a                 # read back from the store
    resumed = run_experiment(spec, tmp_path / "a", backend="sequential", resume=True)
    assert not resumed.computed and len(resumed.skipped) == 4


def test_cells_are_named_not_positioned():
    """A cell's id and seed streams come from its names: reordering or adding layouts, fits
    and uniform values leaves every other cell the same; a uniform run's id holds no training
    field and only the gradient fit's holds the gradient's step."""
    spec = _tiny(layouts=["homing", "triangle"], uniform_values=[0.0, 500.0],
                 fits=["least-squares", "konidaris-barto-2006"])
    other = _tiny(layouts=["triangle", "homing"], uniform_values=[250.0, 500.0, 0.0],
                  fits=["least-squares-unbounded", "konidaris-barto-2006", "least-squares"])
    ids = {c.run_id for c in SHAPING_TRANSFER.cells(spec)}
    assert len(ids) == 16 and ids < {c.run_id for c in SHAPING_TRANSFER.cells(other)}
    uniform, = {c for c in SHAPING_TRANSFER.cells(spec)
                if isinstance(c, UniformCell) and c.layout == "homing" and c.value == 0.0
                and c.index == 0}
    least_squares = ShapingCell.of(spec, "homing", "linear", "least-squares", 0).run_id
    for change in ({"train_episodes": 11}, {"task_pool": 7}, {"step_size": 0.01},
                   {"evaluate_after": [1, 2]}):
        changed = {c.run_id for c in SHAPING_TRANSFER.cells(_tiny(**change))}
        assert uniform.run_id in changed
        assert (least_squares in changed) == ("step_size" in change)
    assert uniform.run_id not in {c.run_id for c in SHAPING_TRANSFER.cells(_tiny(test_episodes=3))}


def test_every_agent_of_a_seed_meets_the_same_training_tasks():
    """Common random numbers: each fit of one layout and seed index trains on the same tasks,
    and a uniform initial value is, in the first test episode, a rescaled reward (so 0 and
    500 take the same first episode)."""
    spec = _tiny(seeds=1, uniform_values=[0.0, 500.0], evaluate_after=[1, 3],
                 fits=["least-squares", "konidaris-barto-2006"])
    results = {c.agent: c.execute([])[0] for c in SHAPING_TRANSFER.cells(spec)}
    ls, kb = results["learned linear (least-squares)"], results[
        "learned linear (konidaris-barto-2006)"]
    assert ls["training_tasks"] == kb["training_tasks"] and len(ls["training_tasks"]) == 3
    assert ls["weights"] != kb["weights"]
    assert results["uniform 0"]["first_steps"] == results["uniform 500"]["first_steps"]


def test_spec_rejects_unordered_counts():
    with pytest.raises(ValueError, match="evaluate_after"):
        ShapingTransferSpec(evaluate_after=[3, 1])


def test_spec_rejects_repeated_entries():
    for field, value in (("layouts", ["homing", "homing"]), ("uniform_values", [0.0, 0]),
                         ("fits", ["least-squares"] * 2)):
        with pytest.raises(ValueError, match=f"{field} must not repeat"):
            ShapingTransferSpec(**{field: value})


def test_cli_runs_a_spec(tmp_path):
    from typer.testing import CliRunner

    from hierarl.cli import app

    spec = tmp_path / "tiny.toml"
    spec.write_text('procedure = "shaping-transfer"\nname = "tiny"\nseeds = 1\n'
                    'evaluate_after = [1]\ntest_episodes = 1\n'
                    'test_size = 8\ntrain_size = 5\ntrain_episodes = 5\nepochs = 2\n'
                    'uniform_values = [0.0]\n')
    result = CliRunner().invoke(app, ["run", str(spec), "--out", str(tmp_path / "o"),
                                      "-j", "1", "--json", "--quiet"])
    assert result.exit_code == 0, result.output
    assert "learned linear" in result.stdout
    bad = CliRunner().invoke(app, ["run", str(spec), "--set", "layouts=['square']"])
    assert bad.exit_code == 2 and "layouts" in bad.output


def test_test_task_shape_is_validated_and_stored_only_when_set():
    """The test task's generator options: bad values name the field; the default is left out
    of a cell's stored config (so the cells of earlier specs keep their ids), a set one kept."""
    with pytest.raises(ValidationError, match="test_task.walls"):
        _tiny(test_task={"walls": -1})
    with pytest.raises(ValidationError, match="test_task .*at most 2 walls fit"):
        _tiny(test_task={"walls": 3})
    with pytest.raises(ValidationError, match="test_task.gap"):
        _tiny(test_task={"walls": 1, "gap": 0})
    plain, walled = _tiny(), _tiny(test_task={"walls": 1, "gap": 2})
    plain_cells, walled_cells = (SHAPING_TRANSFER.cells(s) for s in (plain, walled))
    assert all("test_task" not in c.stored_config() for c in plain_cells)
    assert all(c.stored_config()["test_task"]["walls"] == 1 for c in walled_cells)
    assert not {c.run_id for c in plain_cells} & {c.run_id for c in walled_cells}


def test_summary_tests_learned_agents_against_uniform_zero(tmp_path):
    """Each learned agent's counts get the one-sided p-value against uniform 0's runs (and a
    column in the table); without uniform 0 runs there is nothing to test against."""
    spec = _tiny(uniform_values=[0.0, 500.0], test_task={"walls": 1, "gap": 2})
    run_experiment(spec, tmp_path, backend="sequential")
    summary = write_summary(spec, tmp_path)
    homing = summary.data["homing"]
    runs = {}
    for cell, s in SHAPING_TRANSFER.finished(spec, tmp_path):
        runs.setdefault(cell.agent, []).append(s["first_steps"])
    learned = homing["learned linear (least-squares)"]["p_below"]
    assert learned == {"1": p_below([r["1"] for r in runs["learned linear (least-squares)"]],
                                    [r["0"] for r in runs["uniform 0"]])}
    assert "p_below" not in homing["uniform 0"] and "p_below" not in homing["uniform 500"]
    header = (tmp_path / "summary.md").read_text().split("\n| layout |")[1].split("\n")[0]
    assert header.endswith("uniform 0) |") and "p (" in header
    without = _tiny(uniform_values=[500.0], test_task={"walls": 1, "gap": 2})
    data = summarize(without, tmp_path).data["homing"]
    assert not any("p_below" in entry for entry in data.values())


@pytest.mark.slow
def test_in_the_regime_the_papers_fit_beats_uniform_after_one_task_on_the_triangle_only(
        tmp_path):
    """The measured ordering (experiments/README, konidaris-barto-2006-regime), pinned as
    p-values over the spec's 10 seed indices (the same first-reach draws as its table, by the
    named test streams; one test episode each): on the triangle the linear L fitted the
    paper's way reaches the goal sooner than uniform 0 after one training task (the paper's
    p < 0.01; measured 0.0086), on homing it does not (measured 0.4) (~8 CPU-min)."""
    from pathlib import Path

    from hierarl.experiments.procedures import load_experiment

    spec = load_experiment(
        Path(__file__).resolve().parents[1] / "experiments" / "konidaris_barto_2006_regime.toml",
        ['forms=["linear"]', 'fits=["konidaris-barto-2006"]', "evaluate_after=[1]",
         "test_episodes=1"])
    run_experiment(spec, tmp_path, n_jobs=2)
    data = write_summary(spec, tmp_path).data
    p = {layout: data[layout]["learned linear (konidaris-barto-2006)"]["p_below"]["1"]
         for layout in ("triangle", "homing")}
    assert p["triangle"] < 0.05 < p["homing"], p
