"""The means-ends planner: difference tables, optimal and explained plans, monitoring, errors."""

from __future__ import annotations

import json
import re
import time

import numpy as np
import pytest

from conftest import time_limit
from hierarl import GripperBlock
from hierarl.errors import SpecError
from hierarl.planner import (DifferenceTable, Effect, MeansEnds, PlannerAgent, PlanningError,
                             Precondition)
from hierarl.domains.gripper import gripper_effects, gripper_table
from hierarl.planner.table import _reachable

LIFT = {"gripping": 1, "block_elevation": 20}
NAMES = ["loc+1", "loc-1", "aperture+1", "aperture-1", "arm+1", "arm-1"]


def held_out_starts(world, n=100, seed=10_000):
    rng = np.random.default_rng(seed)
    return [world.reset(rng) for _ in range(n)]


def train_learned(world, seed, goal=LIFT, trials=200):
    """A learned-mode agent after `trials` trials from seeded random starts."""
    starts_ss, explore_ss = np.random.SeedSequence(seed).spawn(2)
    starts = np.random.default_rng(starts_ss)
    agent = PlannerAgent.for_world(world, "learned", np.random.default_rng(explore_ss),
                                   max_expansions=5000)
    for _ in range(trials):
        agent.reach(world, world.reset(starts), goal, max_steps=20_000)
    return agent


# ----------------------------------------------------------------------------- the table


@pytest.mark.parametrize("solid", [False, True])
@pytest.mark.parametrize("width", [0, 4, 10])
def test_declared_and_derived_tables_predict_the_model_on_every_reachable_state(width, solid):
    world = GripperBlock(width, solid=solid)
    states = _reachable(world, world.start_states())
    for table in (gripper_table(world), DifferenceTable.from_model(world)):
        wrong = [(s, e.name) for s in states for e in world.effectors
                 if table.predict(s, e.name) != world.model(s, e.index)]
        assert wrong == []


def test_tree_preconditions_predict_the_model_too():
    world = GripperBlock(4)
    table = DifferenceTable.from_model(world, preconditions="tree")
    states = _reachable(world, world.start_states())
    assert all(table.predict(s, e.name) == world.model(s, e.index)
               for s in states for e in world.effectors)


def test_the_automatic_grip_and_the_lifted_block_are_conditional_effects():
    world = GripperBlock(4)
    table = DifferenceTable.from_model(world)
    grips = [e for e in table.effects("loc+1") if e.variable == "gripping"]
    assert len(grips) == 1
    assert {str(c) for c in grips[0].conditions} >= {"aperture == 4", "arm_height == 0"}
    lifts = [e for e in table.effects("arm+1") if e.variable == "block_elevation"]
    assert [e.delta for e in lifts] == [1]
    assert Precondition("gripping", "==", 1) in lifts[0].conditions or \
        Precondition("gripping", ">=", 1) in lifts[0].conditions


def test_only_transitions_that_change_something_make_effects():
    world = GripperBlock(4)
    table = DifferenceTable(world.space, NAMES)
    table.observe((4, -1, 0, 0, 0), "loc+1", (4, -1, 0, 0, 0))
    assert len(table) == 0
    table.observe((4, -1, 0, 3, 0), "loc+1", (4, -1, 0, 2, 0))
    assert [(e.variable, e.delta) for e in table.effects("loc+1")] == [("distance", -1)]
    assert table.predict((4, -1, 0, 7, 0), "loc+1") == (4, -1, 0, 6, 0)


@pytest.mark.parametrize("preconditions", ["intersection", "tree"])
def test_a_move_that_meets_its_bound_is_no_evidence_against_its_effect(preconditions):
    """Every rise seen so far had the gripper open (aperture 10); the one application with it
    half closed was at the top, where the arm cannot rise. That no-op agrees with "arm +1"
    clipped to the bound, so it must not make `aperture == 10` a precondition: a planner that
    believed it would open the gripper before every rise (dropping a held block) and never
    see a rise that would refute it -- the trap a whole plan-learned Obtain tree fell into."""
    world = GripperBlock(4)
    table = DifferenceTable(world.space, NAMES, preconditions=preconditions)
    for height in range(5):
        table.observe((10, -1, height, 3, 0), "arm+1", (10, -1, height + 1, 3, 0))
    table.observe((5, -1, 20, 0, 0), "arm+1", (5, -1, 20, 0, 0))
    (rise,) = table.effects("arm+1")
    assert "aperture" not in {c.variable for c in rise.conditions}
    assert table.predict((5, -1, 7, 0, 0), "arm+1") == (5, -1, 8, 0, 0)


