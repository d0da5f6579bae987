"""`QSpec`, exploration strategies and the per-activity Q-learner."""

from __future__ import annotations

import json
import math
from functools import partial

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hierarl as hr
from hierarl import (Activity, ActivityLearner, DivergenceError, EpsilonGreedy, LinearLMS,
                     ObliqueLinearTree, Param, QSpec, Softmax, SpecError, Table)
from hierarl.experiments.callbacks import OnTrial

# ---------------------------------------------------------------------------------- QSpec


@pytest.mark.parametrize("field, value", [
    ("state", "raw"),
    ("state", None),
    ("operators", "both"),
    ("approximator", 3),
    ("approximator", "LinearLMS"),
    ("reward", "bogus"),
    ("reward", 5),
    ("terminal_reward", math.nan),
    ("terminal_reward", math.inf),
    ("alpha", 0.0),
    ("alpha", -0.1),
    ("alpha", 1.5),
    ("alpha", math.nan),
    ("gamma", -0.1),
    ("gamma", 1.01),
    ("gamma", math.nan),
    ("exploration", "greedy"),
    ("exploration", 0.02),
    ("patience", 0),
    ("patience", -3),
    ("patience", 2.5),
    ("patience", True),
    ("no_progress", "never"),
    ("no_progress", None),
])
def test_each_invalid_field_raises_spec_error_naming_it(field, value):
    with pytest.raises(SpecError) as e:
        QSpec(**{field: value})
    assert f"QSpec.{field}" in str(e.value)
    assert "valid" in str(e.value)


@pytest.mark.parametrize("field, value", [("alpha", "0.3"), ("gamma", None),
                                          ("terminal_reward", "0")])
def test_non_numeric_fields_raise_spec_error(field, value):
    with pytest.raises(SpecError, match=f"QSpec.{field}"):
        QSpec(**{field: value})


@pytest.mark.parametrize("field, value", [
    ("state", "mapped"), ("operators", "all"), ("operators", "unsatisfied"), ("approximator", Table),
    ("approximator", partial(LinearLMS, n_epochs=2)), ("reward", "step-cost"),
    ("reward", lambda b, a, s: b - a), ("terminal_reward", 5.0), ("alpha", 1.0),
    ("gamma", 0.0), ("gamma", 1.0), ("exploration", Softmax(0.5)), ("patience", 1),
])
def test_valid_fields_are_accepted(field, value):
    assert getattr(QSpec(**{field: value}), field) is value


def test_paper_preset_has_the_papers_values():
    spec = QSpec.utgoff_cohen_1998()
    assert spec.alpha == 0.3
    assert spec.gamma == 0.0
    assert spec.exploration == EpsilonGreedy(0.02)
    assert spec.exploration.epsilon_at(5000) == 0.02  # no decay in the paper
    assert spec.patience == 4
    assert spec.state == "mapped"
    assert spec.operators == "all"
    assert spec.reward == "distance-reduction"
    assert spec.terminal_reward == 0
    assert spec.approximator is ObliqueLinearTree


def test_replace_changes_one_field_and_validates():
    spec = QSpec(approximator=LinearLMS)
    other = spec.replace(alpha=0.5, patience=2)
    assert (other.alpha, other.patience) == (0.5, 2)
    assert (spec.alpha, spec.patience) == (0.3, 4)
    assert other.approximator is LinearLMS
    with pytest.raises(SpecError, match="QSpec.alpha"):
        spec.replace(alpha=2.0)


def test_replace_refuses_unknown_fields():
    with pytest.raises(SpecError) as e:
        QSpec().replace(alpha=0.5, epsilon=0.1)
    msg = str(e.value)
    assert "epsilon" in msg and "alpha" in msg and "patience" in msg


def test_reward_functions():
    assert QSpec().reward_fn(5.0, 3.0, 4) == 2.0
    assert QSpec(reward="step-cost").reward_fn(5.0, 3.0, 4) == -4.0
    fn = lambda b, a, s: 42.0  # noqa: E731
    assert QSpec(reward=fn).reward_fn is fn


def test_describe_is_plain_and_json_serialisable():
    for spec in (QSpec(), QSpec.utgoff_cohen_1998(),
                 QSpec(approximator=partial(Table, initial=1.0), reward=lambda b, a, s: 0.0)):
        d = spec.describe()
        json.dumps(d)
        assert set(d) == {"state", "operators", "approximator", "reward", "terminal_reward",
                          "alpha", "gamma", "exploration", "patience", "no_progress",
                          "q_limit", "q_bound", "q_bound_trials"}
    assert QSpec.utgoff_cohen_1998().describe()["approximator"] == "ObliqueLinearTree"
    assert QSpec.paper_as_run().describe()["approximator"] == "ObliqueLinearTree(max_leaves=1)"


