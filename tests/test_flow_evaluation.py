"""The flow-control thesis's evaluation: the test reward exp(-|a - a_opt|) on `ScoredAdvection`,
greedy probes of a copy on standardised episodes, the best model kept and tested, and records
that do not change when a run is evaluated."""

from __future__ import annotations

import numpy as np
import pytest

from hierarl.domains.advection.scored import ScoredAdvection, step_test_reward
from hierarl.domains.advection.world import Advection
from hierarl.errors import SpecError, WorldError
from hierarl.experiments.evaluation import Resets, probe
from hierarl.experiments.procedures import run_experiment, write_summary
from hierarl.experiments.procedures.flow_control import (FLOW_SHAPES, FlowControlSpec, QSettings,
                                                         ShapeSpec)
from hierarl.experiments.store import RunStore
from hierarl.experiments.trials import TrialRun

from _support import without_wall_times


def test_the_test_reward_is_one_at_the_oracle_action_and_falls_with_the_distance():
    rng = np.random.default_rng(0)
    for optimal in rng.uniform(-1, 1, 20):
        assert step_test_reward(optimal, optimal) == 1.0
        gaps = np.sort(rng.uniform(0, 2, 10))
        values = [step_test_reward(optimal + g, optimal) for g in gaps]
        assert all(a > b for a, b in zip(values, values[1:]))  # strictly down with |a - a_opt|
        assert [step_test_reward(optimal - g, optimal) for g in gaps] == pytest.approx(values)
        assert values == pytest.approx(np.exp(-gaps))
    with pytest.raises(WorldError, match="finite"):
        step_test_reward(float("nan"), 0.0)


def _episode(world: Advection, control) -> dict:
    world.reset(np.random.default_rng(3))
    for _ in range(world.episode_steps):
        world.apply(control(world))
    return world.trial_measure()


def test_the_scored_world_scores_the_oracle_fully_and_moves_as_the_plain_one():
    plain = Advection(n_cells=100)
    scored = ScoredAdvection.of(plain)
    oracle = _episode(scored, lambda w: w.cancelling_control())
    assert oracle["test_reward"] == pytest.approx(plain.episode_steps)
    assert oracle["test_reward_per_step"] == pytest.approx(1.0)
    # half the oracle's control is half as far from it as no control: between the two
    half = _episode(scored, lambda w: w.cancelling_control() * 0.5)
    idle = _episode(scored, lambda w: 0.0)
    assert idle["test_reward"] < half["test_reward"] < oracle["test_reward"]
    assert idle["cost_reduction"] == 0.0
    # the scoring changes nothing of the physics, and the learning world is not scored
    same = _episode(plain, lambda w: 0.3 * np.sin(w.n))
    again = _episode(scored, lambda w: 0.3 * np.sin(w.n))
    assert {k: again[k] for k in same} == same and "test_reward" not in same


def _q_run(trials: int) -> TrialRun:
    """A Q-learner's run of `trials` episodes (its epsilon decaying over 6)."""
    world = Advection(n_cells=100)
    return TrialRun(world, QSettings().learner(ShapeSpec(), world, 6), trials, [0, 1],
                    max_steps=world.episode_steps)


def test_a_greedy_probe_of_the_q_learner_tests_standardised_episodes_and_changes_nothing():
    run = _q_run(6)
    for _ in range(3):
        run.step()
    scored, starts = ScoredAdvection.of(run.world), Resets(3, (0, 1, 7))
    first = probe(run.agent, scored, starts, max_steps=100, rng=np.random.default_rng(0))
    again = probe(run.agent, scored, starts, max_steps=100, rng=np.random.default_rng(0))
    assert first == again and first["test"] == "greedy"  # the same standardised episodes
    assert 0 < first["measure"]["test_reward"] <= 100
    other = probe(run.agent, scored, Resets(3, (0, 1, 8)), max_steps=100,
                  rng=np.random.default_rng(0))
    assert other["measure"] != first["measure"]  # another seed: other episodes
    run.run()  # the learner goes on exactly as the untested one
    assert without_wall_times(run.records) == without_wall_times(_q_run(6).run().records)
    with pytest.raises(SpecError, match="hidden state.*Resets"):
        probe(run.agent, scored, [scored.state], max_steps=100, rng=np.random.default_rng(0))


