"""Reward shapes (`hierarl.shaping`): values, validation, the executors' interface, and the
policy invariance of potential-based shaping at convergence."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hierarl as hr
from hierarl import SpecError
from hierarl.activities import EpsilonGreedy, FlatQ
from hierarl.approximators import LinearLMS
from hierarl.shaping import (BeliefCritic, ContinuityPenalty, CostReward, DeclaredPotential,
                             DistancePotential, LearnedPotential, PotentialShaping)
from hierarl.state import StateSpace, StateVar

from _support import Grid


def Corner() -> Grid:
    """A 6 x 6 grid, four moves, goal the corner (0, 0): min steps x + y."""
    return Grid(goal=(0, 0))


def test_cost_family_matches_the_thesis_table():
    l = 0.7
    assert CostReward("linear", "negative")(0, l, 1) == pytest.approx(-l)
    assert CostReward("linear", "positive")(0, l, 1) == pytest.approx(-l + 5)
    assert CostReward("exponential", "negative")(0, l, 1) == pytest.approx(math.exp(-l) - 1)
    assert CostReward("exponential", "positive")(0, l, 1) == pytest.approx(math.exp(-l))
    g = math.exp(-l * l / (2 * 0.5 ** 2))
    assert CostReward("gaussian", "negative", scale=0.5)(0, l, 1) == pytest.approx(g - 1)
    assert CostReward("gaussian", "positive", scale=0.5)(0, l, 1) == pytest.approx(g)


@given(shape=st.sampled_from(["linear", "exponential", "gaussian"]),
       sign=st.sampled_from(["negative", "positive"]),
       a=st.floats(0, 50), b=st.floats(0, 50))
def test_every_cost_shape_is_non_increasing_in_the_cost(shape, sign, a, b):
    r = CostReward(shape, sign)
    lo, hi = min(a, b), max(a, b)
    assert r(0, lo, 1) >= r(0, hi, 1)
    if sign == "negative":
        assert r(0, lo, 1) <= 0.0 and r(0, 0.0, 1) == 0.0


@pytest.mark.parametrize("make, field", [
    (lambda: CostReward("cubic"), "shape"),
    (lambda: CostReward(sign="neutral"), "sign"),
    (lambda: CostReward(scale=0), "scale"),
    (lambda: CostReward(offset=math.inf), "offset"),
    (lambda: PotentialShaping(gamma=1.5), "gamma"),
    (lambda: PotentialShaping(base="nope"), "base"),
    (lambda: PotentialShaping(potential=lambda s, d: 0.0), "potential"),
    (lambda: DistancePotential(weight=-1), "weight"),
    (lambda: DeclaredPotential(3), "fn"),
    (lambda: LearnedPotential(object()), "model"),
    (lambda: ContinuityPenalty(index=-1), "index"),
    (lambda: ContinuityPenalty(index=0, tolerance=-0.1), "tolerance"),
    (lambda: BeliefCritic(belief=None), "belief"),
    (lambda: BeliefCritic(belief=lambda s, t: 0.0, weight=math.nan), "weight"),
])
def test_bad_parameters_name_the_field(make, field):
    with pytest.raises(SpecError, match=rf"\.{field}: got"):
        make()


@settings(max_examples=50)
@given(path=st.lists(st.tuples(st.integers(0, 5), st.integers(0, 5)), min_size=2, max_size=20),
       gamma=st.floats(0.5, 1.0))
def test_potential_shaping_telescopes_along_any_path(path, gamma):
    phi = DeclaredPotential(lambda s: 3.0 * s[0] - s[1] ** 2)
    shaped = PotentialShaping(lambda b, a, k: 0.0, phi, gamma=gamma)
    total = sum(gamma ** t * shaped(0.0, 0.0, 1, s, s_next)
                for t, (s, s_next) in enumerate(zip(path, path[1:])))
    t_end = len(path) - 1
    assert total == pytest.approx(gamma ** t_end * phi(path[-1], 0) - phi(path[0], 0), abs=1e-9)


def greedy_returns(world: Corner, agent) -> dict[tuple, int]:
    """Steps the greedy policy of a `FlatQAgent` takes to the goal from every state."""
    steps = {}
    for x in range(6):
        for y in range(6):
            s, k = world.set_state((x, y)), 0
            while s != (0, 0) and k < 50:
                s, k = world.step(int(np.argmax(agent.values(s)))), k + 1
            steps[(x, y)] = k
    return steps


def test_potential_shaping_leaves_the_converged_greedy_return_unchanged():
    # a misleading potential (random, large against the step cost of 1), zero at the goal
    table = np.random.default_rng(5).normal(0.0, 10.0, (6, 6))
    table[0, 0] = 0.0
    phi = DeclaredPotential(lambda s: float(table[int(s[0]), int(s[1])]))
    exploring = EpsilonGreedy(0.3)  # constant, so every pair keeps being tried: convergence
    optimal = {(x, y): x + y for x in range(6) for y in range(6)}
    for reward in ("step-cost", PotentialShaping("step-cost", phi, gamma=0.9)):
        world = Corner()
        run = hr.run_trials(world, FlatQ(alpha=0.5, gamma=0.9, reward=reward,
                                         exploration=exploring), trials=4000, seed=1,
                            max_steps=200)
        assert greedy_returns(world, run.agent) == optimal


def test_flat_shaping_sees_oracle_distances_and_states():
    seen = []

    def belief(state, next_state):
        seen.append((state, next_state))
        return 0.0

    reward = BeliefCritic(belief, weight=1.0, base="step-cost")
    world = Corner()
    hr.run_trials(world, FlatQ(reward=reward), trials=3, seed=0, max_steps=30)
    assert seen and all(world.model(s, 0) == t or abs(sum(t) - sum(s)) <= 1 for s, t in seen)
    with pytest.raises(SpecError, match="FlatQ.reward"):
        FlatQ(reward="gaussian")


def test_a_state_seeing_reward_is_given_the_activity_transition():
    seen = []

    def belief(state, next_state):
        seen.append((tuple(state), tuple(next_state)))
        return 0.0

    world = hr.GripperBlock(start_distance=(1, 3), start_arm=(0, 0))
    v = world.space
    reach = hr.Activity("Reach", goal={v.distance: 0}, operators=world.effectors)
    spec = hr.QSpec(reward=BeliefCritic(belief, base="distance-reduction"))
    hr.run_trials(world, reach, trials=2, seed=0, spec=spec, max_steps=50)
    assert seen
    for state, next_state in seen:
        assert any(world.model(state, e) == next_state for e in world.effectors)


def test_continuity_penalty_by_variable_name():
    space = StateSpace([StateVar("u", -1, 1, discrete=False),
                        StateVar("control", -1, 1, discrete=False)])
    pen = ContinuityPenalty.on(space, "control", weight=2.0, tolerance=0.1,
                               base=lambda b, a, k: -a)
    assert pen(0.0, 0.5, 1, (0.0, 0.2), (0.0, 0.8)) == pytest.approx(-0.5 - 2.0 * 0.5)
    assert pen(0.0, 0.5, 1, (0.0, 0.2), (0.0, 0.25)) == pytest.approx(-0.5)
    with pytest.raises(SpecError, match="variable"):
        ContinuityPenalty.on(space, "actuator")


def test_belief_must_be_a_finite_non_negative_disagreement():
    critic = BeliefCritic(lambda s, t: -1.0)
    with pytest.raises(SpecError, match="disagreement"):
        critic(1.0, 0.0, 1, (0,), (0,))
    shaped = PotentialShaping(potential=DeclaredPotential(lambda s: math.inf))
    with pytest.raises(SpecError, match="non-finite"):
        shaped(1.0, 0.0, 1, (0,), (1,))


def test_learned_and_distance_potentials():
    model = LinearLMS(learning_rate=0.5, n_features=2)
    for _ in range(200):
        model.learn_one(np.array([1.0, 0.0]), 4.0)
    learned = LearnedPotential(model)
    assert learned((1.0, 0.0), 0.0) == pytest.approx(4.0, abs=0.1)
    shaped = PotentialShaping("distance-reduction", DistancePotential(2.0), gamma=1.0)
    assert not shaped.sees_states
    assert shaped(3.0, 1.0, 1) == pytest.approx(2.0 + (-2.0 * 1.0 + 2.0 * 3.0))
    assert PotentialShaping.preserves_optimal_policy and not CostReward.preserves_optimal_policy


def test_reward_shapes_in_experiment_specs():
    from hierarl.experiments.spec import HierarchySpec, QSpecFields

    spec = HierarchySpec(spec={"reward": {"shape": "exponential", "sign": "positive"}})
    assert spec.qspec().reward == CostReward("exponential", "positive")
    shaped = QSpecFields(reward={"potential": 2.0, "gamma": 0.5}).changes()["reward"]
    assert isinstance(shaped, PotentialShaping) and shaped.gamma == 0.5
    assert HierarchySpec(spec={"reward": "step-cost"}).qspec().reward == "step-cost"
    with pytest.raises(ValueError, match="CostReward.scale"):
        QSpecFields(reward={"scale": -1.0})
