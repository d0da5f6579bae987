"""The Stable-Baselines3 baselines as trial agents: one episode per trial from the run's own
start states, learning across trials, same seed same records, and a clear error without the
extra."""

from __future__ import annotations

import json
import pickle
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierarl import extras
from hierarl.baselines import SB3, sb3
from hierarl.errors import SpecError
from hierarl.planner import Planner
from hierarl.experiments.compare import ComparisonSpec
from hierarl.experiments.spec import BaselineSpec
from hierarl.experiments.trials import TrialRun, run_trials
from hierarl.domains.gripper.world import GripperBlock

from _support import SB3_MODULES, resumed_records, without_wall_times

INSTALL = extras.EXTRAS["baselines"].install

TRIAL_FIELDS = {"trial", "seed", "start", "steps", "decisions", "min_steps", "efficiency",
                "success", "invocations", "wall_seconds"}


def _small() -> GripperBlock:
    return GripperBlock(start_distance=(1, 3), start_arm=(0, 2))


def _run(agent: SB3, trials: int = 3, seed: int = 7, max_steps: int = 60):
    return run_trials(_small(), agent, trials, seed, max_steps=max_steps)


def test_missing_extra_is_a_spec_error_naming_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails, find_spec too
    monkeypatch.delitem(sys.modules, "hierarl.baselines._sb3_parts", raising=False)
    assert extras.missing("baselines") == INSTALL
    with pytest.raises(SpecError, match=r"pip install 'hierarl\[baselines\]'"):
        SB3("DQN")(_small(), np.random.default_rng(0), 10)
    assert BaselineSpec(algorithm="PPO").missing() == INSTALL
    assert SB3("DQN").supports(_small()) == f"Stable-Baselines3 is not installed ({INSTALL})"


def test_comparison_leaves_out_agents_whose_extra_is_missing(monkeypatch):
    monkeypatch.setattr(BaselineSpec, "missing", classmethod(lambda cls: INSTALL))
    spec = ComparisonSpec(name="c", agents={"planner": {"kind": "planner", "mode": "declared"},
                                            "dqn main": {"kind": "sb3"}},
                          baselines={"agents": {"ppo": {"kind": "sb3", "algorithm": "PPO"}}})
    assert spec.left_out() == {"dqn main": INSTALL, "ppo": INSTALL}
    parts = spec.experiments()
    assert "baselines" not in parts
    assert list(parts["main"].agents) == ["planner"]


def test_baselines_part_has_its_own_trials_and_the_same_seeds(monkeypatch):
    # the part's shape, whether or not the extra is installed here
    monkeypatch.setattr(BaselineSpec, "missing", classmethod(lambda cls: None))
    spec = ComparisonSpec(name="c", trials=400, seeds=3,
                          agents={"planner": {"kind": "planner", "mode": "declared"}},
                          baselines={"trials": 20, "seeds": 2,
                                     "agents": {"dqn": {"kind": "sb3"}}})
    part = spec.experiments()["baselines"]
    assert (part.trials, part.seeds, part.seed) == (20, 2, spec.seed)
    with pytest.raises(ValueError, match="also agents of the main part"):
        ComparisonSpec(name="c", agents={"dqn": {"kind": "sb3"}},
                       baselines={"agents": {"dqn": {"kind": "sb3"}}})


@pytest.mark.parametrize("field, value", [("algorithm", "A2C"), ("gamma", 0.0),
                                          ("learning_rate", 1.5), ("hidden", ()),
                                          ("exploration_steps", 0), ("final_epsilon", 2.0),
                                          ("n_steps", 1)])
def test_bad_fields_are_spec_errors_naming_the_field(field, value):
    with pytest.raises(SpecError, match=f"SB3.{field}"):
        SB3(**{field: value})
    with pytest.raises(ValueError, match=field):
        BaselineSpec(**{field: value})


def test_baseline_spec_builds_the_agent():
    agent = BaselineSpec(algorithm="PPO", n_steps=64, hidden=[32]).factory()
    assert agent == SB3("PPO", n_steps=64, hidden=(32,))


