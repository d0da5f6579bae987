"""The plan-learned agent in the comparisons: every adaptation case of the built-in gripper
comparison reaches its planner, table and policy (a changed goal, a new root goal variable, a
narrower block, new start states, an obstruction), and toward a goal on a derived quantity (the
rod's tip, the arm's end effector) it induces a policy per target, checked by the region's
bound, that never returns to a state of its trial."""

from __future__ import annotations

import pickle
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hierarl.experiments.compare import ComparisonSpec, builtin_spec
from hierarl.experiments.spec import expand
from hierarl.experiments.trials import TrialRun
from hierarl.planner import PlanLearned, PlanLearnedAgent, Planner

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
AGENT = "plan-learned (learned)"
BEFORE, AFTER = 120, 80  # trials before and after the change (the spec's: 800 and 400)


def _adapted(case: str) -> tuple[list[dict], PlanLearnedAgent]:
    """Seed 0 of the plan-learned agent in the built-in comparison's adaptation `case`,
    changed after BEFORE trials: its records and the trained agent."""
    part = builtin_spec().experiments()[case]
    part = part.model_copy(update={"trials": BEFORE + AFTER, "seeds": 1,
                                   "change": part.change.model_copy(update={"at": BEFORE})})
    (config,) = [c for c in expand(part) if c.label == AGENT]
    records: list[dict] = []
    _, trained = config.execute(records, keep=True)
    return records, pickle.loads(trained).agent


def _after(records: list[dict]) -> tuple[list[dict], dict]:
    """The trials after the change and their summed counters."""
    after = [r for r in records if r["phase"] == "after"]
    totals: dict = {}
    for r in after:
        for k, v in r["info"].items():
            if isinstance(v, int):
                totals[k] = totals.get(k, 0) + v
    return after, totals


def test_every_adaptation_case_of_the_builtin_comparison_measures_the_plan_learned_agent():
    spec = builtin_spec()
    assert AGENT in spec.agents and AGENT in spec.adaptation.agents
    cases = [part for name, part in spec.experiments().items() if name.startswith("adapt-")]
    assert len(cases) == len(spec.adaptation.cases) == 5
    for part in cases:
        assert AGENT in {c.label for c in expand(part)}


@pytest.mark.parametrize("case, goal", [
    ("adapt-goal-lift-only-to-10", {"gripping": 1.0, "block_elevation": 10.0}),
    ("adapt-goal-fetch-the-block-back", {"gripping": 1.0, "block_position": 0.0}),
])
def test_a_goal_change_reaches_the_plan_learned_agents_plans_and_policy(case, goal):
    records, agent = _adapted(case)
    after, counts = _after(records)
    assert all(r["goal"] == goal for r in after) and all(r["success"] for r in after)
    assert np.mean([r["efficiency"] for r in after[-20:]]) == 1.0
    # the policy acts for the new goal: the old one's where the mapped state covers it
    # (elevation 10 is the same goal variables), a new one induced from new plans where the
    # goal is on a variable the old root never used (the block's position)
    assert counts["policy_steps"] > counts["planned_steps"]
    mapped, policy = agent.policy(goal)
    assert policy.fitted
    if "block_position" in goal:
        assert counts["examples_added"] > 0 and len(agent.policies) == 2


@pytest.mark.parametrize("case", ["adapt-world-block-width-3",
                                  "adapt-world-start-aperture-0-10",
                                  "adapt-obstruction-on-the-track"])
def test_a_changed_world_reaches_the_plan_learned_agents_table_and_policy(case):
    records, agent = _adapted(case)
    after, counts = _after(records)
    assert all(r["success"] for r in after)
    assert np.mean([r["efficiency"] for r in after[-20:]]) <= 1.01
    assert counts["policy_steps"] > 0 and counts["examples_added"] > 0
    if case != "adapt-world-start-aperture-0-10":
        # the world no longer does what the table learned: surprises, replans from them, and
        # the replans' steps are new examples
        assert counts["surprises"] > 0 and counts["replans"] > 0
    else:  # starts never seen (an aperture below the block's width): planned, then induced
        assert min(r["start"]["aperture"] for r in after) < 4
        assert counts["plans"] > 0


# -- toward a goal on a derived quantity ---------------------------------------------------

def _rod(factory, trials: int = 60):
    spec = ComparisonSpec.model_validate(tomllib.loads(
        (EXPERIMENTS / "compare_rod.toml").read_text()))
    run = TrialRun(spec.world.build(), factory, trials, 0, max_steps=spec.max_steps)
    while not run.done:
        run.step()
    return run, spec


