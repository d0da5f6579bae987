"""The comparison report's goal column, flat learners' greedy maps and median trial time,
checked on tiny comparisons run end to end by `run_comparison` (real runs, real pickles)."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hierarl.activities.flat import FlatQ
from hierarl.experiments.compare import ComparisonSpec, run_comparison
from hierarl.experiments.report import compute_time, root_goals, write_report
from hierarl.experiments.report_figures import GOAL_HOLDS, TIED, UNLEARNED, flat_greedy_map
from hierarl.experiments.results import group_records
from hierarl.experiments.store import RunStore
from hierarl.experiments.trials import TrialRun
from hierarl.worlds import GripperBlock, PlanarArm


def _report(tmp: Path, spec: dict) -> str:
    run_comparison(ComparisonSpec.model_validate(spec), tmp, backend="sequential", n_jobs=1)
    html, _ = write_report(tmp, tmp / "report.html")
    return html.read_text()


def _metric(html: str, key: str) -> str:
    match = re.search(rf'data-metric="{re.escape(key)}"[^>]*>([^<]*)<', html)
    assert match, f"no cell {key!r} in the report"
    return match.group(1)


@pytest.fixture(scope="module")
def rod(tmp_path_factory) -> tuple[Path, str]:
    tmp = tmp_path_factory.mktemp("rod")
    return tmp, _report(tmp, {
        "name": "tiny rod", "world": {"kind": "rod", "size": 10, "task_seed": 0},
        "agents": {"Sarsa": {"kind": "sarsa", "goal_reward": 1000.0},
                   "flat Q": {"kind": "flat", "alpha": 1.0},
                   "planner": {"kind": "planner", "mode": "learned"}},
        "trials": 6, "block": 3, "max_steps": 300, "seeds": 2})


@pytest.fixture(scope="module")
def arm(tmp_path_factory) -> tuple[Path, str]:
    tmp = tmp_path_factory.mktemp("arm")
    return tmp, _report(tmp, {
        "name": "tiny arm", "world": {"kind": "arm"},
        "agents": {"reach": {"kind": "hierarchy", "name": "reach"},
                   "flat Q": {"kind": "flat", "alpha": 1.0}},
        "trials": 4, "block": 2, "max_steps": 150, "seeds": 1,
        "plan_start": {"q0": -8, "q1": 6, "q2": -4}})


def test_trials_record_their_root_goal(arm):
    tmp, _ = arm
    goals = {key: root_goals(runs) for key, runs in group_records(RunStore(tmp / "main")).items()}
    world = PlanarArm()
    assert goals == {"reach": [world.joint_goal()], "flat Q": [world.default_goal]}


def test_two_root_goals_are_both_stated(arm):
    _, html = arm
    world = PlanarArm()
    assert "root goal" in html and "oracle: mean min steps" in html
    assert _metric(html, "goal:reach") == ", ".join(f"{k}={v:g}"
                                                   for k, v in world.joint_goal().items())
    assert _metric(html, "goal:flat Q") == ", ".join(f"{k}={v:g}"
                                                    for k, v in world.default_goal.items())
    assert "Pairs with different goals compare different tasks: reach with flat Q." in html


def test_one_root_goal_adds_no_goal_column(rod):
    _, html = rod
    assert "root goal" not in html and "compare different tasks" not in html


def test_a_greedy_map_per_flat_learner(rod):
    tmp, html = rod
    for label in ("Sarsa", "flat Q"):
        assert (tmp / "policies" / f"{label.lower().replace(' ', '-')}.pkl").is_file()
        assert f'<figure id="greedy-{label.replace(" ", "-")}">' in html
        assert f"The policy of {label}: its greedy effector" in html
    assert html.count("<figure id=\"greedy-") == 2
    # the rod declares no difference table: a sentence says so beside each map
    assert html.count("declares no difference table") == 2


def test_median_time_per_trial_is_the_run_files(rod):
    tmp, html = rod
    for key, runs in group_records(RunStore(tmp / "main")).items():
        walls = [t["wall_seconds"] for r in runs for t in r.trials]
        assert _metric(html, f"time_median:{key}") == f"{np.median(walls) * 1e3:.2f}"
        assert _metric(html, f"time_mean:{key}") == f"{np.mean(walls) * 1e3:.2f}"
        assert compute_time(runs).per_trial_median == pytest.approx(np.median(walls))


def test_flat_greedy_map_is_the_tables_argmax():
    world = GripperBlock(start_distance=(1, 4), start_arm=(0, 2))
    run = TrialRun(world, FlatQ(alpha=1.0), 8, seed=3, max_steps=300)
    while not run.done:
        run.step()
    agent = run.agent
    start = tuple(float(run.records[0]["start"][n]) for n in world.space.names)
    m = flat_greedy_map(agent, "flat", start, axes=("distance", "arm_height"))
    ix, iy = world.space.index("distance"), world.space.index("arm_height")
    kinds = set()
    for j, y in enumerate(m.ys):
        for i, x in enumerate(m.xs):
            s = list(start)
            s[ix], s[iy] = float(x), float(y)
            q = agent.values(tuple(s))
            if world.goal_holds(tuple(s), agent.goal):
                expected = GOAL_HOLDS
            elif np.all(q == agent.spec.initial_value):
                expected = UNLEARNED
            elif np.sum(q == q.max()) > 1:
                expected = TIED
            else:
                expected = int(np.argmax(q))
            assert m.ops[j, i] == expected
            kinds.add(min(expected, 0))
    assert {0, UNLEARNED} <= kinds  # learned cells and unlearned ones (no goal on this slice)
    assert m.operators == [e.name for e in world.effectors]


def test_explained_plan_beside_the_flat_map_reaches_the_point_goal(arm):
    _, html = arm
    # the flat learner's goal is the target point: the plan is regressed into its GoalRegion
    assert "for goal target_x = " in html
    assert html.count("<pre>minimum steps ") == 2  # one beside Reach's map, one beside flat Q's


@given(st.lists(st.lists(st.floats(0.0, 10.0), min_size=1, max_size=6), min_size=1,
                max_size=4))
def test_compute_time_summarises_every_trial(walls):
    runs = [SimpleNamespace(trials=[{"wall_seconds": w, "decisions": 2} for w in run])
            for run in walls]
    flat = [w for run in walls for w in run]
    t = compute_time(runs)
    assert t.per_trial_median == pytest.approx(float(np.median(flat)))
    assert t.per_trial_mean * len(flat) == pytest.approx(sum(flat))
    assert t.per_decision * 2 == pytest.approx(t.per_trial_mean)
    assert min(flat) <= t.per_trial_median <= max(flat)


@given(st.lists(st.sampled_from([{"a": 1.0}, {"a": 2.0}, {"b": 1.0}, {"a": 1.0, "b": 0.0}]),
                max_size=12))
def test_root_goals_are_the_distinct_goals_in_order(goals):
    runs = [SimpleNamespace(trials=[{"goal": g} for g in goals[:5]]),
            SimpleNamespace(trials=[{"goal": g} for g in goals[5:]] + [{}])]
    expected = []
    for g in goals:
        if g not in expected:
            expected.append(g)
    assert root_goals(runs) == expected