def test_paper_as_run_is_the_paper_spec_with_single_leaf_trees():
    from hierarl.activities import PRESETS
    from hierarl.approximators import Configured

    paper, as_run = QSpec.utgoff_cohen_1998(), PRESETS["paper-as-run"]()
    assert as_run.replace(approximator=ObliqueLinearTree) == paper
    assert as_run.approximator == Configured(ObliqueLinearTree, max_leaves=1)
    assert paper.no_progress == as_run.no_progress == "retry"  # the paper's control
    tree = as_run.approximator(learning_rate=as_run.alpha, n_features=3)
    assert isinstance(tree, ObliqueLinearTree) and tree.max_leaves == 1
    assert tree.learning_rate == 0.3


def test_paper_as_run_trees_stay_single_leaves_in_a_run():
    """A few hundred trials of Obtain under the paper-as-run spec: every Q function of every
    activity is still one leaf (the paper's "always remained a leaf")."""
    from hierarl.domains.gripper import GripperBlock, obtain

    result = hr.run_trials(GripperBlock(), obtain, 150, seed=0, spec=QSpec.paper_as_run())
    learners = [node.learner for node in result.agent.nodes.values()]
    assert sum(len(l.approximators) for l in learners) == 58
    assert all(a.n_leaves_ == 1 for l in learners for a in l.approximators)


# ---------------------------------------------------------------------------- EpsilonGreedy


def _frequencies(strategy, q, n, seed=0, trial=0):
    rng = np.random.default_rng(seed)
    picks = np.array([strategy.select(q, rng, trial) for _ in range(n)])
    return np.bincount(picks, minlength=len(q)) / n


def _tol(p, n, z=5.0):
    return z * math.sqrt(p * (1 - p) / n) + 1e-12


@pytest.mark.parametrize("epsilon", [0.02, 0.1, 0.5])
def test_epsilon_greedy_picks_a_different_action_with_probability_epsilon(epsilon):
    q = [0.1, 0.7, -0.3, 0.2]          # operator 1 is greedy
    n = 40_000
    freq = _frequencies(EpsilonGreedy(epsilon), q, n)
    assert abs((1 - freq[1]) - epsilon) < _tol(epsilon, n)
    # the "different" action is uniform over the other three
    for i in (0, 2, 3):
        assert abs(freq[i] - epsilon / 3) < _tol(epsilon / 3, n)


def test_epsilon_one_never_picks_the_greedy_action():
    freq = _frequencies(EpsilonGreedy(1.0), [0.0, 5.0, 1.0], 3000)
    assert freq[1] == 0
    assert abs(freq[0] - 0.5) < _tol(0.5, 3000)


def test_epsilon_zero_is_greedy_and_breaks_ties_uniformly():
    assert set(_frequencies(EpsilonGreedy(0.0), [0.0, 2.0, 1.0], 500)) == {0.0, 1.0}
    freq = _frequencies(EpsilonGreedy(0.0), [1.0, 0.0, 1.0, 1.0], 30_000)
    assert freq[1] == 0
    for i in (0, 2, 3):
        assert abs(freq[i] - 1 / 3) < _tol(1 / 3, 30_000)


def test_epsilon_greedy_with_one_operator():
    assert set(_frequencies(EpsilonGreedy(1.0), [3.0], 200)) == {1.0}


def test_epsilon_decays_linearly_then_stays():
    e = EpsilonGreedy(0.2, final_epsilon=0.02, decay_trials=100)
    assert e.epsilon_at(0) == pytest.approx(0.2)
    assert e.epsilon_at(50) == pytest.approx(0.11)
    assert e.epsilon_at(100) == pytest.approx(0.02)
    assert e.epsilon_at(10_000) == pytest.approx(0.02)
    values = [e.epsilon_at(t) for t in range(0, 150, 5)]
    assert all(a >= b for a, b in zip(values, values[1:]))


def test_decayed_epsilon_is_what_select_uses():
    e = EpsilonGreedy(0.5, final_epsilon=0.05, decay_trials=10)
    q, n = [0.0, 1.0, 0.5], 40_000
    early = 1 - _frequencies(e, q, n, trial=0)[1]
    late = 1 - _frequencies(e, q, n, trial=50)[1]
    assert abs(early - 0.5) < _tol(0.5, n)
    assert abs(late - 0.05) < _tol(0.05, n)


