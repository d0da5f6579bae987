"""The comparison report's view of plan-learned policies (issue 19): the plan-learned agent's
seed-0 run is kept, and its section maps the induced policy's decisions beside the plan its
own table makes, with the policy as rules; a plan-learned activity inside a hierarchy is mapped
too. Checked on tiny comparisons run end to end by `run_comparison` (real runs, real pickles)
against the policies themselves."""

from __future__ import annotations

import html as html_text
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from test_report_goals_policies import _report

from hierarl.experiments.report import write_report
from hierarl.experiments.report_figures import GOAL_HOLDS, PLANS, greedy_map, induced_map
from hierarl.experiments.results import group_records
from hierarl.experiments.store import RunStore
from hierarl.experiments.trials import TrialRun
from hierarl.planner.plan_learned import PlanLearned
from hierarl.worlds import GripperBlock

WORLD = {"kind": "gripper", "start_distance": [1, 6], "start_arm": [0, 4]}
START = {"aperture": 6, "gripping": -1, "arm_height": 2, "distance": 4, "block_elevation": 0}
LEARNED, DECLARED = "plan-learned (learned)", "plan-learned (declared)"


def _slug(label: str) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in label)


@pytest.fixture(scope="module")
def gripper(tmp_path_factory) -> tuple[Path, str]:
    """Two plan-learned agents (support 25 leaves the learned one's smaller leaves
    unconfident after 30 trials) and a hierarchy whose Reach is plan-learned."""
    tmp = tmp_path_factory.mktemp("plan-learned")
    return tmp, _report(tmp, {
        "name": "tiny plan-learned", "world": WORLD, "trials": 30, "block": 10, "seeds": 1,
        "agents": {LEARNED: {"kind": "plan-learned", "table": "learned", "support": 25},
                   "q": {"kind": "hierarchy", "spec": {"approximator": "LinearLMS"},
                         "plans": ["Reach"]},
                   DECLARED: {"kind": "plan-learned", "table": "declared"}},
        "plan_start": START})


@pytest.fixture(scope="module")
def rod(tmp_path_factory) -> tuple[Path, str]:
    """A goal on a derived quantity: the rod's tip at the target (one policy per target)."""
    tmp = tmp_path_factory.mktemp("rod")
    return tmp, _report(tmp, {
        "name": "tiny rod", "world": {"kind": "rod", "size": 10, "task_seed": 0},
        "agents": {"plan-learned (model)": {"kind": "plan-learned", "table": "model"}},
        "trials": 6, "block": 3, "max_steps": 300, "seeds": 1})


def _section(page: str, label: str) -> str:
    """The page's section of `label`'s policy, from its heading to the next one."""
    begin = page.index(f'<h2 id="policy-{_slug(label)}">')
    end = page.find("<h2", begin + 1)
    return page[begin:end if end > 0 else None]


def _pickle(tmp: Path, label: str) -> Path:
    """Where the comparison keeps `label`'s policy (comparison.json says)."""
    return tmp / json.loads((tmp / "comparison.json").read_text())["policies"][label]


def _run(tmp: Path, label: str) -> TrialRun:
    return TrialRun.load(_pickle(tmp, label))


def _start(run: TrialRun, given: dict | None) -> tuple:
    given = given or run.records[0]["start"]
    return tuple(float(given[n]) for n in run.world.space.names)


def _the_policy(agent):
    """The one policy the agent fitted: a main run has one goal."""
    (fitted,) = [(m, p) for m, p in agent.policies.values() if p.fitted]
    return fitted


def _expected(agent, state: tuple, operators: list[str]) -> int:
    """What a map's cell must be, from the policy itself."""
    goal = dict(agent.goal)
    if agent.world.goal_holds(state, goal):
        return GOAL_HOLDS
    mapped, policy = _the_policy(agent)
    decision = policy.decide(mapped.map(state, tuple(goal.values()) if mapped.goal_index else ()))
    return operators.index(decision[0]) if decision is not None and decision[1] else PLANS