def test_toward_a_region_the_policy_replays_and_generalizes_its_plans_at_the_planners_cost():
    run, _ = _rod(PlanLearned("model"))
    planner, _ = _rod(Planner("model"))
    agent: PlanLearnedAgent = run.agent
    records = run.records
    assert [r["efficiency"] for r in records] == [r["efficiency"] for r in planner.records]
    late = records[-10:]
    assert all(r["info"]["policy_steps"] == r["steps"] for r in late)
    # one policy, for this target, over the rod's own variables (no mapped goal)
    ((key, (mapped, policy)),) = agent.policies.items()
    assert dict(key) == run.world.default_goal and mapped.feature_names == run.world.space.names
    assert policy.fitted


def test_a_policy_step_toward_a_region_never_returns_to_a_state_of_its_trial():
    """The region's bound stays flat over most of a rod's plan, so a policy step there is not
    checked by progress; it must reach a state the policy was not asked in yet, so the
    policy cannot loop."""
    run, _ = _rod(PlanLearned("learned"), trials=30)
    agent: PlanLearnedAgent = run.agent
    world = run.world
    # the trained start, and poses a few random moves from it (the policy knows them less)
    rng = np.random.default_rng(0)
    starts = [next(iter(world.start_states()))]
    for _ in range(6):
        state = starts[0]
        for _ in range(int(rng.integers(2, 8))):
            state = world.model(state, int(rng.integers(len(world.effectors))))
        starts.append(state)
    acted = 0
    for trial, start in enumerate(starts):
        info = agent.run_trial(start, trial).info
        asked = info["policy_steps"] + info["unconfident"] + info["vetoes"]
        assert len(agent._visited) == asked  # every state it was asked in, once
        acted += info["policy_steps"]
    assert acted


def test_an_obstacle_across_a_replayed_path_triggers_a_replan_and_new_examples():
    run, spec = _rod(PlanLearned("model"))
    agent: PlanLearnedAgent = run.agent
    policy = agent.policy(run.world.default_goal)[1]
    before = sum(policy.examples.values())
    case = spec.adaptation.cases[0]
    assert case.change.name == "obstacle added"
    run.retarget(case.change.world.build())
    first = agent.run_trial(next(iter(run.world.start_states())), 0).info
    assert first["policy_failures"] == 1 and first["replans"] >= 1
    assert first["examples_added"] > 0
    assert sum(policy.examples.values()) == before + first["examples_added"]
    # the next trial does not take the blocked step again: the table now predicts it does
    # nothing, and the policy's step there is vetoed (planned round)
    again = agent.run_trial(next(iter(run.world.start_states())), 1).info
    assert again["policy_failures"] == 0 and again["policy_steps"] > 0


def test_a_moved_target_gets_a_policy_of_its_own():
    run, spec = _rod(PlanLearned("model"), trials=20)
    agent: PlanLearnedAgent = run.agent
    old = agent.policy(run.world.default_goal)[1]
    examples = dict(old.examples)
    moved = next(c for c in spec.adaptation.cases if c.change.name == "target moved")
    run.retarget(moved.change.world.build())
    for trial in range(10):
        agent.run_trial(next(iter(run.world.start_states())), trial)
    assert len(agent.policies) == 2 and dict(old.examples) == examples
    assert agent.policy(run.world.default_goal)[1].fitted


@pytest.mark.parametrize("world", ["navigation", "advection"])
def test_a_continuous_world_is_refused_naming_the_planner_and_its_variables(world):
    from hierarl.agent import require_support
    from hierarl.domains import make_world
    from hierarl.errors import SpecError

    built = make_world(world)
    with pytest.raises(SpecError) as err:
        require_support(PlanLearned("learned"), built)
    text = str(err.value)
    assert "plan-learned:learned" in text and "means-ends planner" in text
    assert "continuous variables" in text and built.space.names[0] in text


def test_a_region_policys_examples_are_deterministic_under_a_seed():
    runs = [_rod(PlanLearned("learned"), trials=15)[0] for _ in range(2)]
    goal = runs[0].world.default_goal
    first, again = (run.agent.policy(goal)[1] for run in runs)
    assert first.examples and first.examples == again.examples
    assert first.text() == again.text()
    other = TrialRun(runs[0].world, PlanLearned("learned"), 15, 1, max_steps=2000)
    while not other.done:
        other.step()
    assert other.agent.policy(goal)[1].examples != first.examples


def test_a_region_policys_rules_are_its_decisions_over_the_rods_poses():
    run, _ = _rod(PlanLearned("model"), trials=20)
    mapped, policy = run.agent.policy(run.world.default_goal)
    rules = policy.rules()
    rng = np.random.default_rng(4)
    space = run.world.space
    for _ in range(200):  # poses anywhere in the space, not only those plans passed
        pose = tuple(float(rng.integers(v.low, v.high + 1)) for v in space)
        x = mapped.map(pose, ())
        (rule,) = [r for r in rules if r.matches(dict(zip(space.names, x)))]
        assert (rule.operator, rule.confident) == policy.decide(x)