@pytest.mark.parametrize("kwargs", [{"epsilon": -0.1}, {"epsilon": 1.5},
                                    {"epsilon": math.nan},
                                    {"final_epsilon": 0.01},
                                    {"decay_trials": 10},
                                    {"final_epsilon": 2.0, "decay_trials": 10},
                                    {"final_epsilon": 0.01, "decay_trials": 0}])
def test_epsilon_greedy_validation(kwargs):
    with pytest.raises(SpecError, match="EpsilonGreedy"):
        EpsilonGreedy(**kwargs)


# ---------------------------------------------------------------------------------- Softmax


def test_softmax_prefers_higher_values():
    q = [0.0, 0.1, 0.2, -0.1]
    n = 40_000
    freq = _frequencies(Softmax(0.1), q, n)
    assert freq[2] > freq[1] > freq[0] > freq[3]
    p = np.exp(np.array(q) / 0.1)
    p /= p.sum()
    assert np.all(np.abs(freq - p) < [_tol(pi, n) for pi in p])


def test_softmax_temperature_controls_greed():
    q = [0.0, 1.0]
    hot = _frequencies(Softmax(100.0), q, 20_000)[1]
    cold = _frequencies(Softmax(0.01), q, 2000)[1]
    assert abs(hot - 0.5) < 0.03 and cold == 1.0


def test_softmax_is_stable_for_large_values():
    freq = _frequencies(Softmax(0.001), [1e6, 1e6 + 1.0], 200)
    assert freq[1] == 1.0


@pytest.mark.parametrize("t", [0.0, -1.0, math.inf, math.nan])
def test_softmax_validation(t):
    with pytest.raises(SpecError, match="temperature"):
        Softmax(t)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-100, 100), min_size=1, max_size=8), st.integers(0, 2**32 - 1))
def test_every_strategy_returns_a_valid_index(q, seed):
    rng = np.random.default_rng(seed)
    for s in (EpsilonGreedy(0.3), EpsilonGreedy(0.0), Softmax(1.0)):
        i = s.select(q, rng, 0)
        assert isinstance(i, int) and 0 <= i < len(q)


# --------------------------------------------------------------------------- ActivityLearner


def _learner(**spec):
    return ActivityLearner("Act", ["a", "b", "c"], 2, QSpec(approximator=Table, **spec))


X, Y = np.array([1.0, 2.0]), np.array([3.0, 4.0])


def test_update_moves_only_the_applied_operator_alpha_of_the_way():
    lr = _learner(alpha=0.5)
    assert lr.values(X) == [0.0, 0.0, 0.0]
    lr.update(X, 1, 0.0, 2.0, None, steps=1, done=False, trial=0)
    assert lr.values(X) == [0.0, 1.0, 0.0]
    lr.update(X, 1, 1.0, 2.0, None, steps=1, done=False, trial=0)
    assert lr.values(X) == [0.0, 1.5, 0.0]
    assert lr.values(Y) == [0.0, 0.0, 0.0]


def test_terminal_reward_is_added_when_done():
    lr = _learner(alpha=1.0, terminal_reward=10.0)
    lr.update(X, 0, 0.0, 2.0, None, steps=3, done=True, trial=0)
    lr.update(X, 2, 0.0, 2.0, None, steps=3, done=False, trial=0)
    assert lr.values(X) == [12.0, 0.0, 2.0]


@pytest.mark.parametrize("steps, power", [(0, 1), (1, 1), (3, 3)])
def test_discounted_target_uses_gamma_to_the_steps_and_the_best_next_value(steps, power):
    lr = _learner(alpha=1.0, gamma=0.5)
    lr.update(Y, 2, 0.0, 8.0, None, steps=1, done=True, trial=0)     # Q(Y, c) = 8, the max
    lr.update(Y, 0, 0.0, 3.0, None, steps=1, done=True, trial=0)     # Q(Y, a) = 3
    lr.update(X, 1, 0.0, 1.0, Y, steps=steps, done=False, trial=0)
    assert lr.values(X)[1] == pytest.approx(1.0 + 0.5 ** power * 8.0)
    # done: no bootstrap, whatever x_next is
    lr.update(X, 0, 0.0, 1.0, Y, steps=steps, done=True, trial=0)
    assert lr.values(X)[0] == pytest.approx(1.0)


def test_gamma_zero_ignores_the_next_state():
    lr = _learner(alpha=1.0)
    lr.update(Y, 0, 0.0, 100.0, None, steps=1, done=True, trial=0)
    lr.update(X, 0, 0.0, 1.0, Y, steps=1, done=False, trial=0)
    assert lr.values(X)[0] == 1.0