def _cells(m, start: tuple, space):
    ix, iy = space.index(m.x_var), space.index(m.y_var)
    for j, y in enumerate(m.ys):
        for i, x in enumerate(m.xs):
            s = list(start)
            s[ix], s[iy] = float(x), float(y)
            yield tuple(s), m.ops[j, i]


def test_the_plan_learned_agents_seed_0_run_is_kept(gripper):
    tmp, _ = gripper
    main = group_records(RunStore(tmp / "main"))
    for label in (LEARNED, DECLARED):
        run = _run(tmp, label)
        assert [t["steps"] for t in run.records] == [t["steps"] for t in main[label][0].trials]
        assert main[label][0].header["seed"] == 0


@pytest.mark.parametrize("label", [LEARNED, DECLARED])
def test_the_map_is_the_induced_policys_decision(gripper, label):
    tmp, page = gripper
    run = _run(tmp, label)
    agent, start = run.agent, _start(run, START)
    m = induced_map(agent, label, start)
    operators = [e.name for e in run.world.effectors]
    assert m.operators == operators and m.chooser == "induced"
    for state, code in _cells(m, start, run.world.space):
        assert code == _expected(agent, state, operators)
    section = _section(page, label)
    if m.uniform is None:
        figure = section[section.index(f'<figure id="induced-{_slug(label)}">'):]
        shown = {m.operators[c] if c >= 0 else "not confident: it plans"
                 for c in np.unique(m.ops).tolist() if c != GOAL_HOLDS}
        assert all(f">{name}<" in figure for name in shown)  # the legend names each
    else:
        assert f"The same everywhere over {m.x_var} × {m.y_var}: {m.uniform}." in section


def test_confident_cells_and_planning_cells_both_show(gripper):
    """Support 25 leaves the learned agent's leaves of fewer examples unconfident: the map
    marks those states as planning and names the operator elsewhere."""
    tmp, _ = gripper
    run = _run(tmp, LEARNED)
    m = induced_map(run.agent, LEARNED, _start(run, START))
    codes = set(np.unique(m.ops).tolist())
    assert PLANS in codes and any(c >= 0 for c in codes)


@pytest.mark.parametrize("label", [LEARNED, DECLARED])
def test_the_rules_and_what_they_were_induced_from_are_shown(gripper, label):
    tmp, page = gripper
    run = _run(tmp, label)
    section = html_text.unescape(_section(page, label))
    _, policy = _the_policy(run.agent)
    rules, lines = policy.rules(), policy.text().splitlines()
    more = re.search(r"… ([\d,]+) more lines", section)  # a large tree is cut
    shown = len(lines) - (int(more.group(1).replace(",", "")) if more else 0)
    assert shown >= min(len(lines), 10) and "\n".join(lines[:shown]) in section
    assert (f"{len(rules):,} rules, {sum(r.confident for r in rules):,} of them confident"
            in section)
    reached = sum(1 for t in run.records if t["info"]["examples_added"])
    assert (f"reached the goal in {reached:,} of its {len(run.records):,} trials" in section
            and f"{sum(policy.examples.values()):,} plan steps as examples" in section)


@pytest.mark.parametrize("label", [LEARNED, DECLARED])
def test_the_explained_plan_replays_to_the_goal_under_the_agents_table(gripper, label):
    tmp, page = gripper
    run = _run(tmp, label)
    agent, start = run.agent, _start(run, START)
    goal = dict(agent.goal)
    plan = agent.planner.plan(start, goal)
    state = start
    for step in plan:
        state = agent.table.predict(state, step.operator)
        assert state == step.predicted
    assert run.world.goal_holds(state, goal)
    # shown in full with the first policy whose plan it is, linked to from the others
    assert plan.explain() in html_text.unescape(page)
    if plan.explain() not in html_text.unescape(_section(page, label)):
        assert "The explained plan from this start state to this goal is the one shown" in (
            _section(page, label))


