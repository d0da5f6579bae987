"""`LearnedShaping`: the paper's L (features, gradient descent, frozen initializer) and the
transfer runner on a small spec."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierarl.activities import SarsaLambda
from hierarl.errors import SpecError
from hierarl.experiments.shaping_transfer import (ShapingTransferSpec, run_shaping_transfer,
                                                  summarize_shaping_transfer)
from hierarl.shaping import LearnedShaping, sense_ahead
from hierarl.worlds import GripperBlock, RodPositioning, generate_rod_task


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
    shaping = LearnedShaping(5, "linear", step_size=0.1, epochs=100)
    shaping.fit(c, v, rng)
    assert np.abs(shaping.predict(c) - v).max() < 1e-3 * (1 + np.abs(v).max())


def test_one_sample_step_is_the_lms_rule():
    shaping = LearnedShaping(2, "quadratic", step_size=0.001, epochs=1)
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
    class NoAhead:
        agent_space_names = ("a",)
        effectors = RodPositioning().effectors

        def __init__(self):
            self.world = RodPositioning()

        def agent_space(self, state):
            return self.world.agent_space(state)[:1]

        def model(self, state, e):
            return self.world.model(state, e)

    w = NoAhead()
    got = sense_ahead(w, (2, 2, 0))
    assert got.shape == (4, 1)
    assert got[2, 0] == w.world.agent_space(w.world.model((2, 2, 0), 2))[0]


def test_fit_task_learns_that_the_homing_beacon_predicts_value():
    rng = np.random.default_rng(0)
    shaping = LearnedShaping(5, "linear", epochs=300)
    for _ in range(3):
        task = generate_rod_task(rng, 10, "homing")
        agent = SarsaLambda(goal_reward=1000.0)(task, rng, 10**6)
        for ep in range(100):
            agent.run_trial(task.start, ep)
        states, values = agent.visited()
        used = shaping.fit_task(task, states, values, rng)
        assert 0 < used <= len(states)
        assert all(not task.goal_holds(s, task.default_goal) for s in states) or used < len(states)
    assert shaping.weights[1] > np.abs(shaping.weights[2:]).max()   # beacon 0 on the target


def test_errors_name_the_field():
    for kwargs, field in (({"n_inputs": 0}, "n_inputs"), ({"n_inputs": 5, "form": "cubic"}, "form"),
                          ({"n_inputs": 5, "step_size": -1.0}, "step_size"),
                          ({"n_inputs": 5, "epochs": 0}, "epochs")):
        with pytest.raises(SpecError, match=field):
            LearnedShaping(**kwargs)
    shaping = LearnedShaping(5)
    with pytest.raises(SpecError, match="finite"):
        shaping.fit(np.zeros((2, 5)), np.array([1.0, np.nan]), np.random.default_rng(0))
    with pytest.raises(SpecError, match="\\(n, 5\\)"):
        shaping.fit(np.zeros((2, 4)), np.zeros(2), np.random.default_rng(0))
    with pytest.raises(SpecError, match="agent-space"):
        shaping.fit_task(GripperBlock(), [(4, -1, 0, 1, 0)], np.zeros(1), np.random.default_rng(0))


def test_runner_is_resumable_and_deterministic(tmp_path):
    spec = ShapingTransferSpec(runs=2, evaluate_after=[1], test_episodes=2, test_size=8,
                               train_size=5, train_episodes=10, epochs=5,
                               uniform_values=[0.0], test_max_steps=200_000)
    a = run_shaping_transfer(spec, tmp_path / "a", n_jobs=1)
    b = run_shaping_transfer(spec, tmp_path / "b", n_jobs=2)
    assert a == b
    homing = a["homing"]
    assert set(homing) == {"uniform 0", "learned linear"}
    assert homing["learned linear"]["first_steps"]["1"]["n"] == 2
    assert (tmp_path / "a" / "summary.md").read_text().count("| homing |") == 2
    assert summarize_shaping_transfer(spec, tmp_path / "a") == a     # read back from the store


def test_spec_rejects_unordered_counts():
    with pytest.raises(ValueError, match="evaluate_after"):
        ShapingTransferSpec(evaluate_after=[3, 1])


def test_cli_runs_a_spec(tmp_path):
    from typer.testing import CliRunner

    from hierarl.cli import app

    spec = tmp_path / "tiny.toml"
    spec.write_text('name = "tiny"\nruns = 1\nevaluate_after = [1]\ntest_episodes = 1\n'
                    'test_size = 8\ntrain_size = 5\ntrain_episodes = 5\nepochs = 2\n'
                    'uniform_values = [0.0]\n')
    result = CliRunner().invoke(app, ["shaping", str(spec), "--out", str(tmp_path / "o"),
                                      "-j", "1", "--json"])
    assert result.exit_code == 0, result.output
    assert "learned linear" in result.stdout
    bad = CliRunner().invoke(app, ["shaping", str(spec), "--set", "layouts=['square']"])
    assert bad.exit_code == 2 and "layouts" in bad.output
