"""The executors: persistence and patience, the step and decision caps, learning, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import Scripted, state_of, time_limit

import hierarl as hr
from hierarl import (Activity, Delta, GripperBlock, Hierarchy, PersistentExecutor, QSpec,
                     StepwiseExecutor)
from hierarl.examples import obtain

EXECUTORS = [PersistentExecutor, StepwiseExecutor]


def _executor(cls, root, world, spec, seed=0, **kw):
    return cls(Hierarchy(root, world), spec, np.random.default_rng(seed), **kw)


def _start(world, distance=10, aperture=6, arm=5):
    return state_of(world, aperture=aperture, gripping=-1, arm_height=arm, distance=distance)


# ----------------------------------------------------------------------------------- patience


@pytest.mark.parametrize("patience", [1, 2, 3, 4, 6])
def test_a_child_that_never_improves_returns_after_patience_applications(world, fast_spec,
                                                                         patience):
    """Away can only step away from its goal; each invocation must last exactly `patience`
    steps, so a 12-step trial invokes it ceil(12 / patience) times."""
    v = world.space
    away = Activity("Away", goal={v.distance: 0}, operators=[world.effector("loc-1")],
                    spec=fast_spec.replace(patience=patience))
    root = Activity("Root", goal={v.distance: 0}, operators=[away])
    ex = _executor(PersistentExecutor, root, world, fast_spec, max_steps=12)
    out = ex.run_trial(_start(world, distance=5), trial=0)
    assert out.steps == 12 and not out.success
    assert out.invocations["Away"] == math.ceil(12 / patience)
    assert out.invocations["Root"] == 1
    assert out.decisions == 12 + math.ceil(12 / patience)


def test_patience_counts_failures_to_reach_a_new_minimum_not_to_improve_on_the_last(
        world, fast_spec):
    """Away, then back, then away, ...: every second step improves on the step before, but none
    reaches a new minimum, so the child must still return after `patience` (4) steps (under
    the paper's no_progress="retry", which lets the script revisit a state with an operator)."""
    v = world.space
    wobble = Activity("Wobble", goal={v.distance: 0},
                      operators=[world.effector("loc-1"), world.effector("loc+1")],
                      spec=fast_spec.replace(patience=4, operators="all",
                                             no_progress="retry", exploration=Scripted([0, 1])))
    root = Activity("Root", goal={v.distance: 0}, operators=[wobble])
    ex = _executor(PersistentExecutor, root, world, fast_spec, max_steps=40)
    out = ex.run_trial(_start(world, distance=10), trial=0)
    assert out.steps == 40
    assert out.invocations["Wobble"] == 10


def test_a_new_minimum_resets_the_failure_count(world, fast_spec):
    """With patience 3 and the script away, toward, toward (a new minimum), away, toward, away,
    an invocation lasts six steps: the third step resets the count."""
    v = world.space
    wobble = Activity("Wobble", goal={v.distance: 0},
                      operators=[world.effector("loc-1"), world.effector("loc+1")],
                      spec=fast_spec.replace(patience=3, operators="all", no_progress="retry",
                                             exploration=Scripted([0, 1, 1, 0, 1, 0])))
    root = Activity("Root", goal={v.distance: 0}, operators=[wobble])
    ex = _executor(PersistentExecutor, root, world, fast_spec, max_steps=18)
    out = ex.run_trial(_start(world, distance=10), trial=0)
    assert out.steps == 18
    assert out.invocations["Wobble"] == 3
    assert world.state[world.space.index("distance")] == 10


def test_an_improving_child_keeps_control_until_its_goal(world, fast_spec):
    v = world.space
    reach = Activity("Reach", goal={v.distance: 0}, operators=[world.effector("loc+1")],
                     spec=fast_spec.replace(patience=1))
    root = Activity("Root", goal={v.distance: 0}, operators=[reach])
    ex = _executor(PersistentExecutor, root, world, fast_spec, max_steps=100)
    out = ex.run_trial(_start(world, distance=10), trial=0)
    assert out.success and out.steps == 10
    assert out.invocations == {"Root": 1, "Reach": 1}


def test_a_child_returns_when_its_goal_holds_and_the_parent_goes_on(world, fast_spec):
    """Lower (arm to 0) is done after 5 steps and hands control back; the root then picks Reach."""
    v = world.space
    lower = Activity("Lower", goal={v.arm_height: 0}, operators=[world.effector("arm-1")])
    reach = Activity("Reach", goal={v.distance: 0}, operators=[world.effector("loc+1")])
    root = Activity("Root", goal={v.distance: 0, v.arm_height: 0}, operators=[lower, reach],
                    spec=fast_spec.replace(operators="all", exploration=Scripted([0, 1])))
    ex = _executor(PersistentExecutor, root, world, fast_spec, max_steps=100)
    out = ex.run_trial(_start(world, distance=7, arm=5), trial=0)
    assert out.success and out.steps == 12
    assert out.invocations == {"Root": 1, "Lower": 1, "Reach": 1}


def test_the_root_never_gives_up(world, fast_spec):
    v = world.space
    root = Activity("Root", goal={v.distance: 0}, operators=[world.effector("loc-1")],
                    spec=fast_spec.replace(patience=1))
    ex = _executor(PersistentExecutor, root, world, fast_spec, max_steps=50)
    out = ex.run_trial(_start(world, distance=3), trial=0)
    assert out.steps == 50 and out.decisions == 50 and not out.success


# ------------------------------------------------------------------------------ no progress


class _Cycle(hr.Exploration):
    """Picks `choices[k] % len(q)` at the k-th decision: a fixed policy that, left to itself,
    repeats a no-progress cycle, and still picks something when exclusions shrink the
    candidates."""

    def __init__(self, choices):
        self.choices, self.calls = list(choices), 0

    def select(self, q, rng, trial):
        i = self.choices[self.calls % len(self.choices)] % len(q)
        self.calls += 1
        return i


@pytest.mark.parametrize("rule", ["retry", "exclude"])
def test_a_root_stops_re_invoking_a_child_whose_goal_already_holds(world, fast_spec, rule):
    """The root's policy always prefers Lower, whose goal holds at the start (no step, no
    progress). Retrying it is the paper's decision-cap livelock; excluding it at that state
    hands the next decision to Reach, which finishes the trial."""
    v = world.space
    lower = Activity("Lower", goal={v.arm_height: 0}, operators=[world.effector("arm-1")])
    reach = Activity("Reach", goal={v.distance: 0}, operators=[world.effector("loc+1")])
    root = Activity("Root", goal={v.distance: 0}, operators=[lower, reach],
                    spec=fast_spec.replace(operators="all", no_progress=rule,
                                           exploration=_Cycle([0])))
    ex = _executor(PersistentExecutor, root, world, fast_spec, max_steps=30)
    with time_limit(20):
        out = ex.run_trial(_start(world, distance=6, arm=0), trial=0)
    if rule == "retry":
        assert not out.success and out.steps == 0 and out.decisions == 300
    else:
        assert out.success and out.steps == 6
        assert out.invocations["Lower"] == 1 and out.invocations["Reach"] == 1


@pytest.mark.parametrize("rule", ["retry", "exclude"])
def test_a_root_breaks_a_cycle_back_to_a_state_it_made_no_progress_from(world, fast_spec, rule):
    """Up, Down, Up, Down, ...: each application changes the state and none brings the root
    closer to its goal, which is the default's Lift/Lower oscillation. Under "exclude" Up is
    not applied again where the cycle started; Down there holds, then only Reach is left."""
    v = world.space
    up = Activity("Up", goal={v.arm_height: 20}, operators=[world.effector("arm+1")])
    down = Activity("Down", goal={v.arm_height: 0}, operators=[world.effector("arm-1")])
    reach = Activity("Reach", goal={v.distance: 0}, operators=[world.effector("loc+1")])
    root = Activity("Root", goal={v.distance: 0}, operators=[up, down, reach],
                    spec=fast_spec.replace(operators="all", no_progress=rule,
                                           exploration=_Cycle([0, 1])))
    ex = _executor(PersistentExecutor, root, world, fast_spec, max_steps=200)
    with time_limit(20):
        out = ex.run_trial(_start(world, distance=5, arm=0), trial=0)
    if rule == "retry":
        assert not out.success and out.steps == 200
        assert out.invocations["Up"] == 5 and out.invocations["Down"] == 5
    else:
        assert out.success and out.steps == 20 + 20 + 5
        assert dict(out.invocations) == {"Root": 1, "Up": 1, "Down": 2, "Reach": 1}


def test_exclusions_are_lifted_when_every_candidate_was_tried(world, fast_spec):
    """One operator, no progress possible: "exclude" must not strand the root without a
    choice; it keeps deciding until the decision cap, as "retry" does."""
    v = world.space
    down = Activity("Down", goal={v.arm_height: Delta(-1)}, operators=[world.effector("arm-1")])
    root = Activity("Root", goal={v.distance: 0}, operators=[down])
    spec = fast_spec.replace(operators="all", no_progress="exclude")
    ex = _executor(PersistentExecutor, root, world, spec, max_steps=25)
    out = ex.run_trial(_start(world, arm=0), trial=0)
    assert out.steps == 0 and out.decisions == 250 and out.invocations["Down"] == 250


def test_exclusion_changes_nothing_while_an_activity_progresses(world, fast_spec):
    """A child that reaches a new minimum at every step is never steered by the rule: the
    same seed gives the same trial under both rules."""
    v = world.space
    reach = Activity("Reach", goal={v.distance: 0}, operators=[world.effector("loc+1")])
    lower = Activity("Lower", goal={v.arm_height: 0}, operators=[world.effector("arm-1")])
    outs = []
    for rule in ("retry", "exclude"):
        spec = fast_spec.replace(no_progress=rule)
        root = Activity("Root", goal={v.distance: 0, v.arm_height: 0}, operators=[reach, lower])
        ex = _executor(PersistentExecutor, root, world, spec, seed=3, max_steps=100)
        outs.append(ex.run_trial(_start(world, distance=8, arm=4), trial=0))
    assert outs[0] == outs[1] and outs[0].success and outs[0].steps == 12


# ---------------------------------------------------------------------------------- the caps


@pytest.mark.parametrize("cls", EXECUTORS)
def test_a_trial_that_cannot_succeed_stops_at_the_step_cap(world, fast_spec, cls):
    v = world.space
    root = Activity("Root", goal={v.distance: 0},
                    operators=[world.effector("loc-1"), world.effector("arm+1")])
    ex = _executor(cls, root, world, fast_spec, max_steps=37)
    with time_limit(20):
        out = ex.run_trial(_start(world), trial=0)
    assert out.steps == 37 and not out.success


@pytest.mark.parametrize("executor", ["persistent", "stepwise"])
def test_capped_trials_are_failures_charged_the_whole_cap(world, fast_spec, executor):
    v = world.space
    root = Activity("Root", goal={v.distance: 0}, operators=[world.effector("loc-1")])
    with time_limit(20):
        result = hr.run_trials(world, root, trials=5, seed=0, spec=fast_spec,
                               executor=executor, max_steps=40)
    for r in result.records:
        assert r["steps"] == 40 and r["success"] is False
        assert r["min_steps"] == r["start"]["distance"]
        assert r["efficiency"] == pytest.approx(40 / r["min_steps"])


@pytest.mark.parametrize("max_decisions", [None, 300])
@pytest.mark.parametrize("cls", EXECUTORS)
def test_zero_step_applications_cannot_livelock(world, fast_spec, cls, max_decisions):
    """Lower-by-one at the floor: its goal is clipped to the floor, so it holds at once and every
    application takes no step. The decision cap must end the trial."""
    v = world.space
    down = Activity("Down", goal={v.arm_height: Delta(-1)}, operators=[world.effector("arm-1")])
    root = Activity("Root", goal={v.distance: 0}, operators=[down])
    spec = fast_spec.replace(operators="all")
    ex = _executor(cls, root, world, spec, max_steps=25, max_decisions=max_decisions)
    with time_limit(20):
        out = ex.run_trial(_start(world, arm=0), trial=0)
    assert out.steps == 0 and not out.success
    assert out.decisions == (max_decisions or 10 * 25)


@pytest.mark.parametrize("cls", EXECUTORS)
def test_a_root_without_candidates_ends_the_trial_at_once(world, fast_spec, cls):
    """With operators="unsatisfied" the same hierarchy has no candidate at all: the trial ends
    as a failure without a decision instead of spinning to the cap."""
    v = world.space
    down = Activity("Down", goal={v.arm_height: Delta(-1)}, operators=[world.effector("arm-1")])
    root = Activity("Root", goal={v.distance: 0}, operators=[down])
    ex = _executor(cls, root, world, fast_spec.replace(operators="unsatisfied"), max_steps=25)
    with time_limit(20):
        out = ex.run_trial(_start(world, arm=0), trial=0)
    assert (out.steps, out.success) == (0, False)
    assert out.decisions <= 1


@pytest.mark.parametrize("cls", EXECUTORS)
def test_a_start_at_the_goal_takes_no_decision(world, fast_spec, cls):
    root = Activity("Root", goal={world.space.distance: 0}, operators=world.effectors)
    out = _executor(cls, root, world, fast_spec).run_trial(_start(world, distance=0), 0)
    assert (out.steps, out.decisions, out.success) == (0, 0, True)


# ---------------------------------------------------------------------- outcomes and learning


@pytest.mark.parametrize("cls, trials", [(PersistentExecutor, 60), (StepwiseExecutor, 15)])
def test_success_means_the_root_goal_holds_and_never_beats_the_oracle(world, fast_spec, cls,
                                                                      trials):
    root = obtain(world)
    ex = _executor(cls, root, world, fast_spec, seed=3, max_steps=400)
    rng = np.random.default_rng(3)
    successes = 0
    for t in range(trials):
        start = world.reset(rng)
        goal = ex.root_goal(start)
        out = ex.run_trial(start, t)
        assert out.steps <= 400 and out.decisions <= ex.max_decisions
        assert out.success == world.goal_holds(world.state, goal)
        if out.success:
            successes += 1
            assert out.steps >= world.min_steps(start, goal)
    assert successes > 0


def test_root_goal_resolves_maximize_and_numbers():
    world = GripperBlock()
    ex = _executor(PersistentExecutor, obtain(world), world, QSpec(approximator=hr.LinearLMS))
    assert ex.root_goal(_start(world)) == {"gripping": 1, "block_elevation": 20}
    ex7 = _executor(PersistentExecutor, obtain(world, elevation=7), world,
                    QSpec(approximator=hr.LinearLMS))
    assert ex7.root_goal(_start(world)) == {"gripping": 1, "block_elevation": 7}


def test_persistent_executor_learns_the_example_hierarchy(world, fast_spec):
    result = hr.run_trials(world, obtain(world), trials=400, seed=0, spec=fast_spec)
    eff = result.efficiencies
    first, last = np.mean(eff[:100]), np.mean(eff[-100:])
    assert last < 0.8 * first
    assert all(e >= 1.0 for e in eff)
    assert sum(r["success"] for r in result.records[-100:]) >= 95


def test_stepwise_executor_runs_the_example_hierarchy(world, fast_spec):
    result = hr.run_trials(world, obtain(world), trials=12, seed=0, spec=fast_spec,
                           executor="stepwise", max_steps=300)
    assert len(result.records) == 12
    assert all(r["steps"] <= 300 for r in result.records)
    assert any(r["success"] for r in result.records)
    # stepwise re-selects from the root at every step: the root is "invoked" per decision path
    r = result.records[0]
    assert r["invocations"]["Obtain"] >= r["steps"] > 0


# ------------------------------------------------------------------------------ determinism


def _strip(records):
    return [{k: v for k, v in r.items() if k != "wall_seconds"} for r in records]


@pytest.mark.parametrize("executor, trials", [("persistent", 60), ("stepwise", 6)])
def test_same_seed_gives_identical_records(world, fast_spec, executor, trials):
    kw = dict(trials=trials, seed=11, spec=fast_spec, executor=executor, max_steps=300)
    a = hr.run_trials(world, obtain(world), **kw)
    b = hr.run_trials(GripperBlock(), obtain(GripperBlock()), **kw)
    assert _strip(a.records) == _strip(b.records)
    assert all("wall_seconds" in r for r in a.records)


def test_different_seeds_give_different_start_states(world, fast_spec):
    kw = dict(trials=30, spec=fast_spec, max_steps=300)
    a = hr.run_trials(world, obtain(world), seed=1, **kw)
    b = hr.run_trials(world, obtain(world), seed=2, **kw)
    assert [r["start"] for r in a.records] != [r["start"] for r in b.records]


def test_start_states_do_not_depend_on_what_the_learner_does(world, fast_spec):
    a = hr.run_trials(world, obtain(world), trials=20, seed=5, spec=fast_spec, max_steps=300)
    b = hr.run_trials(world, obtain(world), trials=20, seed=5, max_steps=50,
                      spec=fast_spec.replace(alpha=0.9, exploration=hr.EpsilonGreedy(0.5)))
    assert [r["start"] for r in a.records] == [r["start"] for r in b.records]
    assert [r["steps"] for r in a.records] != [r["steps"] for r in b.records]


def test_unsatisfied_operators_never_apply_a_sub_activity_whose_goal_holds():
    """With QSpec(operators="unsatisfied") a child whose goal already holds is not a candidate,
    so no application takes zero steps; with "all" such applications happen early on."""
    world = hr.GripperBlock()
    counts = {}
    for mode in ("all", "unsatisfied"):
        spec = hr.QSpec(approximator=hr.LinearLMS, operators=mode)
        result = hr.run_trials(world, obtain(world), trials=60, seed=2, spec=spec)
        counts[mode] = sum(r["decisions"] for r in result.records), result.primitive_steps
    (dec_all, steps_all), (dec_uns, steps_uns) = counts["all"], counts["unsatisfied"]
    assert dec_uns / steps_uns < dec_all / steps_all


# --------------------------------------------------------- goals on continuous variables


class _Slider(hr.World):
    """A continuous position in [0, 10] moved by +-0.37 per step: a goal value is never hit
    exactly, so an activity toward it ends only through the variable's declared tolerance."""

    name = "slider"
    STEP = 0.37

    def __init__(self, tolerance: float) -> None:
        self.space = hr.StateSpace([hr.StateVar("x", 0.0, 10.0, discrete=False,
                                                tolerance=tolerance)])
        self.effectors = (hr.Effector("right", 0), hr.Effector("left", 1))
        super().__init__()

    @property
    def default_goal(self) -> dict[str, float]:
        return {"x": 5.0}

    def _transition(self, state: tuple, effector: int) -> tuple:
        return (min(max(state[0] + (self.STEP if effector == 0 else -self.STEP), 0.0), 10.0),)

    def _sample_start(self, rng: np.random.Generator) -> tuple:
        return (float(rng.uniform(0.0, 10.0)),)

    def min_steps(self, state, goal) -> int:
        gap = abs(state[0] - goal["x"]) - self.space.variables[0].tolerance
        return max(math.ceil(gap / self.STEP - 1e-9), 0)


@pytest.mark.parametrize("tolerance, learns", [(0.2, True), (0.0, False)])
def test_an_activity_on_a_continuous_variable_ends_within_its_declared_tolerance(tolerance,
                                                                                  learns):
    from hierarl.experiments.trials import run_trials

    world = _Slider(tolerance)
    root = Activity("Centre", goal={"x": 5.0}, operators=world.effectors)
    records = run_trials(world, root, 60, seed=0, max_steps=100).records
    late = records[-20:]
    if learns:  # half a step of tolerance: every goal is reachable, and learned
        assert all(r["success"] for r in late)
        assert np.mean([r["efficiency"] for r in late]) < 1.5
    else:  # the goal value is never hit exactly: no trial can end but at the cap
        assert not any(r["success"] for r in records if r["min_steps"] > 0)
