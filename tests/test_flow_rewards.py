"""The thesis's reward shapes and shaping terms not in `CostReward`, each against its
definition in the thesis (chapter 2.6 and 3, Table 3.1): the hyperbolic shape, displacement
conservation (read from the world's own field), the thesis-form belief critic (invariant to
the scalar it fits: hypothesis), RND curiosity; and their names in the flow specs."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hierarl.domains.advection import (Arrival, DisplacementConservation, HistoryBelief,
                                       ProbeHistory, arrival, history_belief)
from hierarl.domains.advection.reward_spec import FLOW_SHAPES_ONE_SIGN, FlowRewardSpec
from hierarl.domains.advection.world import Advection
from hierarl.errors import SpecError
from hierarl.experiments.procedures.flow_control import ShapeSpec
from hierarl.shaping import (BeliefCritic, ContinuityPenalty, CostReward, HyperbolicReward,
                             RandomNetworkDistillation)


def _episode(world, controls, seed=0):
    """(state, next_state, u at the actuator after the step, control) of each step."""
    state = world.reset(np.random.default_rng(seed))
    steps = []
    for control in controls(world):
        after = world.apply(control)
        steps.append((state, after, float(world.u[world._actuator_cell]), after[-2]))
        state = after
    return steps


def _oracle(scale):
    def controls(world):
        for _ in range(80):
            yield scale * world.cancelling_control()
    return controls


def test_hyperbolic_is_clip_of_one_over_the_cost():
    """Table 3.1: "Hyperbolic: clip(1/l, 1, 10^5)"."""
    reward = HyperbolicReward()
    for l, expected in [(0.5, 2.0), (0.25, 4.0), (1.0, 1.0), (3.0, 1.0), (1e-6, 1e5),
                        (0.0, 1e5)]:
        assert reward(9.0, l, 1) == pytest.approx(expected)
    costs = np.array([0.0, 1e-7, 0.3, 0.9, 1.2, 40.0])
    np.testing.assert_allclose(HyperbolicReward(2.0).batch(costs),
                               [HyperbolicReward(2.0)(0.0, l, 1) for l in costs])
    with pytest.raises(SpecError, match="HyperbolicReward.scale"):
        HyperbolicReward(0.0)


def test_cost_reward_batch_is_its_call_on_arrays():
    costs = np.linspace(0.0, 4.0, 17)
    for shape in ("linear", "exponential", "gaussian"):
        for sign in ("negative", "positive"):
            reward = CostReward(shape, sign, scale=1.3)
            np.testing.assert_allclose(reward.batch(costs), [reward(0.0, l, 1) for l in costs],
                                       rtol=1e-14)


@pytest.mark.parametrize("cells", [100, 137, 500])
def test_the_probe_history_gives_the_wave_arriving_at_the_actuator(cells):
    world = Advection(cells)
    where = arrival(world)
    history = ProbeHistory(where)
    rng = np.random.default_rng(3)
    steps = _episode(world, lambda w: rng.uniform(-1, 1, 60))
    for m, (state, after, u_actuator, control) in enumerate(steps):
        wave = history.arriving(state, after)
        if m < where.lag:
            assert wave is None
        else:  # the actuator's cell holds the arriving wave plus the control's jump C / a
            assert wave + control / world.speed == pytest.approx(u_actuator, abs=1e-12)


@pytest.mark.parametrize("cells", [100, 500])
def test_displacement_conservation_is_one_minus_the_ratio_across_the_actuator(cells):
    """Table 3.1: "Displacement conservation: 1 - |u[x=18.2m] / u[x=18.2m]|", u after the
    actuator's source over u before it, both read here from the world's own field."""
    world = Advection(cells)
    reward = DisplacementConservation.of(world)
    lag = arrival(world).lag
    rng = np.random.default_rng(1)
    for m, (state, after, u_after, control) in enumerate(
            _episode(world, lambda w: rng.uniform(-1, 1, 80))):
        r = reward(state[-1], after[-1], 1, state, after)
        if m < lag:
            assert r == 0.0
            continue
        u_before = u_after - control / world.speed
        assert r == pytest.approx(1.0 - min(abs(u_after / u_before), 1e5), rel=1e-9)
    for scale, expected in [(1.0, 1.0), (0.0, 0.0), (0.6, 0.6), (-1.0, -1.0)]:
        fresh = DisplacementConservation.of(world)
        values = [fresh(s[-1], a[-1], 1, s, a) for s, a, _, _ in _episode(world, _oracle(scale))]
        assert values[lag:] == pytest.approx([expected] * (len(values) - lag), abs=1e-9)


def test_displacement_conservation_caps_the_ratio_where_no_wave_arrives():
    where = Arrival(probe=0, lag=0, control=1, speed=1.0, max_control=1.0)
    assert DisplacementConservation(where)(0, 0, 1, (0.0, 0.0), (0.0, 0.5)) == 1.0 - 1e5
    assert DisplacementConservation(where)(0, 0, 1, (0.0, 0.0), (0.0, 0.0)) == 1.0


def _belief_values(waves, controls, window=8):
    """A HistoryBelief fed states whose probe is `waves` (lag 0) and whose controls follow."""
    belief = HistoryBelief(Arrival(probe=0, lag=0, control=1, speed=1.0, max_control=2.0),
                           window)
    values, state = [], (float(waves[0]), 0.0)
    for j in range(len(controls)):
        after = (float(waves[j + 1]), float(controls[j]))
        values.append(belief(state, after))
        state = after
    return values


_floats = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(waves=st.lists(_floats, min_size=12, max_size=12),
       noise=st.lists(_floats, min_size=11, max_size=11),
       alpha=st.floats(-5.0, 5.0), k=st.floats(0.1, 10.0), flip=st.booleans())
def test_the_thesis_belief_is_invariant_to_the_scalar_it_fits(waves, noise, alpha, k, flip):
    """3.3: "The wave of the control action must then match the incoming one, modulus a
    scalar": adding any multiple of the arriving waves to the controls, or scaling the waves
    by any k != 0, leaves every disagreement unchanged."""
    w = np.asarray(waves)
    # the scalar is fitted to the waves of each value's window (step j: waves j-7..j, lag 0):
    # where a window has (nearly) none there is no scalar to be invariant to (a wave of 1e-162
    # and zeros, with a real wave only later, made the first windows' fit a division by a
    # subnormal energy, 0 at k = 1 and not at k = 2)
    assume(all(np.abs(w[max(0, j - 7):j + 1]).max() > 1e-3 for j in range(len(noise))))
    base = _belief_values(w, noise)
    shifted = _belief_values(w, np.asarray(noise) + alpha * w[:-1])
    scaled = _belief_values((-k if flip else k) * w, noise)
    np.testing.assert_allclose(shifted, base, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(scaled, base, rtol=1e-6, atol=1e-9)
    assert all(v >= 0 for v in base)


def test_the_thesis_belief_is_the_least_squares_residual_of_its_window():
    rng = np.random.default_rng(0)
    waves, controls = rng.normal(size=30), rng.normal(size=29)
    values = _belief_values(waves, controls, window=8)
    for j in (3, 7, 20, 28):
        w, c = waves[max(0, j - 7):j + 1], controls[max(0, j - 7):j + 1]
        alpha = np.linalg.lstsq(w[:, None], c, rcond=None)[0]
        expected = float(np.mean((c - w * alpha) ** 2)) / 2.0 ** 2
        assert values[j] == pytest.approx(expected, rel=1e-9)


def test_the_thesis_belief_agrees_with_any_scaled_oracle_and_not_with_a_late_one():
    world = Advection(n_cells=100)

    def values(controls):
        belief = history_belief(world)
        return [belief(s, a) for s, a, _, _ in _episode(world, controls)]

    for scale in (1.0, 0.4, -0.7):
        assert max(values(_oracle(scale))) == pytest.approx(0.0, abs=1e-20)

    def late(world):  # the oracle's control, a quarter period late
        past = []
        for _ in range(80):
            past.append(world.cancelling_control())
            yield past[-6] if len(past) > 5 else 0.0

    assert np.mean(values(late)[20:]) > 0.01


def test_the_thesis_belief_restarts_with_a_new_trajectory():
    world = Advection(n_cells=100)
    rng = np.random.default_rng(4)
    belief = history_belief(world)
    for s, a, _, _ in _episode(world, lambda w: rng.uniform(-1, 1, 30), seed=1):
        belief(s, a)
    second = _episode(world, lambda w: np.linspace(-1, 1, 30), seed=2)
    fresh = history_belief(world)
    assert [belief(s, a) for s, a, _, _ in second] == [fresh(s, a) for s, a, _, _ in second]
    with pytest.raises(SpecError, match="HistoryBelief.window"):
        history_belief(world, 1)


def _rnd(**kwargs):
    return RandomNetworkDistillation(CostReward("linear"), low=[-1.0, -2.0, 0.0],
                                     high=[1.0, 2.0, 4.0], rng=np.random.default_rng(0),
                                     **kwargs)


def test_rnd_intrinsic_reward_is_half_eta_times_the_squared_prediction_error():
    """(2.18) r^i = eta / 2 ||phi_hat(s') - phi(s')||^2, (2.19) r = r^i + r^e; the target
    network is fixed, the predictor trained."""
    rnd = _rnd(eta=3.0)
    target = [p.copy() for p in rnd.target]
    s, s2 = (0.1, 0.5, 1.0), (0.3, -1.0, 2.5)
    x = 2.0 * (np.array(s2) - [-1.0, -2.0, 0.0]) / np.array([2.0, 4.0, 4.0]) - 1.0

    def forward(net):
        w1, b1, w2, b2 = net
        return w2 @ np.tanh(w1 @ x + b1) + b2

    error = forward(rnd.predictor) - forward(rnd.target)
    expected = 1.5 * float(error @ error)
    assert expected > 0
    assert rnd(0.0, 2.5, 1, s, s2) == pytest.approx(-2.5 + expected, rel=1e-12)
    for fixed, before in zip(rnd.target, target):
        np.testing.assert_array_equal(fixed, before)
    assert rnd.intrinsic(s2) < expected  # the predictor learned from that state


def test_rnd_pays_for_novel_states_and_stops_paying_for_familiar_ones():
    rnd = _rnd(learning_rate=0.05)
    rng = np.random.default_rng(1)
    familiar = (0.2, 0.4, 1.0)
    first = rnd.intrinsic(familiar)
    for _ in range(300):
        rnd(0.0, 1.0, 1, familiar, familiar)
    assert rnd.intrinsic(familiar) < 0.05 * first
    novel = [rnd.intrinsic((rng.uniform(-1, 1), rng.uniform(-2, 2), rng.uniform(0, 4)))
             for _ in range(20)]
    assert np.median(novel) > 10 * rnd.intrinsic(familiar)
    again = pickle.loads(pickle.dumps(rnd))
    assert again(0.0, 1.0, 1, familiar, familiar) == rnd(0.0, 1.0, 1, familiar, familiar)


@pytest.mark.parametrize("kwargs, field", [({"eta": 0.0}, "eta"), ({"hidden": 0}, "hidden"),
                                           ({"learning_rate": -1.0}, "learning_rate")])
def test_rnd_bad_fields_are_spec_errors(kwargs, field):
    with pytest.raises(SpecError, match=f"RandomNetworkDistillation.{field}"):
        _rnd(**kwargs)


def test_the_flow_specs_name_every_shape_and_term():
    world = Advection(n_cells=100)
    rng = np.random.default_rng(0)
    assert isinstance(ShapeSpec(shape="hyperbolic").build(world, 0.0), HyperbolicReward)
    assert isinstance(ShapeSpec(shape="displacement").build(world, 0.0),
                      DisplacementConservation)
    thesis = ShapeSpec(belief=2.0, belief_form="thesis", belief_window=12).build(world, 0.0)
    assert isinstance(thesis, BeliefCritic) and isinstance(thesis.belief, HistoryBelief)
    assert thesis.belief.window == 12
    oracle = ShapeSpec(belief=2.0, belief_form="oracle-belief").build(world, 0.0)
    assert type(oracle.belief).__name__ == "EnergyBelief"
    assert type(ShapeSpec(belief=2.0).build(world, 0.0).belief).__name__ == "EnergyBelief"
    curious = ShapeSpec(continuity=1.0, curiosity=0.5).build(world, 0.0, rng)
    assert isinstance(curious, RandomNetworkDistillation) and curious.eta == 0.5
    assert isinstance(curious._fn, ContinuityPenalty)
    with pytest.raises(ValueError, match="sign"):
        ShapeSpec(shape="hyperbolic", sign="positive")
    for shape in FLOW_SHAPES_ONE_SIGN:  # a stored spec's dump, every field given, reads again
        spec = ShapeSpec(shape=shape, algorithm="PPO")
        assert ShapeSpec.model_validate(spec.model_dump(mode="json")) == spec
    with pytest.raises(ValueError, match="belief_window"):
        ShapeSpec(belief=1.0, belief_window=10)
    with pytest.raises(ValueError, match="rng"):
        FlowRewardSpec(curiosity=1.0).for_world(world, 0.0)


def test_the_spec_models_select_the_new_shapes_by_name():
    from hierarl.experiments.spec import FlowBaselineSpec, RewardShapeSpec

    assert isinstance(RewardShapeSpec(shape="hyperbolic").build(), HyperbolicReward)
    with pytest.raises(ValueError, match="hyperbolic"):
        RewardShapeSpec(shape="hyperbolic", sign="positive")
    stored = RewardShapeSpec(shape="hyperbolic").model_dump(mode="json")
    assert isinstance(RewardShapeSpec.model_validate(stored).build(), HyperbolicReward)
    cost = FlowBaselineSpec(reward={"shape": "exponential"})
    assert cost.reward.kind == "cost" and cost.build().n_envs == 1
    flow = FlowBaselineSpec(reward={"shape": "displacement"}, n_envs=4)
    assert isinstance(flow.reward, FlowRewardSpec) and flow.build().n_envs == 4
    thesis = FlowBaselineSpec(reward={"belief": 1.0, "belief_form": "thesis"})
    assert isinstance(thesis.build().reward, FlowRewardSpec)


def test_the_procedure_runs_the_thesis_shapes_reproducibly(tmp_path):
    from hierarl.experiments.procedures import run_experiment
    from hierarl.experiments.procedures.flow_control import FlowControlSpec
    from hierarl.experiments.store import RunStore

    spec = FlowControlSpec(
        name="thesis-shapes", world={"n_cells": 100, "episode_steps": 40}, trials=3, block=1,
        budgets=[3], seeds=1, controller=False,
        learners={"hyperbolic": ShapeSpec(shape="hyperbolic"),
                  "displacement": ShapeSpec(shape="displacement"),
                  "thesis-belief": ShapeSpec(belief=5.0, belief_form="thesis"),
                  "curious": ShapeSpec(curiosity=0.1)})

    def curves(out):
        return {r.config["label"]: [t["measure"]["cost_reduction"] for t in r.trials]
                for r in RunStore(out).results()}

    assert run_experiment(spec, tmp_path / "a", backend="sequential").ok
    assert run_experiment(spec, tmp_path / "b", backend="sequential").ok
    first = curves(tmp_path / "a")
    assert first == curves(tmp_path / "b") and sorted(first) == sorted(spec.learners)
    assert all(len(c) == 3 and all(np.isfinite(c)) for c in first.values())


@pytest.mark.parametrize("shape", [ShapeSpec(belief=5.0, belief_form="thesis", continuity=1.0),
                                   ShapeSpec(shape="displacement", curiosity=0.2)])
def test_a_run_with_a_history_reward_pickles_and_resumes_to_identical_numbers(shape, tmp_path):
    from hierarl.experiments.procedures.flow_control import QSettings
    from hierarl.experiments.trials import TrialRun

    from _support import resumed_records, without_wall_times

    def run() -> TrialRun:
        world = Advection(n_cells=100, episode_steps=40)
        learner = QSettings().learner(shape, world, 4, np.random.default_rng(3))
        return TrialRun(world, learner, 4, [0, 1], max_steps=world.episode_steps)

    whole = run()
    while not whole.done:
        whole.step()
    resumed = resumed_records(run, 2, tmp_path / "run.pkl")
    assert without_wall_times(resumed) == without_wall_times(whole.records)
