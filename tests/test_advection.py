"""`Advection`: exact CFL-1 transport, the cancelling oracle, the measure, rendering, the
Gymnasium adapter, and the model-based `CancellingController`."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import hierarl as hr
from hierarl import SpecError, WorldError
from hierarl.domains.advection.controller import CancellingController
from hierarl.shaping import CostReward
from hierarl.domains.advection.world import Advection
from hierarl.domains.advection.env import ADVECTION_ID, AdvectionEnv


@settings(max_examples=20, deadline=None)
@given(n_cells=st.sampled_from([100, 250, 500]), speed=st.floats(0.5, 3.0),
       seed=st.integers(0, 10_000), steps=st.integers(1, 60))
def test_uncontrolled_wave_is_the_forcing_transported_exactly(n_cells, speed, seed, steps):
    world = Advection(n_cells, speed=speed, warmup=0)
    world.reset(np.random.default_rng(seed))
    for _ in range(steps):
        world.apply(0.0)
    i_f = world._forcing_cell
    # u_i^n = F(t_{n-1-(i-i_f)}) / a downstream of the forcing: a shift, no diffusion
    for i in range(i_f, min(i_f + steps, world.n_cells)):
        m = steps - 1 - (i - i_f)
        assert world.u[i] == pytest.approx(world.forcing(m * world.dt) / speed, abs=1e-12)
    assert not world.u[:i_f].any() and not world.u[i_f + steps:].any()


@pytest.mark.parametrize("kwargs", [{}, {"harmonics": 3}, {"n_cells": 137, "speed": 1.7}])
def test_the_cancelling_control_is_an_exact_oracle(kwargs):
    world = Advection(**kwargs)
    world.reset(np.random.default_rng(3))
    for _ in range(world.episode_steps):
        world.apply(world.cancelling_control())
    assert not world.u[world._actuator_cell:].any()  # bit for bit zero downstream
    measure = world.trial_measure()
    assert measure["cost_reduction"] == 1.0
    assert measure["oracle_cost"] < measure["no_control_cost"]


def test_cost_reduction_is_zero_without_control_and_falls_with_a_wrong_gain():
    world = Advection(max_control=5.0)  # no saturation at 2.5 x the oracle
    world.reset(np.random.default_rng(1))
    for _ in range(300):
        world.apply(0.0)
    assert world.trial_measure()["cost_reduction"] == pytest.approx(0.0, abs=1e-12)
    reductions = []
    for gain in (0.5, 1.0, 1.5, 2.5):
        world.reset(np.random.default_rng(1))
        for _ in range(300):
            world.apply(gain * world.cancelling_control())
        reductions.append(world.trial_measure()["cost_reduction"])
    assert reductions[1] == 1.0 and reductions[0] < 1.0 and reductions[2] < 1.0
    assert reductions[3] < 0.0  # over-control makes things worse than nothing


def test_forcing_is_seeded_and_discrete_levels_are_the_effectors():
    a, b = Advection(harmonics=2), Advection(harmonics=2)
    assert a.reset(np.random.default_rng(7)) == b.reset(np.random.default_rng(7))
    assert a.forcing == b.forcing
    assert a.reset(np.random.default_rng(8)) != b.reset(np.random.default_rng(7))
    world = Advection(levels=5)
    world.reset(np.random.default_rng(0))
    assert world.levels == (-1.0, -0.5, 0.0, 0.5, 1.0)
    assert world.step(4)[world.space.index("control")] == 1.0
    assert world.apply(9.0)[world.space.index("control")] == world.max_control  # saturates
    for v, x in zip(world.space, world.state):
        assert v.low <= x <= v.high


@pytest.mark.parametrize("kwargs, field", [
    ({"n_cells": 10}, "n_cells"),
    ({"speed": 0}, "speed"),
    ({"probes": (3.0,)}, "probes"),
    ({"probes": (19.0,)}, "probes"),
    ({"window": (10.0, 15.0)}, "window"),
    ({"forcing_at": 30.0}, "forcing_at"),
    ({"frequency": (0.2, 0.1)}, "frequency"),
    ({"levels": 1}, "levels"),
    ({"actuator_at": 60.0}, "actuator_at"),
])
def test_bad_parameters_name_the_field(kwargs, field):
    with pytest.raises(WorldError, match=field):
        Advection(**kwargs)


def test_hidden_field_means_no_model_and_no_arbitrary_state():
    world = Advection()
    state = world.reset(np.random.default_rng(0))
    assert world.set_state(state) == state
    with pytest.raises(WorldError, match="current observation"):
        world.set_state((0.0,) * len(state))
    with pytest.raises(WorldError, match="no model"):
        world.model(state, 0)
    with pytest.raises(WorldError, match="finite"):
        world.apply(math.nan)
    with pytest.raises(WorldError, match="effectors 0..10"):
        world.step(11)
    assert world.min_steps(state, world.default_goal) is None


def test_render_writes_svg_and_png(tmp_path):
    world = Advection()
    world.reset(np.random.default_rng(0))
    svg = world.render(tmp_path / "wave.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    assert (world.render(tmp_path / "wave.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n")
    with pytest.raises(WorldError, match=".svg or .png"):
        world.render(tmp_path / "wave.pdf")


@pytest.mark.parametrize("continuous", [False, True])
def test_gymnasium_adapter_passes_check_env(continuous):
    env = AdvectionEnv(Advection(n_cells=100), continuous=continuous,
                       reward=CostReward("gaussian", "negative"))
    check_env(env, skip_render_check=True)


def test_gymnasium_episode_reports_cost_reduction():
    env = gymnasium.make(ADVECTION_ID, n_cells=100, continuous=True)
    obs, info = env.reset(seed=0)
    done, total = False, 0.0
    while not done:
        oracle = env.unwrapped.world.cancelling_control() / env.unwrapped.world.max_control
        obs, reward, terminated, truncated, info = env.step(np.array([oracle], np.float32))
        total += reward
        done = terminated or truncated
    assert not terminated and info["cost_reduction"] == pytest.approx(1.0, abs=1e-5)
    assert total == pytest.approx(-info["episode_cost"], rel=1e-6)


def test_trial_run_records_the_measure_of_every_trial():
    world = Advection(n_cells=100)
    result = hr.run_trials(world, CancellingController(), trials=2, seed=0,
                           max_steps=world.episode_steps)
    assert all(r["efficiency"] is None and 0.0 <= r["measure"]["cost_reduction"] <= 1.0 + 1e-9
               for r in result.records)


@pytest.mark.parametrize("kwargs", [{}, {"speed": 2.0}, {"n_cells": 200}, {"harmonics": 2}])
def test_controller_identifies_the_transport_and_nearly_cancels(kwargs):
    world = Advection(**kwargs)
    result = hr.run_trials(world, CancellingController(), trials=5, seed=0,
                           max_steps=world.episode_steps)
    model = result.agent.model
    assert model.steps_per_metre == pytest.approx(1.0 / (world.speed * world.dt))
    assert model.actuator_gain == pytest.approx(world.speed)
    after = [r["measure"]["cost_reduction"] for r in result.records
             if r["trial"] * world.episode_steps >= result.agent.identified_after]
    assert after and min(after) >= 0.95


def test_controller_validates_its_parameters():
    with pytest.raises(SpecError, match="fit_steps"):
        CancellingController(fit_steps=2)
    with pytest.raises(SpecError, match="trial_gains"):
        CancellingController(trial_gains=(0.5, 0.5))
    with pytest.raises(SpecError, match="Advection"):
        hr.run_trials(hr.GripperBlock(), CancellingController(), trials=1)