def test_one_failure_is_an_exception_of_its_state_and_two_make_a_precondition():
    """A world's effectors are deterministic: one failure excepts its state, the effect keeps
    holding elsewhere (a planner that believed a face would never test the operator outside
    it again); a second failure beyond the same face makes it a condition."""
    world = GripperBlock(4)
    table = DifferenceTable(world.space, NAMES)
    for distance in range(6, 12):
        table.observe((10, -1, 3, distance, 0), "arm+1", (10, -1, 4, distance, 0))
    table.observe((10, -1, 0, 0, 0), "arm+1", (10, -1, 0, 0, 0))
    (rise,) = table.effects("arm+1")
    assert rise.conditions == () and rise.exceptions == {(10, -1, 0, 0, 0)}
    assert table.predict((10, -1, 0, 0, 0), "arm+1") == (10, -1, 0, 0, 0)
    assert table.predict((10, -1, 0, 2, 0), "arm+1") == (10, -1, 1, 2, 0)
    table.observe((10, -1, 0, 1, 0), "arm+1", (10, -1, 0, 1, 0))
    (rise,) = table.effects("arm+1")
    assert rise.conditions and not rise.exceptions  # a face of the successes' box excludes both
    for failed in ((10, -1, 0, 0, 0), (10, -1, 0, 1, 0)):
        assert table.predict(failed, "arm+1") == failed


def test_over_children_still_learning_one_failure_changes_no_prediction_two_in_a_row_do():
    """A table over child activities (`confirmations=2`, a plan-learned activity's): a child
    still learning may fail once where its operator works, so after one failure the effect
    still predicts in that state (were the state excepted, the planner would never apply the
    operator there again, and nothing would refute it); the same failure again there makes it
    an exception of that state, a success in between starts the count again; failures in two
    states beyond the same face make it a condition."""
    world = GripperBlock(4)
    table = DifferenceTable(world.space, NAMES, confirmations=2)
    for distance in range(6, 12):
        table.observe((10, -1, 3, distance, 0), "arm+1", (10, -1, 4, distance, 0))
    stuck = (10, -1, 0, 0, 0)
    table.observe(stuck, "arm+1", stuck)
    (rise,) = table.effects("arm+1")
    assert rise.conditions == () and not rise.exceptions
    assert table.predict(stuck, "arm+1") == (10, -1, 1, 0, 0)
    table.observe(stuck, "arm+1", (10, -1, 1, 0, 0))  # it works there after all
    table.observe(stuck, "arm+1", stuck)
    assert table.predict(stuck, "arm+1") == (10, -1, 1, 0, 0)
    version = table.version
    table.observe(stuck, "arm+1", stuck)  # twice in a row: confirmed
    (rise,) = table.effects("arm+1")
    assert rise.conditions == () and rise.exceptions == {stuck}
    assert table.version > version  # plans made before the confirmation are stale
    assert table.predict(stuck, "arm+1") == stuck
    assert table.predict((10, -1, 0, 2, 0), "arm+1") == (10, -1, 1, 2, 0)
    table.observe((10, -1, 0, 1, 0), "arm+1", (10, -1, 0, 1, 0))
    (rise,) = table.effects("arm+1")
    assert rise.conditions and not rise.exceptions  # a face of the successes' box excludes both
    for failed in (stuck, (10, -1, 0, 1, 0)):
        assert table.predict(failed, "arm+1") == failed
    with pytest.raises(SpecError, match="confirmations"):
        DifferenceTable(world.space, NAMES, confirmations=0)


def test_a_release_is_learned_as_set_to_not_delta():
    world = GripperBlock(4)
    table = DifferenceTable(world.space, NAMES)
    table.observe((4, 1, 5, 0, 5), "aperture+1", (5, -1, 5, 0, 0))
    table.observe((4, 1, 3, 0, 3), "aperture+1", (5, -1, 3, 0, 0))
    drop = [e for e in table.effects("aperture+1") if e.variable == "block_elevation"]
    assert [(e.delta, e.set_to) for e in drop] == [(None, 0)]


