"""The 1-D advection channel of the flow-control thesis: the world, its Gymnasium env, the
cancelling controller, the flow hierarchies, the energy belief and the spec entry."""

from hierarl.domains.advection.belief import EnergyBelief, energy_belief
from hierarl.domains.advection.controller import (CancellingController,
                                                  CancellingControllerAgent, TransportModel)
from hierarl.domains.advection.env import ADVECTION_ID, AdvectionEnv, shaped_step
from hierarl.domains.advection.spec import AdvectionSpec
from hierarl.domains.advection.world import Advection
from hierarl.domains.registry import Domain

__all__ = ["Advection", "AdvectionEnv", "ADVECTION_ID", "shaped_step", "CancellingController",
           "CancellingControllerAgent", "TransportModel", "EnergyBelief", "energy_belief",
           "AdvectionSpec", "DOMAIN"]

DOMAIN = Domain(
    "advection",
    worlds={"advection": Advection},
    specs=(AdvectionSpec,),
    gym={ADVECTION_ID: "hierarl.domains.advection.env:_advection_env"},
    doc="A 1-D advection channel with harmonic forcing and one actuator (active flow control)")