@pytest.mark.parametrize("algorithm", ["DQN", "PPO"])
def test_trials_are_episodes_from_the_runs_start_states(algorithm):
    pytest.importorskip("stable_baselines3")
    result = _run(SB3(algorithm, n_steps=32, exploration_steps=100))
    planner = run_trials(_small(), Planner("declared"), 3, 7, max_steps=60)
    for record in result.records:
        assert TRIAL_FIELDS <= set(record)
        assert 1 <= record["steps"] <= 60
        assert record["success"] or record["steps"] == 60  # a failure ran to the cap
    assert [r["start"] for r in result.records] == [r["start"] for r in planner.records]
    # learning goes on across trials: SB3's own step counter sums the trials' steps
    assert result.records[-1]["info"]["learned_steps"] == result.primitive_steps


@pytest.mark.parametrize("algorithm", ["DQN", "PPO"])
def test_same_seed_same_records_whatever_ran_between(algorithm):
    pytest.importorskip("stable_baselines3")
    agent = SB3(algorithm, n_steps=32, exploration_steps=100)
    first = _run(agent)
    np.random.seed(123)  # the caller's global generators must not matter ...
    other = _run(agent, seed=8)
    state = np.random.get_state()
    second = _run(agent)
    assert np.random.get_state()[1].tolist() == state[1].tolist()  # ... nor be changed
    assert without_wall_times(first.records) == without_wall_times(second.records)
    assert without_wall_times(other.records) != without_wall_times(first.records)


def test_a_reached_goal_ends_the_trial_as_a_success():
    pytest.importorskip("stable_baselines3")
    # a start one step from the goal (arm+1): gripping, block and arm at elevation 19
    world = GripperBlock()
    start = (4, 1, 19, 0, 19)
    assert world.min_steps(start, world.default_goal) == 1
    agent = SB3("PPO", n_steps=32)(world, np.random.default_rng(0), 200)
    outcomes = []
    for t in range(6):
        outcomes.append(agent.run_trial(start, t))
        # success is the goal holding where the trial ended, and ends it before the cap
        assert outcomes[-1].success == world.goal_holds(world.state, world.default_goal)
        assert outcomes[-1].success == (outcomes[-1].steps < 200)
    assert any(o.success for o in outcomes)
    assert agent.model.num_timesteps == sum(o.steps for o in outcomes)


def test_ppo_rollouts_span_trials():
    pytest.importorskip("stable_baselines3")
    agent = SB3("PPO", n_steps=50)(_small(), np.random.default_rng(0), 30)
    world = _small()
    rng = np.random.default_rng(1)
    agent.run_trial(world.reset(rng), 0)  # 30 steps of a 50-step rollout: kept for trial 1
    assert agent.model.rollout_buffer.pos == 30
    agent.run_trial(world.reset(rng), 1)  # fills it (and trains), then 10 into the next
    assert agent.model.rollout_buffer.pos == 10
    assert agent.model._n_updates > 0


def test_retarget_keeps_the_model_and_checks_the_goal():
    pytest.importorskip("stable_baselines3")
    run = TrialRun(_small(), SB3("DQN", exploration_steps=100), 2, 0, max_steps=40)
    run.step()
    model = run.agent.model
    run.retarget(_small(), goal={"gripping": 1, "block_elevation": 10})
    assert run.agent.model is model
    assert run.agent.root_goal(None) == {"gripping": 1, "block_elevation": 10}
    run.step()
    assert json.dumps(run.records)  # records stay plain JSON


def _tiny_comparison(**baselines) -> ComparisonSpec:
    return ComparisonSpec(
        name="tiny", trials=10, block=5, seeds=1, max_steps=60,
        world={"kind": "gripper", "start_distance": [1, 3], "start_arm": [0, 2]},
        agents={"plan": {"kind": "planner", "mode": "declared"}},
        plan_start={"aperture": 6, "gripping": -1, "arm_height": 2, "distance": 3,
                    "block_elevation": 0},
        baselines={"trials": 5, "seeds": 1, "agents": {
            "DQN (SB3)": {"kind": "sb3", "exploration_steps": 100}}, **baselines})


def test_the_report_shows_the_baselines_beside_the_main_agents(tmp_path):
    pytest.importorskip("stable_baselines3")
    from hierarl.experiments.compare import run_comparison
    from hierarl.experiments.report import write_report

    description = run_comparison(_tiny_comparison(), tmp_path / "c", backend="sequential")
    assert description["baselines"] == "baselines" and description["left_out"] == {}
    html, _ = write_report(tmp_path / "c")
    page = html.read_text()
    assert "final_mean:DQN (SB3)" in page and "final_mean:plan" in page
    assert "DQN (SB3) ran 5 trials x 1 seeds" in page


