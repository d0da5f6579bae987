"""The plan-learned agent (`PlanLearned`): it acts from its induced policy only where the
policy is confident and the table agrees, replans (and learns) where a policy step fails, is
deterministic under a seed, and its readable policy is the policy it acts from."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from hierarl.checks import check_agent_factory
from hierarl.domains import make_world
from hierarl.domains.gripper import GripperBlock
from hierarl.domains.gripper.obstructed import ObstructedGripper
from hierarl.errors import SpecError
from hierarl.experiments.spec import agent_spec
from hierarl.experiments.trials import TrialRun
from hierarl.planner import InducedPolicy, PlanLearned, PlanLearnedAgent, Planner

GOAL = {"gripping": 1, "block_elevation": 20}


def _trained(trials: int = 40, seed: int = 0, **settings) -> TrialRun:
    run = TrialRun(GripperBlock(), PlanLearned("declared", **settings), trials, seed,
                   max_steps=1000)
    while not run.done:
        run.step()
    return run


def _sampled_states(n: int, seed: int) -> list[tuple]:
    """States of the gripper's whole space, gripped or not (not only those plans visit)."""
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(n):
        a, h, d = int(rng.integers(0, 11)), int(rng.integers(0, 21)), int(rng.integers(0, 26))
        gripped = d == 0 and a == 4 and rng.random() < 0.5
        states.append((a, 1 if gripped else -1, h, d, h if gripped else 0))
    return states


@pytest.fixture(scope="module")
def trained() -> TrialRun:
    return _trained()


def test_the_agent_learns_a_policy_it_then_acts_from_at_the_planners_efficiency(trained):
    records = trained.records
    assert all(r["success"] for r in records)
    late = records[-10:]
    assert sum(r["info"]["policy_steps"] for r in late) > sum(r["info"]["planned_steps"]
                                                                for r in late)
    # every policy step is checked by the table's (exact, on the gripper) estimate: optimal
    assert all(r["steps"] == r["min_steps"] for r in records)
    for r in records:
        info = r["info"]
        assert info["policy_steps"] + info["planned_steps"] + info["exploration_steps"] == \
            r["steps"]


def test_the_policy_never_acts_where_it_is_not_confident():
    agent: PlanLearnedAgent = _trained(trials=5, support=40).agent  # confident in some states
    mapped, policy = agent.policy(GOAL)
    world = GripperBlock()
    goal = tuple(GOAL.values())
    confident = unconfident = 0
    for state in _sampled_states(400, seed=1):
        world.set_state(state)
        before = agent.policy_steps
        acted = agent._act_unplanned(world, state, GOAL)
        operator, sure = policy.decide(mapped.map(state, goal))
        if not sure:
            unconfident += 1
            assert acted is None and agent.policy_steps == before, \
                f"the policy acted in {state}, where its leaf is not confident"
        elif acted is not None:
            confident += 1
            assert acted[0] == world._transition(state, world.effector(operator).index)
    assert confident and unconfident  # both cases were exercised


def test_without_confidence_anywhere_every_step_is_planned():
    run = _trained(trials=10, support=1e9)
    assert sum(r["info"]["policy_steps"] for r in run.records) == 0
    assert sum(r["info"]["unconfident"] for r in run.records) > 0
    assert all(r["info"]["planned_steps"] == r["steps"] for r in run.records)


def test_a_failing_policy_step_triggers_a_replan_and_new_examples():
    run = _trained(trials=60)
    agent: PlanLearnedAgent = run.agent
    # a barrier on the track: loc+1 from distance 13 does nothing unless the arm is at 5;
    # the policy (and the declared table) do not know it
    run.retarget(ObstructedGripper(at=12, height=5, appears=0))
    start = (6, -1, 0, 20, 0)
    policy = agent.policy(GOAL)[1]
    before = Counter(policy.examples)
    outcome = agent.run_trial(start, 0)
    info = outcome.info
    assert outcome.success
    assert info["policy_failures"] >= 1
    assert info["replans"] >= info["policy_failures"]
    assert info["examples_added"] > 0
    added = policy.examples - before
    assert sum(added.values()) == info["examples_added"]
    # the replan from the failure on is among them: at the barrier (distance 13), the arm
    # is raised, which the policy never did there
    distance = policy.feature_names.index("distance")
    assert any(x[distance] == 13 and op == "arm+1" for x, op in added)
    assert not any(x[distance] == 13 and op == "arm+1" for x, op in before)


def test_examples_and_records_are_deterministic_under_a_seed():
    first, again, other = _trained(20, seed=3), _trained(20, seed=3), _trained(20, seed=4)
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_seconds"} |
                        {"info": {k: v for k, v in r["info"].items() if "seconds" not in k}}
                        for r in rs]
    assert strip(first.records) == strip(again.records)
    assert first.agent.policy(GOAL)[1].examples == again.agent.policy(GOAL)[1].examples
    assert first.agent.policy(GOAL)[1].text() == again.agent.policy(GOAL)[1].text()
    assert strip(first.records) != strip(other.records)



