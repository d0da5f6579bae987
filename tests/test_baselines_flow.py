"""Stable-Baselines3 PPO on the advection world (`SB3Flow`): a continuous actuator, a
shaped reward, one episode per trial from the run's start states, same seed same records,
checkpoints that resume, and the flow-shapes procedure's PPO learners. Skipped where the baselines extra
is not installed (CI installs it and runs this file beside tests/test_baselines.py)."""

from __future__ import annotations

import numpy as np
import pytest

from hierarl import SB3Flow, SpecError
from hierarl.experiments.procedures import load_experiment, run_experiment, write_summary
from hierarl.experiments.procedures.flow_control import FlowControlSpec, ShapeSpec
from hierarl.experiments.store import RunStore
from hierarl.experiments.trials import TrialRun, run_trials
from hierarl.shaping import BeliefCritic, CostReward
from hierarl.domains.advection import energy_belief
from hierarl.domains.advection.world import Advection
from hierarl.domains.gripper.world import GripperBlock

from _support import SB3_MODULES, resumed_records, without_wall_times


def _world() -> Advection:
    return Advection(n_cells=100, episode_steps=40)


class _Recording(Advection):
    """Advection that keeps every control applied to it."""

    def __init__(self, **kwargs):
        self.applied: list[float] = []
        super().__init__(**kwargs)

    def apply(self, control: float) -> tuple:
        self.applied.append(control)
        return super().apply(control)


@pytest.mark.parametrize("kwargs, field", [({"algorithm": "DQN"}, "algorithm"),
                                           ({"reward": 3.0}, "reward"),
                                           ({"continuous": 1}, "continuous"),
                                           ({"n_steps": 1}, "n_steps")])
def test_bad_fields_are_spec_errors_naming_the_field(kwargs, field):
    with pytest.raises(SpecError, match=f"SB3Flow.{field}|SB3.{field}"):
        SB3Flow(**kwargs)


def test_a_world_without_a_continuous_actuator_is_refused():
    pytest.importorskip("stable_baselines3")
    with pytest.raises(SpecError, match="flow world"):
        SB3Flow()(GripperBlock(), np.random.default_rng(0), 10)


def test_trials_are_whole_episodes_measured_by_the_cost_reduction():
    pytest.importorskip("stable_baselines3")
    world = _world()
    result = run_trials(world, SB3Flow(n_steps=64), 3, 5, max_steps=world.episode_steps)
    for r in result.records:
        assert r["steps"] == world.episode_steps and not r["success"]
        assert np.isfinite(r["measure"]["cost_reduction"])
    # PPO updated within the run (64-step rollouts over 120 steps) and counted every step
    assert result.records[-1]["info"]["learned_steps"] == 3 * world.episode_steps


def test_the_actuator_is_continuous_within_its_range():
    pytest.importorskip("stable_baselines3")
    world = _Recording(n_cells=100, episode_steps=40)
    run_trials(world, SB3Flow(n_steps=64), 1, 0, max_steps=world.episode_steps)
    mine = world.applied[-world.episode_steps:]  # the trial's steps, after the warm-up
    assert all(abs(c) <= world.max_control * (1 + 1e-6) for c in mine)
    assert len(set(mine) - set(world.levels)) > len(world.levels)


def test_same_seed_same_records_and_another_seed_other_records():
    pytest.importorskip("stable_baselines3")
    agent = SB3Flow(reward=CostReward("gaussian"), n_steps=64)
    world = _world()
    a = run_trials(_world(), agent, 2, 3, max_steps=world.episode_steps)
    b = run_trials(_world(), agent, 2, 3, max_steps=world.episode_steps)
    c = run_trials(_world(), agent, 2, 4, max_steps=world.episode_steps)
    assert without_wall_times(a.records) == without_wall_times(b.records)
    assert [r["measure"] for r in a.records] != [r["measure"] for r in c.records]