def test_the_report_says_which_agents_were_left_out(tmp_path, monkeypatch):
    from hierarl.experiments.compare import run_comparison
    from hierarl.experiments.report import write_report

    monkeypatch.setattr(BaselineSpec, "missing", classmethod(lambda cls: INSTALL))
    description = run_comparison(_tiny_comparison(), tmp_path / "c", backend="sequential")
    assert description["baselines"] is None
    assert description["left_out"] == {"DQN (SB3)": INSTALL}
    page = write_report(tmp_path / "c")[0].read_text()
    assert "Left out (not installed here): DQN (SB3)" in page
    assert "final_mean:DQN (SB3)" not in page


def test_a_checkpointed_run_resumes_to_the_same_records(tmp_path):
    pytest.importorskip("stable_baselines3")
    agent = SB3("PPO", n_steps=40)
    whole = run_trials(_small(), agent, 4, 3, max_steps=30)
    resumed = resumed_records(lambda: TrialRun(_small(), agent, 4, 3, max_steps=30), 2,
                              tmp_path / "run.pkl", allow=SB3_MODULES)
    assert without_wall_times(resumed) == without_wall_times(whole.records)
    assert pickle.loads(pickle.dumps(agent)) == agent


def test_a_start_at_the_goal_is_a_trial_of_no_steps():
    pytest.importorskip("stable_baselines3")
    world = GripperBlock()
    agent = SB3("DQN")(world, np.random.default_rng(0), 50)
    outcome = agent.run_trial((4, 1, 20, 0, 20), 0)
    assert (outcome.steps, outcome.success) == (0, True)


def test_non_finite_weights_are_a_divergence_error():
    torch = pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from hierarl.errors import DivergenceError

    agent = SB3("PPO", n_steps=16)(_small(), np.random.default_rng(0), 20)
    with torch.no_grad():
        next(agent.model.policy.parameters()).fill_(float("nan"))
    with pytest.raises(DivergenceError, match="network parameter"):
        agent.run_trial(_small().reset(np.random.default_rng(1)), 0)


@given(st.data())
@settings(max_examples=50, deadline=None)
def test_observations_of_any_state_lie_in_the_scaled_box(data):
    world = GripperBlock()
    env = sb3._TrialEnv(world, max_episode_steps=10)
    state = tuple(data.draw(st.integers(int(v.low), int(v.high))) for v in world.space)
    env.begin(state)
    obs, _ = env.reset()
    assert env.observation_space.contains(obs)
    # the scaling is invertible: the state is recovered from its observation
    back = (obs.astype(np.float64) + 1.0) / 2.0 * (world.space.high - world.space.low) \
        + world.space.low
    assert np.allclose(back, state, atol=1e-4)


@pytest.mark.parametrize("algorithm", ["DQN", "PPO"])
def test_policies_walk_their_modules_once_to_the_same_effect(algorithm):
    """The policies' cached walk (`_sb3_parts._ModeOnce`) is SB3's: `parameters()` yields
    the same objects in the same order, a mode change sets the same modules' flags as SB3's
    own `set_training_mode`, and a pickled policy walks its own modules again."""
    pytest.importorskip("stable_baselines3")
    import torch

    from hierarl.baselines import _sb3_parts

    world = GripperBlock()
    ours, theirs = (SB3(algorithm)(world, np.random.default_rng(0), 50).model.policy
                    for _ in range(2))
    assert list(ours.parameters()) == list(torch.nn.Module.parameters(ours))
    for mode in (False, True, True, False, True):
        ours.set_training_mode(mode)
        super(_sb3_parts._ModeOnce, theirs).set_training_mode(mode)
        assert ([m.training for m in ours.modules()]
                == [m.training for m in theirs.modules()])
    loaded = pickle.loads(pickle.dumps(ours))
    assert [id(p) for p in loaded.parameters()] == [
        id(p) for p in torch.nn.Module.parameters(loaded)]
    for mode in (False, True):
        loaded.set_training_mode(mode)
        super(_sb3_parts._ModeOnce, theirs).set_training_mode(mode)
        assert ([m.training for m in loaded.modules()]
                == [m.training for m in theirs.modules()])