def test_per_operator_mode_has_one_fresh_approximator_each():
    lr = ActivityLearner("Act", ["a", "b", "c"], 4, QSpec(approximator=LinearLMS, alpha=0.7))
    assert len(lr.approximators) == 3
    assert len({id(a) for a in lr.approximators}) == 3
    assert all(a.learning_rate == 0.7 and a.coef_.shape == (4,) for a in lr.approximators)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_update_with_non_finite_target_raises_divergence(bad):
    lr = _learner()
    with pytest.raises(DivergenceError) as e:
        lr.update(X, 2, 0.0, bad, None, steps=1, done=False, trial=7)
    err = e.value
    assert (err.activity, err.operator, err.trial) == ("Act", "c", 7)
    msg = str(err)
    assert "'Act'" in msg and "'c'" in msg and "trial 7" in msg
    assert lr.values(X) == [0.0, 0.0, 0.0]   # nothing was learned from it
    assert isinstance(err, ArithmeticError) and isinstance(err, hr.HierarlError)


def test_update_with_non_finite_old_value_raises_divergence():
    lr = _learner()
    with pytest.raises(DivergenceError) as e:
        lr.update(X, 0, math.inf, 1.0, None, steps=1, done=False, trial=3)
    assert e.value.value == math.inf and e.value.operator == "a"


def test_divergence_in_a_real_run_names_activity_operator_and_trial(world, fast_spec):
    """A reward that turns NaN on its third call, driven through run_trials: the error names
    the activity whose Q diverged, the (bound) operator applied, and the trial it happened in."""
    calls = []

    def nan_on_third(before, after, steps):
        calls.append(1)
        return math.nan if len(calls) == 3 else before - after

    v = world.space
    arm = Activity("Arm", goal={v.arm_height: Param("height")}, operators=[world.effector("arm-1")])
    root = Activity("Lower", goal={v.arm_height: 0}, operators=[arm.bind(height=0)],
                    spec=fast_spec.replace(reward=nan_on_third))
    seen = []
    with pytest.raises(DivergenceError) as e:
        hr.run_trials(world, root, trials=50, seed=0, spec=fast_spec,
                      callback=OnTrial(seen.append))
    err = e.value
    assert err.activity == "Lower" and err.operator == "Arm(height=0)"
    assert err.trial == len(seen) >= 2      # the trial that was running when it diverged
    assert math.isnan(err.value)
    msg = str(err)
    assert "'Lower'" in msg and "'Arm(height=0)'" in msg and f"trial {err.trial}" in msg


class _Recording:
    """An approximator that keeps every target it is asked to store, then stores it."""

    def __init__(self, inner):
        self.inner, self.learning_rate, self.targets = inner, inner.learning_rate, []

    def learn_one(self, x, y):
        self.targets.append(y)
        self.inner.learn_one(x, y)

    def predict_one(self, x):
        return self.inner.predict_one(x)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("approximator", [Table, LinearLMS])
def test_a_diverging_q_function_is_reported_before_it_overflows(approximator, seed):
    """The paper: "non-zero values [of gamma] produced divergence in the Q function values".
    The run must stop with a DivergenceError naming where, not fail trial after trial, and
    nothing beyond `q_limit` (let alone inf or NaN) may reach the approximator.

    This Q function diverges by construction, not by the chaos of one seed: the activity's goal
    (lift the block) can never hold, since lowering the arm is its only operator; every
    application earns r = 4096; gamma = 1 and alpha = 1. Once the arm is down (at most 20
    steps from any start, plus one changed state when it closes on the block) the state stops
    changing, so each update sets Q(x0) to r + Q(x0): one r more per step, whatever the seed or
    the approximator. For the table every value is an exact multiple of r (integers far below
    2**53), so the first target beyond q_limit = 1e6 is exactly 245 r and the last stored one
    244 r, on every platform and BLAS; the linear unit gets there within rounding. 245 + 21
    steps is well inside the first trial's 1000-step cap.
    """
    world = hr.GripperBlock()
    r, limit = 4096.0, QSpec().q_limit
    made: list[_Recording] = []

    def factory(**kwargs):
        made.append(_Recording(approximator(**kwargs)))
        return made[-1]

    spec = QSpec(approximator=factory, reward=lambda before, after, steps: r, gamma=1.0,
                 alpha=1.0)
    lift = Activity("Lift", goal={world.space.block_elevation: hr.Maximize},
                    operators=[world.effector("arm-1")], spec=spec)
    seen = []
    with pytest.raises(DivergenceError) as e:
        hr.run_trials(world, lift, trials=3, seed=seed, spec=spec,
                      callback=OnTrial(seen.append))
    err = e.value
    assert (err.activity, err.operator, err.trial) == ("Lift", "arm-1", 0) and seen == []
    msg = str(err)
    assert "'Lift'" in msg and "'arm-1'" in msg and "trial 0" in msg and "gamma" in msg
    # reported at the limit, one step past it, long before the values could overflow
    assert limit < err.value <= (limit + r) * (1 + 1e-12)
    stored = [y for a in made for y in a.targets]
    assert all(math.isfinite(y) and abs(y) <= limit for y in stored)
    if approximator is Table:
        assert err.value == 245 * r and max(stored) == 244 * r
    else:
        assert max(stored) > limit - r * (1 + 1e-12)   # it grew all the way to the limit


