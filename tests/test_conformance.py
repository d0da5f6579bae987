"""The conformance checks (`hierarl.checks`) over every registered world and every agent kind
a spec can name, as generated cases (after scikit-learn's `parametrize_with_checks`): a new
domain or agent kind is covered by adding it to the registry or to `AGENT_KINDS`, nothing
else."""

from __future__ import annotations

import pytest

from hierarl.extras import missing
from hierarl.checks import check_agent_factory, check_world
from hierarl.domains import hierarchy_builders, make_world, world_names
from hierarl.domains.advection import Advection
from hierarl.experiments.spec import agent_spec

WORLDS = world_names()
AGENT_KINDS = ["flat", "sarsa", "planner:declared", "planner:model", "planner:learned",
               "lattice-planner", "cancelling-controller", "plan-learned:declared",
               "plan-learned:model", "plan-learned:learned", "dqn-joints:shaped"
               ] + sorted(hierarchy_builders())
"""Every agent kind of the command line (and of spec files) but the SB3 networks, whose
minutes-long runs have their own tests (tests/test_baselines.py)."""


@pytest.mark.parametrize("name", WORLDS)
def test_every_registered_world_meets_the_world_contract(name):
    check_world(make_world(name))


MODEL_TABLE_MINUTES = {("arm", "planner:model"), ("arm", "plan-learned:model"),
                       ("fetch", "planner:model"), ("fetch", "plan-learned:model")}
"""The pairs whose agent derives its difference table from the world's whole reachable state
space (millions of model transitions, a minute or more per agent built): in the slow suite;
the same kinds meet the contract on the other worlds in the fast one."""


@pytest.mark.parametrize("name, kind", [
    pytest.param(name, kind, marks=[pytest.mark.slow] if (name, kind) in MODEL_TABLE_MINUTES else [])
    for name in WORLDS for kind in AGENT_KINDS])
def test_every_agent_kind_meets_the_agent_contract_or_says_why_not(name, kind):
    world = make_world(name)
    # a world of fixed-length episodes (the advection channel) is run at its own length
    max_steps = world.episode_steps if isinstance(world, Advection) else 40
    reason = check_agent_factory(agent_spec(kind).factory(), world, trials=2,
                                 max_steps=max_steps)
    if reason is not None:  # refused before any trial, with its reason: also the contract
        assert world.name in reason or len(reason) > 10


def test_the_planners_and_flat_learners_support_the_worlds_they_were_built_for():
    supported = {(name, kind) for name in WORLDS for kind in AGENT_KINDS
                 if agent_spec(kind).factory().supports(make_world(name)) is None}
    assert {("gripper", "planner:declared"), ("gripper", "flat"), ("gripper", "obtain"),
            ("navigation", "lattice-planner"), ("advection", "cancelling-controller"),
            ("rod", "sarsa"), ("arm", "reach"), ("fetch", "fetch")} <= supported
    assert not {("gripper", "lattice-planner"), ("advection", "flat"),
                ("navigation", "planner:declared")} & supported


@pytest.mark.skipif(missing("baselines") is not None, reason="the baselines extra is not installed")
def test_an_sb3_network_meets_the_agent_contract():
    check_agent_factory(agent_spec("sb3:DQN").factory(), make_world("gripper"), trials=2,
                        max_steps=30)
