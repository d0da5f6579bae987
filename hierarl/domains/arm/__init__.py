"""The planar arm of the curriculum thesis: reaching and pushing (pymunk), the Reach
hierarchy, the declared table and the spec entry."""

from hierarl.domains.arm.hierarchies import reach
from hierarl.domains.arm.push import ArmPush
from hierarl.domains.arm.spec import ArmSpec
from hierarl.domains.arm.table import arm_table
from hierarl.domains.arm.world import PlanarArm
from hierarl.domains.registry import Domain

__all__ = ["PlanarArm", "ArmPush", "reach", "arm_table", "ArmSpec", "ARM_ID", "ARM_PUSH_ID",
           "DOMAIN"]

ARM_ID = "hierarl/PlanarArm-v0"
"""Gymnasium id of `PlanarArm` (reach the target point; keyword arguments configure the arm)."""

ARM_PUSH_ID = "hierarl/ArmPush-v0"
"""Gymnasium id of `ArmPush` (push the block to its target; keyword arguments configure it)."""

DOMAIN = Domain(
    "arm",
    worlds={"arm": PlanarArm, "arm-push": ArmPush},
    hierarchies={"reach": reach},
    tables={"arm": arm_table},
    specs=(ArmSpec,),
    gym={ARM_ID: "arm", ARM_PUSH_ID: "arm-push"},
    doc="An n-link arm that reaches a target or pushes a block (per-joint velocity actions)")