def test_reliability_counts_predictions_and_their_outcomes():
    world = GripperBlock(4)
    table = gripper_table(world)
    for d in (5, 4, 3):
        table.observe((4, -1, 0, d, 0), "loc+1", (4, -1, 0, d - 1, 0))
    move = next(e for e in table.effects("loc+1") if e.variable == "distance")
    assert (move.observed, move.predicted) == (3, 3)
    assert move.reliability == pytest.approx(4 / 5)


def test_table_errors_name_what_is_valid():
    world = GripperBlock(4)
    with pytest.raises(Exception, match="valid operators"):
        gripper_table(world).predict((4, -1, 0, 3, 0), "jump")
    with pytest.raises(Exception, match="valid comparisons"):
        Precondition("distance", "=>", 1)
    with pytest.raises(Exception, match="valid methods"):
        DifferenceTable(world.space, NAMES, preconditions="magic")


# ----------------------------------------------------------------------------- plans


@pytest.fixture(scope="module")
def tables():
    out = {}
    for width in (2, 4):
        world = GripperBlock(width)
        out[width] = (world, {"declared": gripper_table(world),
                              "model": DifferenceTable.from_model(world)})
    return out


@pytest.mark.parametrize("elevation", [0, 10, 20])
@pytest.mark.parametrize("source", ["declared", "model"])
@pytest.mark.parametrize("width", [2, 4])
def test_plans_are_optimal_from_every_start_state(tables, width, source, elevation):
    world, by_source = tables[width]
    planner = MeansEnds(by_source[source])
    goal = {"gripping": 1, "block_elevation": elevation}
    longer = [s for s in world.start_states()
              if len(planner.plan(s, goal)) != world.min_steps(s, goal)]
    assert longer == []


def _executes(world, start, plan, goal):
    """Whether the world, from `start`, passes through every state `plan` predicts and ends
    where `goal` holds."""
    state = world.set_state(start)
    for step in plan:
        state = world.step(world.effector(step.operator).index)
        if state != step.predicted:
            return False
    return world.goal_holds(state, goal)


def test_a_plan_reaches_its_goal_in_the_world():
    world = GripperBlock(4)
    start = (8, -1, 5, 7, 0)
    plan = MeansEnds(gripper_table(world)).plan(start, LIFT)
    assert _executes(world, start, plan, LIFT)


def test_the_search_backbone_finds_the_optimal_plan_when_means_ends_analysis_cannot():
    world = GripperBlock(4)
    planner = MeansEnds(gripper_table(world), max_depth=1)  # too shallow for the grip subgoal
    start = (8, -1, 5, 7, 0)
    plan = planner.plan(start, LIFT)
    assert plan.method == "search"
    assert len(plan) == world.min_steps(start, LIFT)
    assert plan.final[1] == 1 and plan.final[4] == 20


def test_explain_mentions_every_steps_difference():
    world = GripperBlock(4)
    plan = MeansEnds(gripper_table(world)).plan((8, -1, 5, 7, 0), LIFT)
    text = plan.explain()
    covered = {}  # step number -> the line that accounts for it
    for line in text.splitlines():
        match = re.search(r"\(steps? (\d+)(?:-(\d+))?", line)
        if match:
            first, last = int(match[1]), int(match[2] or match[1])
            covered.update({i: line for i in range(first, last + 1)})
    assert sorted(covered) == list(range(1, len(plan) + 1))
    for i, step in enumerate(plan, 1):
        target = step.reduces.target
        assert f"{step.reduces.variable} " in covered[i] and step.operator in covered[i]
        assert f"{target.value:g}: " in covered[i]
    assert "for loc+1" in text and "for arm+1" in text  # the subgoals of the grip and lift


def test_to_dict_is_json_and_complete():
    world = GripperBlock(4)
    plan = MeansEnds(gripper_table(world)).plan((8, -1, 5, 7, 0), LIFT)
    data = json.loads(json.dumps(plan.to_dict()))
    assert data["length"] == len(plan) == len(data["steps"])
    assert [s["operator"] for s in data["steps"]] == plan.operators


def test_a_goal_that_holds_needs_no_steps():
    world = GripperBlock(4)
    plan = MeansEnds(gripper_table(world)).plan((4, 1, 20, 0, 20), LIFT)
    assert len(plan) == 0 and "already holds" in plan.explain()


# ----------------------------------------------------------------------------- failures


def test_a_goal_outside_the_bounds_names_the_difference():
    world = GripperBlock(4)
    with pytest.raises(PlanningError, match="block_elevation 0 -> 25") as info:
        MeansEnds(gripper_table(world)).plan((8, -1, 5, 7, 0), {"block_elevation": 25})
    assert info.value.difference.variable == "block_elevation"


