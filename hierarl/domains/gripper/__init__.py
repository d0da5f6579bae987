"""The gripper/block world of Utgoff & Cohen (1998): the world (Table 1) and its variants (a
fetch task, an obstruction on the track), the Obtain and Fetch hierarchies, the declared
difference tables, the PDDL export and the spec entries."""

from hierarl.domains.gripper.fetch import FetchGripper
from hierarl.domains.gripper.fetch_hierarchy import fetch
from hierarl.domains.gripper.obstructed import ObstructedGripper
from hierarl.domains.gripper.obtain import obtain
from hierarl.domains.gripper.spec import FetchSpec, GripperSpec, ObstructedSpec
from hierarl.domains.gripper.table import fetch_effects, fetch_table, gripper_effects, gripper_table
from hierarl.domains.gripper.world import GripperBlock
from hierarl.domains.registry import Domain

__all__ = ["GripperBlock", "FetchGripper", "ObstructedGripper", "obtain", "fetch",
           "gripper_effects", "gripper_table", "fetch_effects", "fetch_table", "GripperSpec",
           "FetchSpec", "ObstructedSpec", "GRIPPER_ID", "DOMAIN"]

GRIPPER_ID = "hierarl/GripperBlock-v0"
"""Gymnasium id of `GripperBlock` (keyword arguments configure the world)."""

DOMAIN = Domain(
    "gripper",
    worlds={"gripper": GripperBlock, "fetch": FetchGripper, "obstructed": ObstructedGripper},
    hierarchies={"obtain": obtain, "fetch": fetch},
    tables={"gripper": gripper_table, "fetch": fetch_table},
    specs=(GripperSpec, FetchSpec, ObstructedSpec),
    gym={GRIPPER_ID: "gripper"},
    doc="Utgoff & Cohen's gripper and block (Table 1), with fetch and obstruction variants")
