"""Rod positioning and the planar arm in the experiments engine and `hierarl compare`: their
world specs, the Sarsa(lambda) agent spec, the two built-in TOMLs, and a tiny rod comparison
end to end."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from hierarl.activities import FlatQ
from hierarl.activities.sarsa import SarsaLambda
from hierarl.errors import SpecError
from hierarl.experiments.compare import ComparisonSpec, load_comparison, run_comparison
from hierarl.experiments.report import write_report
from hierarl.domains.arm import ArmSpec
from hierarl.domains.rod import RodSpec
from hierarl.experiments.spec import FlatSpec, SarsaSpec, ExperimentSpec, expand, load_spec
from hierarl.experiments.store import RunStore
from hierarl.domains.rod import generate_rod_task
from hierarl.worlds import PlanarArm, RodPositioning

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def test_a_rod_spec_builds_the_generated_task_of_its_seed():
    drawn = generate_rod_task(np.random.default_rng(4), 12, "triangle", n_obstacles=3)
    world = RodSpec(size=12, layout="triangle", n_obstacles=3, task_seed=4).build()
    assert repr(world) == repr(drawn)


def test_a_rod_spec_moves_the_target_and_adds_obstacles_to_a_drawn_task():
    base = RodSpec(task_seed=0).build()
    moved = RodSpec(task_seed=0, target=(0.0, 8.0)).build()
    assert moved.target == (0.0, 8.0) and moved.beacons == base.beacons
    assert moved.obstacles == base.obstacles and moved.start == base.start
    blocked = RodSpec(task_seed=0, add_obstacles=[(3, 4, 5, 6)]).build()
    assert blocked.obstacles == base.obstacles + ((3, 4, 5, 6),)
    assert (blocked.min_steps(blocked.start, blocked.default_goal)
            > base.min_steps(base.start, base.default_goal))


def test_an_explicit_rod_spec_is_the_world_with_those_fields():
    world = RodSpec(size=8, obstacles=[(3, 3, 4, 5)], start=(1, 1, 0), target=(6.0, 6.0)).build()
    assert isinstance(world, RodPositioning)
    assert world.obstacles == ((3, 3, 4, 5),) and world.start == (1, 1, 0)
    assert world.target == (6.0, 6.0)


def test_bad_rod_and_arm_fields_are_reported_at_their_paths(tmp_path):
    with pytest.raises(ValidationError, match="layout"):
        RodSpec(layout="square")
    with pytest.raises(ValidationError, match="collides"):
        RodSpec(task_seed=0, add_obstacles=[(6, 6, 9, 9)])  # over the start pose
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\n[world]\nkind = "arm"\nradius = -1.0\n'
                    '[agents.p]\nkind = "planner"\nmode = "model"\n')
    with pytest.raises(SpecError, match=r"world: .*PlanarArm.radius must be a finite number > 0"):
        load_spec(path)


def test_an_arm_spec_has_the_worlds_constructor_arguments():
    world = ArmSpec(target=(1, 2, 3), locked=(2,), speeds=(1, 2, 1)).build()
    assert isinstance(world, PlanarArm)
    assert world.target == (1, 2, 3) and world.locked == (2,) and world.speeds == (1, 2, 1)
    assert repr(ArmSpec().build()) == repr(PlanarArm())


def test_the_sarsa_spec_builds_sarsa_lambda_through_the_flat_specs_code_path():
    agent = SarsaSpec(goal_reward=1000.0, lam=0.8).factory()
    assert isinstance(agent, SarsaLambda)
    assert (agent.lam, agent.goal_reward, agent.alpha, agent.gamma) == (0.8, 1000.0, 0.1, 0.99)
    assert agent.exploration.epsilon == 0.01  # SarsaLambda's own default, the paper's
    flat = FlatSpec().build()
    assert type(flat) is FlatQ
    with pytest.raises(ValidationError, match="lam"):
        SarsaSpec(lam=1.5)


def test_the_flat_spec_keeps_its_run_ids():
    """Adding the Sarsa kind did not change what a flat agent's config dumps to."""
    spec = ExperimentSpec(name="e", agents={"f": FlatSpec()}, trials=2)
    (config,) = expand(spec)
    assert config.config()["agent"] == {"kind": "flat", "alpha": 0.1, "gamma": 0.99,
                                        "initial_value": 0.0}