def test_an_unknown_goal_variable_lists_the_valid_ones():
    world = GripperBlock(4)
    with pytest.raises(PlanningError, match="valid variables"):
        MeansEnds(gripper_table(world)).plan((8, -1, 5, 7, 0), {"height": 3})


class _JammedGripper(GripperBlock):
    """A variant whose aperture is stuck wider than the block: it can never grip."""

    def _transition(self, state, effector):
        if effector in (2, 3):  # aperture+1, aperture-1
            return state
        return super()._transition(state, effector)


def test_an_unreachable_grip_is_reported_at_once():
    world = _JammedGripper(4, start_aperture=(6, 10))
    table = DifferenceTable.from_model(world)
    t0 = time.perf_counter()
    with pytest.raises(PlanningError, match="block_elevation 0 -> 20 cannot be reduced") as info:
        MeansEnds(table).plan((8, -1, 5, 7, 0), LIFT)
    assert info.value.difference.variable == "block_elevation"
    with pytest.raises(PlanningError, match="gripping -1 -> 1 cannot be reduced"):
        MeansEnds(table).plan((8, -1, 5, 7, 0), {"gripping": 1})
    assert time.perf_counter() - t0 < 1.0


@pytest.mark.parametrize("bound", [300, 20_000])
def test_an_unreachable_combination_ends_in_bounded_time(bound):
    world = GripperBlock(4)
    goal = {"gripping": 1, "distance": 5}  # gripping holds only at the block
    with time_limit(10), pytest.raises(PlanningError, match="gripping -1 -> 1"):
        MeansEnds(gripper_table(world), max_expansions=bound).plan((8, -1, 5, 7, 0), goal)


# ----------------------------------------------------------------------------- the agent


def test_declared_agent_is_optimal_and_never_surprised():
    world = GripperBlock(4)
    agent = PlannerAgent.for_world(world, "declared", np.random.default_rng(0))
    for start in held_out_starts(world, 30):
        steps, success, info = agent.reach(world, start, LIFT, max_steps=200)
        assert success and steps == world.min_steps(start, LIFT)
        assert info["surprises"] == info["exploration_steps"] == 0
    assert agent.plans == 30 and agent.replans == 0


def test_a_wrong_entry_is_noticed_learned_and_replanned_around():
    world = GripperBlock(4)
    effects = gripper_effects(world)
    effects["aperture-1"][0] = Effect("aperture", delta=-2,
                                      conditions=("gripping == -1", "aperture >= 1"))
    agent = PlannerAgent(DifferenceTable(world.space, NAMES, effects), np.random.default_rng(0))
    start = (9, -1, 3, 6, 0)
    steps, success, info = agent.reach(world, start, LIFT, max_steps=200)
    assert success
    assert info["surprises"] >= 1 and info["replans"] >= 1
    assert agent.table.predict((7, -1, 3, 6, 0), "aperture-1") == (6, -1, 3, 6, 0)
    # having learned, the next trial is optimal and unsurprised
    steps, success, info = agent.reach(world, (10, -1, 2, 9, 0), LIFT, max_steps=200)
    assert success and steps == world.min_steps((10, -1, 2, 9, 0), LIFT)
    assert info["surprises"] == 0


@pytest.fixture(scope="module")
def learned():
    world = GripperBlock(4)
    return world, train_learned(world, seed=0)


def test_a_learned_table_reaches_efficiency_one_on_held_out_starts(learned):
    world, agent = learned
    explored = agent.exploration_steps
    assert explored <= 20_000
    for start in held_out_starts(world):
        steps, success, info = agent.reach(world, start, LIFT, max_steps=500)
        assert success and steps == world.min_steps(start, LIFT), start
    assert agent.exploration_steps == explored


def test_a_changed_goal_replans_without_relearning(learned):
    world, agent = learned
    explored, surprises = agent.exploration_steps, agent.surprises
    lift_to_10 = {"gripping": 1, "block_elevation": 10}
    for start in held_out_starts(world, 50, seed=77):
        steps, success, _ = agent.reach(world, start, lift_to_10, max_steps=500)
        assert success and steps == world.min_steps(start, lift_to_10)
    assert (agent.exploration_steps, agent.surprises) == (explored, surprises)