def test_q_values_past_q_bound_in_consecutive_trials_are_divergence():
    """Past q_bound (below q_limit) in 3 consecutive trials: divergence in the third, with
    the learned values kept; a trial within the bound, or a gap, starts the count afresh;
    without q_bound the same values are learned."""
    spec = QSpec(approximator=LinearLMS, q_bound=100.0, q_bound_trials=3)
    lr = ActivityLearner("Act", ["a", "b"], 2, spec)
    for trial in (0, 1, 3, 4):  # the gap after trial 1 restarts the count
        lr.update(X, 0, 0.0, 500.0, None, steps=1, done=False, trial=trial)
        lr.update(X, 0, 0.0, 500.0, None, steps=1, done=False, trial=trial)  # one per trial
    lr.update(X, 1, 0.0, 1.0, None, steps=1, done=False, trial=5)  # within: no count
    lr.update(X, 0, 0.0, 500.0, None, steps=1, done=False, trial=7)
    lr.update(X, 0, 0.0, 500.0, None, steps=1, done=False, trial=8)
    with pytest.raises(DivergenceError) as e:
        lr.update(X, 1, 0.0, -500.0, None, steps=1, done=False, trial=9)
    assert (e.value.trial, e.value.operator, e.value.value) == (9, "b", -500.0)
    free = ActivityLearner("Act", ["a", "b"], 2, QSpec(approximator=LinearLMS))
    for trial in range(10):
        free.update(X, 0, 0.0, 500.0, None, steps=1, done=False, trial=trial)


@pytest.mark.parametrize("field, value", [("q_bound", 0), ("q_bound", math.nan),
                                          ("q_bound_trials", 0), ("q_bound_trials", 1.5)])
def test_q_bound_and_its_trials_are_validated(field, value):
    with pytest.raises(SpecError, match=f"QSpec.{field}"):
        QSpec(**{field: value})


def test_q_limit_must_be_positive():
    with pytest.raises(SpecError, match="QSpec.q_limit"):
        QSpec(q_limit=0)


def test_a_paper_as_run_checkpoint_loads_and_resumes_identically(tmp_path):
    """The single-leaf factory is a hierarl class, so a run directory's restricted unpickler
    takes it (it refuses `functools.partial`), and the resumed run is the uninterrupted one."""
    from hierarl.domains.gripper import GripperBlock, obtain
    from hierarl.experiments.trials import TrialRun

    factory = hr.HierarchicalQ(obtain(GripperBlock()), QSpec.paper_as_run())
    whole = TrialRun(GripperBlock(), factory, 6, seed=2)
    part = TrialRun(GripperBlock(), factory, 6, seed=2)
    for _ in range(3):
        part.step()
    part.save(tmp_path / "run.pkl")
    resumed = TrialRun.load(tmp_path / "run.pkl")
    strip = lambda recs: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in recs]  # noqa: E731
    mine = [whole.step() for _ in range(6)]
    theirs = part.records[:3] + [resumed.step() for _ in range(3)]
    assert strip(theirs) == strip(mine)


def test_fast_is_the_default_with_exploration_that_ends_by_trial_500():
    from hierarl.activities import PRESETS

    fast = PRESETS["fast"]()
    assert fast.replace(exploration=QSpec().exploration) == QSpec()
    eps = fast.exploration
    assert eps.epsilon_at(0) == pytest.approx(0.02)
    assert eps.epsilon_at(250) == pytest.approx(0.01)
    assert eps.epsilon_at(500) == 0.0 and eps.epsilon_at(1999) == 0.0
    rng = np.random.default_rng(0)
    assert all(eps.select([0.0, 1.0, 0.5], rng, 600) == 1 for _ in range(200))  # greedy