def test_a_policy_never_fitted_is_one_sentence(gripper, tmp_path):
    """No trial within the cap reaches the goal (at least 21 steps from any start), so no
    plan ever reached it and nothing was induced."""
    tmp, _ = gripper
    directory = tmp_path / "comparison"
    shutil.copytree(tmp, directory)
    world = GripperBlock(start_distance=(1, 6), start_arm=(0, 4))
    run = TrialRun(world, PlanLearned("learned"), 3, [0, 0], max_steps=15)
    while not run.done:
        run.step()
    assert not any(p.fitted for _, p in run.agent.policies.values())
    run.save(_pickle(directory, LEARNED))
    page, _ = write_report(directory, directory / "report.html")
    section = _section(page.read_text(), LEARNED)
    assert "was never fitted" in section and "<figure" not in section


def test_a_plan_learned_activity_is_mapped_by_its_induced_policy(gripper):
    tmp, page = gripper
    run = _run(tmp, "q")
    executor, start = run.agent, _start(run, START)
    node = executor.nodes["Reach"]
    operators = [o.name for o in node.ops]
    m = greedy_map(executor, "Reach", start, {})
    assert m.chooser == "induced"
    for state, code in _cells(m, start, run.world.space):
        goal = node.goal(state, {})
        if node.mapped.achieved(state, goal):
            assert code == GOAL_HOLDS
            continue
        decision = node.control.agent.decision(state, dict(zip(node.activity.goal, goal)))
        assert code == (operators.index(decision[0]) if decision and decision[1] else PLANS)
    section = _section(page, "q")
    assert (f"Reach: induced policy's operator over {m.x_var} × {m.y_var}" in section
            if m.uniform is None else
            f"Reach: the same operator everywhere over {m.x_var} × {m.y_var}: {m.uniform}"
            in section)


def test_a_goal_on_a_derived_quantity_maps_the_policy_of_the_runs_target(rod):
    tmp, page = rod
    label = "plan-learned (model)"
    run = _run(tmp, label)
    agent, start = run.agent, _start(run, None)
    goal = dict(agent.goal)
    assert not all(n in run.world.space for n in goal)  # the tip's target
    mapped, policy = _the_policy(agent)
    assert agent.policies[tuple(sorted(goal.items()))][1] is policy
    m = induced_map(agent, label, start)
    operators = [e.name for e in run.world.effectors]
    for state, code in _cells(m, start, run.world.space):
        assert code == _expected(agent, state, operators)
    section = html_text.unescape(_section(page, label))
    assert policy.text().rstrip("\n") in section and "one policy per target" in section
    assert f"goal {', '.join(f'{k}={v:g}' for k, v in goal.items())}: " in section
    # the plan its table makes reaches the target's region, and is the one shown
    from hierarl.planner import GoalRegion

    plan = agent.planner.plan(start, goal, GoalRegion(agent.table.space, goal,
                                                      run.world.goal_states(goal)))
    state = start
    for step in plan:
        state = agent.table.predict(state, step.operator)
    assert run.world.goal_holds(state, goal) and plan.explain() in section


def test_a_large_induced_policy_is_cut_with_its_size_said():
    """A tree grown fully over many distinct plan steps (the arm's runs: ~1,800 lines) is
    printed as its first lines and the count of its rules, not whole."""
    from hierarl.experiments.report import _rules
    from hierarl.planner.plan_learned import InducedPolicy
    from hierarl.state import MappedState, StateSpace, StateVar

    space = StateSpace([StateVar("x", 0, 63), StateVar("y", 0, 63)])
    mapped = MappedState(space, ())
    policy = InducedPolicy(mapped.feature_names)
    for x in range(64):  # a checkerboard of 4 x 4 squares: a leaf per square at least
        for y in range(64):
            policy.add((float(x), float(y)), ("left", "right")[(x // 4 + y // 4) % 2])
    policy.fit()
    lines = policy.text().splitlines()
    (block,) = _rules({(("target", 1.0),): (mapped, policy)})
    shown = block.text.splitlines()
    assert len(lines) > len(shown) > 10
    assert shown[0] == f"goal target=1: {len(policy.rules()):,} rules, " \
        f"{sum(r.confident for r in policy.rules()):,} of them confident"
    assert shown[1:-1] == lines[:len(shown) - 2]
    assert shown[-1].startswith(f"… {len(lines) - len(shown) + 2:,} more lines")