def test_learning_is_deterministic_given_the_seed():
    world = GripperBlock(4)
    a, b = (train_learned(world, seed=3, trials=5) for _ in range(2))
    assert a.exploration_steps == b.exploration_steps
    assert a.table.describe() == b.table.describe()


def test_an_unreachable_goal_makes_the_agent_explore_until_the_step_cap():
    world = _JammedGripper(4, start_aperture=(6, 10))
    agent = PlannerAgent.for_world(world, "model", np.random.default_rng(0))
    with time_limit(20):
        steps, success, info = agent.reach(world, (8, -1, 5, 7, 0), LIFT, max_steps=300)
    assert not success and steps == 300
    assert info["failed_plans"] >= 1 and "gripping" in str(agent.last_error)


# ------------------------------------------------------------------------------ the memos


def _steps_of(plan):
    return [(s.operator, s.predicted, str(s.reduces), str(s.serves)) for s in plan]


def test_remembered_plans_and_estimates_are_the_ones_a_fresh_planner_makes():
    """After a world change (block width 5 -> 3) the declared table is wrong and the planner
    searches; its memos (estimates, successors, plans, per table version) must not change a
    single plan: a planner without memos on the same table makes the same ones, or fails
    alike. A repeated call is answered from the memo (the same object); a table change
    empties it."""
    world, narrow = GripperBlock(), GripperBlock(block_width=3)
    agent = PlannerAgent.for_world(world, "declared", np.random.default_rng(0))
    rng = np.random.default_rng(1)
    for _ in range(3):  # the table has learned part of the change: the planner must search
        agent.reach(narrow, narrow.reset(rng), LIFT, max_steps=1000)
    planner, methods = agent.planner, set()
    for start in held_out_starts(narrow, 8):
        fresh = MeansEnds(agent.table, max_expansions=planner.max_expansions)
        try:
            mine = planner.plan(start, LIFT)
        except PlanningError as error:
            with pytest.raises(PlanningError, match=re.escape(str(error))):
                fresh.plan(start, LIFT)
            continue
        methods.add(mine.method)
        theirs = fresh.plan(start, LIFT)
        assert _steps_of(mine) == _steps_of(theirs) and mine.method == theirs.method
        assert planner.plan(start, LIFT) is mine
        assert planner.estimate(start, LIFT) == fresh.estimate(start, LIFT)
    assert "search" in methods
    version = agent.table.version
    start = narrow.reset(rng)
    before = planner.plan(start, LIFT)
    agent.table.observe((5.0, -1.0, 0.0, 0.0, 0.0), "aperture-1", (5.0, -1.0, 0.0, 0.0, 0.0))
    assert agent.table.version != version
    assert planner.plan(start, LIFT) is not before


# ------------------------------------------------------------------ routes through doubt


def _overgeneral_grip_table(world):
    """The declared gripper table plus a wrong entry as the changed world teaches one: opening
    from `aperture == 3` at the block grips, with no condition on the arm (true only at arm
    height 0). From (10, -1, 5, 10, 0) it is the cheapest route to `gripping` (18 steps
    against the declared 21), and its plan grips at arm height 5 and lifts the block only 15,
    so means-ends analysis fails on it."""
    effects = gripper_effects(world)
    effects["aperture+1"].append(Effect("gripping", set_to=1, conditions=(
        "gripping == -1", "aperture == 3", "distance == 0")))
    return DifferenceTable(world.space, NAMES, effects)


def _counts_of_wrong_grip(table):
    """(observed, predicted) of `_overgeneral_grip_table`'s wrong entry."""
    wrong = next(e for e in table.effects("aperture+1") if e.variable == "gripping"
                 and e.set_to == 1 and "arm_height" not in str(e))
    return wrong.observed, wrong.predicted


