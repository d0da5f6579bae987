"""The curriculum procedure: equal shares of the budget, tests that never change the learner,
one seed giving the same numbers, and the store and summary the engine writes."""

from __future__ import annotations

import re

import pytest

from hierarl.errors import SpecError, WorldError
from hierarl.experiments.procedures import run_experiment, write_summary
from hierarl.experiments.procedures.curriculum import (CurriculumSpec, CurriculumStage,
                                                       curriculum_run)


def run_curriculum(spec: CurriculumSpec, out, n_jobs: int = 1) -> dict:
    """Run `spec` into the store `out` on the engine (resuming), then its summary's data."""
    run_experiment(spec, out, backend="sequential" if n_jobs == 1 else "loky", n_jobs=n_jobs,
                   resume=True)
    return write_summary(spec, out).data


def _spec(**kw) -> CurriculumSpec:
    fields = dict(links=[0.5, 0.4], resolution=20.0, limit=3, target=[2, -1], radius=0.15,
                  curricula={"none": [CurriculumStage()],
                             "joints": [CurriculumStage(locked=[1]), CurriculumStage()],
                             "speed": [CurriculumStage(speeds=[2, 2]), CurriculumStage()],
                             "closer": [CurriculumStage(start_range=1), CurriculumStage()]},
                  budget=3000, test_every=1000, test_episodes=5, max_steps=50, seeds=2,
                  initial_value=-20.0)
    fields.update(kw)
    return CurriculumSpec(**fields)


@pytest.mark.parametrize("curriculum", ["none", "joints", "speed", "closer"])
def test_stages_share_the_budget_equally(curriculum):
    spec = _spec()
    result = curriculum_run(spec, curriculum, 0)
    stages = len(spec.curricula[curriculum])
    share = spec.budget // stages
    assert result["stage_ends"] == [share * (k + 1) for k in range(stages - 1)] + [spec.budget]
    points = [p["transitions"] for p in result["curve"]]
    assert points[0] == 0 and points[-1] == spec.budget and points == sorted(points)
    assert all(0.0 <= p["success_rate"] <= 1.0 and 0 < p["mean_steps"] <= spec.max_steps
               for p in result["curve"][1:])


def test_testing_never_changes_what_the_learner_learns():
    often = curriculum_run(_spec(test_every=300), "joints", 1)
    once = curriculum_run(_spec(test_every=3000), "joints", 1)
    assert often["curve"][-1] == once["curve"][-1]
    assert often["trials"] == once["trials"]


def test_same_seed_same_numbers_and_the_seed_matters():
    a, b = (curriculum_run(_spec(), "speed", 0) for _ in range(2))
    assert a == b
    assert curriculum_run(_spec(seed=5), "speed", 0) != a


def test_store_summary_and_resume(tmp_path):
    spec = _spec(curricula={"none": [CurriculumStage()],
                            "joints": [CurriculumStage(locked=[1]), CurriculumStage()]})
    summary = run_curriculum(spec, tmp_path, n_jobs=1)
    assert set(summary) == {"none", "joints"}
    assert summary["none"]["final_success_rate"]["n"] == 2
    ci = summary["joints"]["final_mean_steps"]
    assert ci["low"] <= ci["mean"] <= ci["high"]
    assert "| joints | 2 |" in (tmp_path / "summary.md").read_text()
    files = sorted(p.name for p in tmp_path.glob("*.jsonl"))
    assert run_curriculum(spec, tmp_path, n_jobs=1) == summary
    assert sorted(p.name for p in tmp_path.glob("*.jsonl")) == files


def test_bad_specs_are_reported():
    with pytest.raises(ValueError, match="curricula.none has no stages"):
        _spec(curricula={"none": []})
    with pytest.raises(WorldError, match="locked"):
        run_curriculum(_spec(curricula={"x": [CurriculumStage(locked=[0, 1])]}), "/nonexistent")
    with pytest.raises(SpecError, match="valid curricula"):
        curriculum_run(_spec(), "nope", 0)


def _four_joints(**kw) -> CurriculumSpec:
    """The thesis's protocol on a 4-joint arm (625 configurations), the hard spec's curricula."""
    fields = dict(links=[0.3, 0.25, 0.2, 0.15], resolution=30.0, limit=2, target=[1, -1, 1, -1],
                  radius=0.05, start=[-2, -2, 2, 0], learner="dqn-joints", reward="sparse",
                  rewards={"joints_shaped": "shaped"}, budget=900, test_every_episodes=2,
                  test_episodes=2, max_steps=20, seeds=1,
                  curricula={"joints": [{"locked": [2, 3]}, {"locked": [3]}, {}],
                             "joints_shaped": [{"locked": [2, 3]}, {"locked": [3]}, {}],
                             "speed": [{"speeds": [2, 2, 2, 2]}, {}],
                             "closer": [{"start": [0, -2, 2, -1], "max_steps": 5}, {}]})
    fields.update(kw)
    return CurriculumSpec(**fields)