@pytest.mark.parametrize("name, agents", [
    ("compare_rod.toml", {"Sarsa(lambda)", "flat Q", "planner (model)", "planner (learned)",
                          "plan-learned (model)", "plan-learned (learned)"}),
    ("compare_arm.toml", {"hierarchy (reach)", "flat Q", "planner (model)", "planner (learned)",
                          "plan-learned (model)", "plan-learned (learned)"}),
])
def test_the_builtin_rod_and_arm_comparisons_parse(name, agents):
    spec = ComparisonSpec.model_validate(tomllib.loads((EXPERIMENTS / name).read_text()))
    assert set(spec.agents) == agents
    assert spec.adaptation.cases
    for case in spec.adaptation.cases:
        assert case.change.kind == "world" and case.change.world is not None


def test_the_arm_comparisons_plan_start_is_a_state_of_the_arm():
    spec = load_comparison(EXPERIMENTS / "compare_arm.toml")
    world = spec.world.build()
    assert sorted(spec.plan_start) == sorted(world.space.names)
    world.space.validate(tuple(spec.plan_start[n] for n in world.space.names))


def test_a_tiny_rod_comparison_runs_end_to_end(tmp_path):
    data = tomllib.loads((EXPERIMENTS / "compare_rod.toml").read_text())
    data.update(trials=12, block=4, seeds=1, max_steps=400)
    case = data["adaptation"]["cases"][0]
    case["change"]["at"] = 4
    data["adaptation"] = {"trials": 8, "seeds": 1, "cases": [case]}
    spec = ComparisonSpec.model_validate(data)
    description = run_comparison(spec, tmp_path / "c", backend="sequential")
    assert description["adaptations"][0]["dir"] == "adapt-obstacle-added"
    main = RunStore(tmp_path / "c" / "main").results()
    assert {r.config["label"] for r in main} == set(spec.agents)
    planner = next(r for r in main if r.config["label"] == "planner (model)")
    assert [t["efficiency"] for t in planner.trials] == [1.0] * 12
    adapted = RunStore(tmp_path / "c" / "adapt-obstacle-added").results()
    planner = next(r for r in adapted if r.config["label"] == "planner (model)")
    after = [t for t in planner.trials if t["phase"] == "after"]
    assert after and all(t["success"] for t in after)
    assert after[0]["min_steps"] == 16  # the obstacle lies across the 10-step path
    html, md = write_report(tmp_path / "c", tmp_path / "rod.html")
    text = md.read_text()
    assert "planner (model)" in text and "Sarsa(lambda)" in text and "obstacle added" in text


def _finals(directory: Path, part: str, phase: str | None = None) -> dict[str, list[float]]:
    """Per agent, each seed's mean efficiency over the second half of its trials (of `phase`)."""
    finals: dict[str, list[float]] = {}
    for run in RunStore(directory / part).results():
        trials = [t for t in run.trials if phase is None or t["phase"] == phase]
        half = [t["efficiency"] for t in trials[len(trials) // 2:]]
        finals.setdefault(run.config["label"], []).append(float(np.mean(half)))
    return finals


def check_rod_comparison(directory: Path) -> None:
    """The figures of experiments/README.md's rod row, from a `compare_rod.toml` directory."""
    main = _finals(directory, "main")
    assert main["planner (model)"] == [1.0] * 5
    assert np.median(main["flat Q"]) < 1.6 and np.median(main["Sarsa(lambda)"]) < 2.5
    assert np.median(main["planner (learned)"]) < 2.5
    for case in ("adapt-obstacle-added", "adapt-target-moved"):
        assert _finals(directory, case, "after")["planner (model)"] == [1.0] * 5
        for run in RunStore(directory / case).results():
            if run.config["label"] == "Sarsa(lambda)":  # the learners lose far more at first
                after = [t["efficiency"] for t in run.trials if t["phase"] == "after"][:20]
                assert np.mean(after) > 5


@pytest.mark.slow
def test_the_rod_comparison_reproduces_its_readme_row(tmp_path):
    """`hierarl compare experiments/compare_rod.toml` (about 5 minutes on 2 cores)."""
    spec = load_comparison(EXPERIMENTS / "compare_rod.toml")
    run_comparison(spec, tmp_path / "rod", n_jobs=2)
    check_rod_comparison(tmp_path / "rod")