@pytest.mark.parametrize("seed", [3, 7])
def test_until_its_policy_first_acts_it_is_the_planner_with_the_same_seed(seed):
    """The induced policy draws nothing from the agent's generator, so the exploration (the
    learned table's whole cost before its first plan) is the planner's: the two agents are
    compared on the same luck, not on two samples of it."""
    runs = [TrialRun(GripperBlock(), factory, 4, seed, max_steps=1000)
            for factory in (Planner("learned"), PlanLearned("learned"))]
    for run in runs:
        while not run.done:
            run.step()
    planner, learned = (run.records for run in runs)
    acted = next((i for i, r in enumerate(learned) if r["info"]["policy_steps"]), len(learned))
    before = learned[:acted]
    assert any(not r["success"] for r in before) and any(r["success"] for r in before)
    keys = ("start", "steps", "success")
    counts = ("exploration_steps", "surprises", "plans")
    for p, q in zip(planner, before):
        assert [p[k] for k in keys] + [p["info"][k] for k in counts] == \
            [q[k] for k in keys] + [q["info"][k] for k in counts]

@pytest.mark.parametrize("induction", ["tree", "lookup"])
def test_the_readable_policy_matches_its_decisions_on_sampled_states(induction):
    agent = _trained(30, induction=induction).agent
    mapped, policy = agent.policy(GOAL)
    rules = policy.rules()
    assert rules and any(r.confident for r in rules)
    names = mapped.feature_names
    goal = tuple(GOAL.values())
    checked = 0
    for state in _sampled_states(300, seed=2):
        x = mapped.map(state, goal)
        decision = policy.decide(x)
        covering = [r for r in rules if r.matches(dict(zip(names, x)))]
        if decision is None:  # lookup: a mapped state never seen
            assert induction == "lookup" and not covering
            continue
        assert len(covering) == 1, f"{len(covering)} rules cover {state}"
        assert (covering[0].operator, covering[0].confident) == decision
        checked += 1
    assert checked
    if induction == "tree":  # the compiled walk is sklearn's decision, and export_text names it
        xs = np.array([mapped.map(s, goal) for s in _sampled_states(300, seed=2)])
        assert list(policy.tree.predict(xs)) == [policy.decide(x)[0] for x in xs]
        text = policy.text()
        assert all(name in text for name in {c[0] for r in rules for c in r.conditions})


def test_the_policy_generalizes_beyond_the_states_its_examples_came_from(trained):
    policy = trained.agent.policy(GOAL)[1]
    seen = {x for x, _ in policy.examples}
    mapped = trained.agent.policy(GOAL)[0]
    unseen = [s for s in _sampled_states(300, seed=5)
              if tuple(mapped.map(s, tuple(GOAL.values()))) not in seen]
    assert unseen and any(policy.decide(mapped.map(s, tuple(GOAL.values())))[1] for s in unseen)


def test_bad_settings_are_spec_errors_naming_the_setting():
    for bad, word in (({"table": "guessed"}, "table"), ({"purity": 0}, "purity"),
                      ({"support": -1}, "support"), ({"induction": "forest"}, "induction")):
        with pytest.raises(SpecError, match=word):
            PlanLearned(**bad)
    with pytest.raises(SpecError, match="purity"):
        InducedPolicy(["x"], purity=1.5)


def test_the_agent_kind_is_named_on_the_command_line_and_in_specs():
    factory = agent_spec("plan-learned:learned").factory()
    assert factory == PlanLearned("learned") and factory.name == "plan-learned:learned"
    with pytest.raises(SpecError, match="plan-learned"):
        agent_spec("plan-learned:guessed")


@pytest.mark.parametrize("table", ["declared", "learned"])
def test_it_meets_the_agent_contract(table):
    assert check_agent_factory(PlanLearned(table), make_world("gripper"), trials=3,
                               max_steps=200) is None


@pytest.mark.parametrize("missing", [False, True])
def test_the_grown_tree_is_scikit_learns_checked_fit_of_the_same_samples(missing):
    """`_grown_tree` (integer codes, float32, no checks) grows the tree the checked `fit` of
    the string operators does: the same nodes, thresholds, values and classes, the same
    text; a sample with a missing value goes through the checked fit itself."""
    from sklearn.tree import DecisionTreeClassifier, export_text

    from hierarl.planner.plan_learned import _grown_tree, _Samples

    rng = np.random.default_rng(3)
    ops = ["raise", "open", "move-left", "grasp", "lower"]
    samples = _Samples(4)
    for _ in range(600):  # repeats (weights > 1), ties between operators, a growing buffer
        features = tuple(float(v) for v in rng.integers(0, 6, 4))
        samples.add((features, ops[int(rng.integers(0, len(ops)))]), int(rng.integers(1, 4)))
    if missing:
        samples.add(((float("nan"), 1.0, 2.0, 3.0), "open"))
    x, y, weight = samples.arrays()
    for seed in (0, 7):
        reference = DecisionTreeClassifier(random_state=seed).fit(x, y, sample_weight=weight)
        grown = _grown_tree(samples, seed)
        for field in ("children_left", "children_right", "feature", "threshold", "value",
                      "weighted_n_node_samples", "impurity"):
            assert np.array_equal(getattr(grown.tree_, field), getattr(reference.tree_, field),
                                  equal_nan=True), field
        assert grown.classes_.tolist() == reference.classes_.tolist()
        assert grown.classes_.dtype == reference.classes_.dtype
        assert export_text(grown, show_weights=True) == export_text(reference,
                                                                    show_weights=True)