@pytest.mark.parametrize("curriculum", ["joints", "joints_shaped", "speed", "closer"])
def test_a_four_joint_arm_takes_every_thesis_curriculum(curriculum):
    """More than three joints: per-joint locks, speeds and starts of four joints, the shares
    of the budget kept, every test in the target task from its fixed start."""
    spec = _four_joints()
    result = curriculum_run(spec, curriculum, 0)
    stages = len(spec.curricula[curriculum])
    share = spec.budget // stages
    assert result["stage_ends"][:-1] == [share * (k + 1) for k in range(stages - 1)]
    assert result["stage_ends"][-1] == spec.budget
    target = spec.target_world()
    assert result["test_min_steps_mean"] == target.min_steps(target.start, target.default_goal)
    assert [p["stage"] for p in result["curve"]] == sorted(p["stage"] for p in result["curve"])


def test_a_bad_stage_names_its_curriculum_and_stage(tmp_path):
    spec = _four_joints(curricula={"speed": [{"speeds": [2, 2, 2]}, {}]}, rewards={})
    with pytest.raises(WorldError, match=re.escape("curricula.speed[0]: PlanarArm.speeds")):
        run_curriculum(spec, tmp_path)
    spec = _four_joints(curricula={"joints": [{"locked": [1, 2, 3]}, {"locked": [4]}, {}]},
                        rewards={})
    with pytest.raises(WorldError, match=re.escape("curricula.joints[1]: PlanarArm.locked")):
        run_curriculum(spec, tmp_path)


@pytest.mark.slow
def test_on_the_thesis_task_no_curriculum_is_ahead_of_increasing_joints(tmp_path):
    """The measured ordering (experiments/README, the thesis as it was run): on the fixed-start
    3-link task the learner without a curriculum meets the target task within its first
    ~20,000 transitions, while increasing joints trains two thirds of its budget on easier
    stages; so over the run (greedy tests in the target task) no curriculum is ahead, on every
    seed, at a fifth of the thesis's budget (~1.5 CPU-min)."""
    from pathlib import Path

    from hierarl.experiments.procedures import load_experiment

    spec = load_experiment(
        Path(__file__).resolve().parents[1] / "experiments" / "curriculum_reach_thesis.toml",
        ["budget=50000", "seeds=3", "rewards={}",
         "curricula={none_sparse = [{}], increasing_joints_sparse = "
         "[{locked = [1, 2]}, {locked = [2]}, {}]}"])
    data = run_curriculum(spec, tmp_path, n_jobs=2)
    none, joints = data["none_sparse"], data["increasing_joints_sparse"]
    assert none["average_success_rate"]["low"] > joints["average_success_rate"]["high"]


@pytest.mark.slow
def test_on_the_hard_thesis_task_decreasing_speed_is_ahead_of_no_curriculum(tmp_path):
    """The measured ordering on the harder task (experiments/README, "on a task as hard as
    the thesis's"): with sparse rewards, the learner without a curriculum rarely finds the
    target 32 steps from the fixed start (first success at 55,000 transitions or later, on 2
    of 5 seeds never), while at 4 lattice units per step the target is 8 steps away and the
    policy learned there reaches it at speed 1 too; so over the run the speed curriculum is
    ahead, its interval clear of no curriculum's, at a quarter of the budget (3 seeds, one
    test episode per test point: the 20 of the spec are that deterministic episode repeated;
    ~2 CPU-min)."""
    from pathlib import Path

    from hierarl.experiments.procedures import load_experiment

    spec = load_experiment(
        Path(__file__).resolve().parents[1] / "experiments" / "curriculum_reach_thesis_hard.toml",
        ["budget=60000", "seeds=3", "test_episodes=1", "rewards={}",
         "curricula={none_sparse = [{}], decreasing_speed_sparse = "
         "[{speeds = [4, 4, 4, 4]}, {speeds = [2, 2, 2, 2]}, {}]}"])
    data = run_curriculum(spec, tmp_path, n_jobs=2)
    none, speed = data["none_sparse"], data["decreasing_speed_sparse"]
    assert speed["average_success_rate"]["low"] > none["average_success_rate"]["high"]