def _spec(**evaluation) -> FlowControlSpec:
    return FlowControlSpec(name="evaluated", world={"n_cells": 100}, trials=6, block=2,
                           budgets=[6], seeds=1, learners={"q": ShapeSpec()},
                           **({"evaluation": evaluation} if evaluation else {}))


def _records(out) -> dict[str, list[dict]]:
    return {r.config["label"]: r.trials for r in RunStore(out).results()}


def test_evaluation_leaves_the_learning_records_as_they_were_and_keeps_the_best(tmp_path):
    plain, tested = _spec(), _spec(every=2, episodes=2, test_episodes=3)
    assert run_experiment(plain, tmp_path / "plain", backend="sequential").ok
    assert run_experiment(tested, tmp_path / "tested", backend="sequential").ok
    a, b = _records(tmp_path / "plain"), _records(tmp_path / "tested")
    strip = {label: without_wall_times([{k: v for k, v in r.items() if k != "evaluation"}
                                        for r in records]) for label, records in b.items()}
    assert strip == {label: without_wall_times(r) for label, r in a.items()}
    for label, records in b.items():
        scores = [(r["trial"] + 1, r["evaluation"]["measure"]["test_reward"])
                  for r in records if "evaluation" in r]
        assert [n for n, _ in scores] == [2, 4, 6]
        (run,) = [r for r in RunStore(tmp_path / "tested").results()
                  if r.config["label"] == label]
        best = run.summary["best_model"]
        # never worse than any evaluation, the last included; found at the first best one
        assert best["evaluation"] == max(s for _, s in scores) >= scores[-1][1]
        assert best["episodes"] == next(n for n, s in scores if s == best["evaluation"])
        assert best["interactions"] == best["episodes"] * 100
        assert 0 < best["test"]["measure"]["test_reward"] <= 100
    mode = {label: records[1]["evaluation"]["test"] for label, records in b.items()}
    assert mode == {"q": "greedy", "controller": "learning"}
    summary = write_summary(tested, tmp_path / "tested")
    assert summary.data["agents"]["q"]["best_model"]["test_reward"]["n"] == 1
    assert "best model: test reward per episode (0..100)" in \
        (tmp_path / "tested" / "summary.md").read_text()
    assert "best_model" not in write_summary(plain, tmp_path / "plain").data["agents"]["q"]


def test_an_unevaluated_cell_keeps_its_run_id_and_the_settings_are_validated():
    ids = {c.label: c.run_id for c in FLOW_SHAPES.cells(_spec())}
    assert "evaluation" not in FLOW_SHAPES.cells(_spec())[0].stored_config()
    assert ids != {c.label: c.run_id for c in FLOW_SHAPES.cells(_spec(every=2))}
    with pytest.raises(ValueError, match="evaluation.every"):
        _spec(every=0)


def test_ppo_is_evaluated_greedily_without_changing_its_records(tmp_path):
    """On two channels (`n_envs`): an episode is 2 x 100 interactions, in every column."""
    pytest.importorskip("stable_baselines3")
    learners = {"ppo": ShapeSpec(algorithm="PPO")}
    common = dict(name="ppo", world={"n_cells": 100}, trials=3, block=1, budgets=[3], seeds=1,
                  controller=False, learners=learners,
                  ppo={"algorithm": "PPO", "n_steps": 64, "n_envs": 2})
    plain = FlowControlSpec(**common)
    tested = FlowControlSpec(**common, evaluation={"every": 1, "episodes": 1, "test_episodes": 2})
    run_experiment(plain, tmp_path / "a", backend="sequential")
    run_experiment(tested, tmp_path / "b", backend="sequential")
    (a,), (b,) = RunStore(tmp_path / "a").results(), RunStore(tmp_path / "b").results()
    assert without_wall_times([{k: v for k, v in r.items() if k != "evaluation"}
                               for r in b.trials]) == without_wall_times(a.trials)
    assert all(r["evaluation"]["test"] == "greedy" for r in b.trials)
    scores = [r["evaluation"]["measure"]["test_reward"] for r in b.trials]
    best = b.summary["best_model"]
    assert best["evaluation"] == max(scores) and best["interactions"] == best["episodes"] * 200
    entry = write_summary(tested, tmp_path / "b").data["agents"]["ppo"]
    curve = [r["measure"]["cost_reduction"] for r in b.trials]
    assert entry["interactions_to_best"]["mean"] == (int(np.argmax(curve)) + 1) * 200
    assert entry["best_model"]["interactions"]["mean"] == best["interactions"]