def test_a_belief_shaped_run_checkpoints_and_resumes_to_the_same_records(tmp_path):
    pytest.importorskip("stable_baselines3")
    world = _world()
    reward = BeliefCritic(energy_belief(world), weight=5.0, base=CostReward("gaussian"))
    agent = SB3Flow(reward=reward, n_steps=64)
    whole = run_trials(_world(), agent, 4, 2, max_steps=world.episode_steps)
    resumed = resumed_records(lambda: TrialRun(_world(), agent, 4, 2,
                                               max_steps=world.episode_steps), 2,
                              tmp_path / "run.pkl", allow=SB3_MODULES)
    assert without_wall_times(resumed) == without_wall_times(whole.records)


def test_the_flow_procedure_measures_ppo_learners_beside_q_learners(tmp_path):
    pytest.importorskip("stable_baselines3")
    spec = FlowControlSpec(name="tiny", world={"n_cells": 100, "episode_steps": 40}, trials=4,
                           block=2, budgets=[2, 4], seeds=2, controller=False,
                           ppo={"algorithm": "PPO", "n_steps": 64},
                           learners={"ppo": ShapeSpec(algorithm="PPO"), "q": ShapeSpec()})

    def ppo_curves(out) -> dict[int, list[float]]:
        return {r.config["index"]: [t["measure"]["cost_reduction"] for t in r.trials]
                for r in RunStore(out).results() if r.config["label"] == "ppo"}

    assert run_experiment(spec, tmp_path / "a", backend="sequential").ok
    ppo = ppo_curves(tmp_path / "a")
    assert len(ppo) == 2 and all(len(c) == 4 for c in ppo.values())
    assert all(r.summary["error"] is None for r in RunStore(tmp_path / "a").results())
    assert ppo[0] != ppo[1]  # seed k, its own forcing
    run_experiment(spec, tmp_path / "b", backend="sequential")
    assert ppo_curves(tmp_path / "b") == ppo
    write_summary(spec, tmp_path / "a")
    assert "| ppo |" in (tmp_path / "a" / "summary.md").read_text()


@pytest.mark.slow
def test_ppo_positive_shapes_end_ahead_of_their_negative_twins_at_a_reduced_budget(tmp_path):
    """Issue 17's sign result as measured, the opposite of the thesis's Table 3.2, at the
    smallest budget that already shows it: 60 episodes x 8 channels = 48,000 interactions
    (`flow-control-ppo-eval` in experiments/README.md; the 100k and 1M tables agree). Over 3
    seeds the positive exponential and Gaussian shapes' best models score higher on the
    thesis's test reward than their negative twins'. Our episodes have a fixed length, so a
    positive shape is its negative twin plus a constant per step: the sign carries no
    information the other lacks, and the thesis's gap has no cause here (experiments/README.md
    gives the measured reasons). About 6 CPU-minutes."""
    pytest.importorskip("stable_baselines3")
    pairs = ("exponential", "gaussian")
    learners = ", ".join(f'ppo-{shape}-{sign}={{algorithm="PPO", shape="{shape}", '
                         f'sign="{sign}"}}' for shape in pairs
                         for sign in ("negative", "positive"))
    spec = load_experiment("experiments/flow_control_ppo.toml", [
        "seeds=3", "trials=60", "budgets=[20,60]", "ppo.n_envs=8", "controller=false",
        f"learners={{{learners}}}"])
    assert run_experiment(spec, tmp_path, n_jobs=2).ok
    rewards: dict[str, list[float]] = {}
    for record in RunStore(tmp_path).results():
        rewards.setdefault(record.config["label"], []).append(
            record.summary["best_model"]["test"]["measure"]["test_reward"])
    assert all(len(r) == 3 for r in rewards.values()) and len(rewards) == 4
    for shape in pairs:
        negative, positive = rewards[f"ppo-{shape}-negative"], rewards[f"ppo-{shape}-positive"]
        assert np.mean(positive) > np.mean(negative), (shape, positive, negative)
