"""Konidaris & Barto's rod positioning: the world, its drawn tasks and the spec entry."""

from hierarl.domains.registry import Domain
from hierarl.domains.rod.spec import RodSpec
from hierarl.domains.rod.world import BEACON_LAYOUTS, RodPositioning, generate_rod_task, rod_walls

__all__ = ["RodPositioning", "generate_rod_task", "rod_walls", "BEACON_LAYOUTS", "RodSpec",
           "ROD_ID", "DOMAIN"]

ROD_ID = "hierarl/RodPositioning-v0"
"""Gymnasium id of `RodPositioning` (reach the target; keyword arguments configure the task)."""

DOMAIN = Domain(
    "rod",
    worlds={"rod": RodPositioning},
    specs=(RodSpec,),
    gym={ROD_ID: "rod"},
    doc="Konidaris & Barto's rod among obstacles, with beacons sensed at its tip")
