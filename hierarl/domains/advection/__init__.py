"""The 1-D advection channel of the flow-control thesis: the world, its vectorised channels,
its Gymnasium env, the thesis's scored test world, the cancelling controller, the flow
hierarchies, the energy beliefs, the displacement-conservation reward and the spec entry."""

from hierarl.domains.advection.arrival import Arrival, ProbeHistory, arrival
from hierarl.domains.advection.belief import (EnergyBelief, HistoryBelief, energy_belief,
                                              history_belief)
from hierarl.domains.advection.displacement import DisplacementConservation
from hierarl.domains.advection.reward_spec import FlowRewardSpec
from hierarl.domains.advection.scored import ScoredAdvection, step_test_reward
from hierarl.domains.advection.vector import VecAdvection
from hierarl.domains.advection.controller import (CancellingController,
                                                  CancellingControllerAgent, TransportModel)
from hierarl.domains.advection.env import ADVECTION_ID, AdvectionEnv, shaped_step
from hierarl.domains.advection.spec import AdvectionSpec
from hierarl.domains.advection.world import Advection
from hierarl.domains.registry import Domain

__all__ = ["Advection", "AdvectionEnv", "ADVECTION_ID", "shaped_step", "CancellingController",
           "CancellingControllerAgent", "TransportModel", "EnergyBelief", "energy_belief",
           "HistoryBelief", "history_belief", "Arrival", "ProbeHistory", "arrival",
           "DisplacementConservation", "FlowRewardSpec", "VecAdvection", "AdvectionSpec",
           "ScoredAdvection", "step_test_reward", "DOMAIN"]

DOMAIN = Domain(
    "advection",
    worlds={"advection": Advection},
    specs=(AdvectionSpec,),
    gym={ADVECTION_ID: "hierarl.domains.advection.env:_advection_env"},
    doc="A 1-D advection channel with harmonic forcing and one actuator (active flow control)")