def test_a_route_through_an_effect_that_keeps_failing_is_tried_after_reliable_ones():
    """Routes are tried cheapest first, except that one through an effect that has failed
    more often than it worked (reliability below 1/2) comes after every other: the cheap wrong
    grip sends means-ends analysis astray (its plan misses the goal, so A* searches) while it
    is trusted, but once it has failed twice (0/2) the declared routes are tried first and
    means-ends analysis finds the shortest plan, one the world executes as predicted."""
    world = GripperBlock(4)
    start = (10, -1, 5, 10, 0)
    table = _overgeneral_grip_table(world)
    assert MeansEnds(table).plan(start, LIFT).method == "search"
    # worked more often than it failed (2/3): still trusted, still tried first
    trusted = _overgeneral_grip_table(world)
    for pre, post in [((3, -1, 0, 0, 0), (4, 1, 0, 0, 0))] * 2 + [
            ((3, -1, 8, 0, 0), (4, -1, 8, 0, 0))]:
        trusted.observe(pre, "aperture+1", post)
    assert _counts_of_wrong_grip(trusted) == (2, 3)
    assert MeansEnds(trusted).plan(start, LIFT).method == "search"
    # failed twice, never worked: tried last
    for h in (8, 9):  # off the path the plan takes, so no exception hides the entry there
        table.observe((3, -1, h, 0, 0), "aperture+1", (4, -1, h, 0, 0))
    assert _counts_of_wrong_grip(table) == (0, 2)
    plan = MeansEnds(table).plan(start, LIFT)
    assert plan.method == "means-ends" and len(plan) == world.min_steps(start, LIFT)
    assert _executes(world, start, plan, LIFT)


def test_doubt_is_frozen_per_table_version_so_the_memos_stay_exact():
    """Whether an effect is doubted is read from the table as it was compiled at its current
    version, never from the live counts: successes that change no prediction (no version
    change) leave every plan as a fresh planner makes it, and the remembered plan is
    returned; the next version change re-reads the counts."""
    world = GripperBlock(4)
    start = (10, -1, 5, 10, 0)
    table = _overgeneral_grip_table(world)
    for h in (8, 9):  # off the path the plan takes, so no exception hides the entry there
        table.observe((3, -1, h, 0, 0), "aperture+1", (4, -1, h, 0, 0))
    planner = MeansEnds(table)
    doubted = planner.plan(start, LIFT)
    version = table.version
    for _ in range(4):  # the wrong entry works where it is right: 4/6, reliability 5/8
        table.observe((3, -1, 0, 0, 0), "aperture+1", (4, 1, 0, 0, 0))
    assert _counts_of_wrong_grip(table) == (4, 6) and table.version == version
    assert planner.plan(start, LIFT) is doubted
    assert _steps_of(MeansEnds(table).plan(start, LIFT)) == _steps_of(doubted)
    table.observe((5, -1, 0, 0, 0), "aperture-1", (5, -1, 0, 0, 0))  # a surprise elsewhere
    assert table.version != version
    assert planner.plan(start, LIFT).method == "search"


def test_after_a_world_change_means_ends_plans_once_the_table_has_seen_the_new_grip():
    """The comparison's adaptation case (`benchmarks/bench_changed_world.py`): the declared
    planner, trained on width 4, then 20 trials on width 3 (12-20 on these seeds: a face of a
    learned grip needs two failures, `induction._EVIDENCE`). The declared grip is wrong there
    and fails; induction learns the new grip, and also overgeneral grips from single
    successes that fail where they are tried. Routes through those that failed more often than
    they worked come last, so from every held-out start means-ends analysis finds the
    shortest plan instead of handing every plan to A* (which it did for 24 of 30 before), on
    every seed."""
    world, narrow = GripperBlock(), GripperBlock(block_width=3)
    held = held_out_starts(narrow, 30)
    for seed in range(3):
        starts_ss, agent_ss = np.random.SeedSequence(seed).spawn(2)
        starts = np.random.default_rng(starts_ss)
        agent = PlannerAgent.for_world(world, "declared", np.random.default_rng(agent_ss))
        for _ in range(100):
            agent.reach(world, world.reset(starts), LIFT, max_steps=1000)
        for _ in range(20):
            agent.reach(narrow, narrow.reset(starts), LIFT, max_steps=1000)
        assert any(e.source == "learned" and e.observed > 0 for op in NAMES
                   for e in agent.table.effects(op) if e.variable == "gripping")
        for start in held:
            plan = agent.planner.plan(start, LIFT)
            assert plan.method == "means-ends", (seed, start)
            assert len(plan) == narrow.min_steps(start, LIFT), (seed, start)


def test_a_pickled_planner_leaves_its_memos_out_and_plans_alike():
    import pickle

    world = GripperBlock()
    planner = MeansEnds(gripper_table(world))
    starts = held_out_starts(world, 10)
    plans = [planner.plan(s, LIFT) for s in starts]
    assert planner._plans and planner._estimates
    twin = pickle.loads(pickle.dumps(planner))
    assert not twin._plans and not twin._estimates and not twin._successors
    assert [_steps_of(twin.plan(s, LIFT)) for s in starts] == [_steps_of(p) for p in plans]
