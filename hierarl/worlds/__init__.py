"""Simulated worlds behind one small protocol (`worlds.base.World`)."""

from hierarl.worlds.advection import Advection
from hierarl.worlds.arm import PlanarArm
from hierarl.worlds.arm_push import ArmPush
from hierarl.worlds.base import Effector, Element, GoalValues, State, World
from hierarl.worlds.cells import CellState, CellView
from hierarl.worlds.decision_tree import DecisionTree
from hierarl.worlds.fetch import FetchGripper
from hierarl.worlds.gripper import GripperBlock
from hierarl.worlds.navigation import Navigation
from hierarl.worlds.navigation_lattice import LatticePath, PoseLattice
from hierarl.worlds.navigation_obstacles import AppearingObstacles
from hierarl.worlds.obstructed import ObstructedGripper
from hierarl.worlds.rod import RodPositioning, generate_rod_task

__all__ = ["Effector", "Element", "GoalValues", "State", "World", "GripperBlock",
           "ObstructedGripper", "FetchGripper", "Navigation", "RodPositioning", "generate_rod_task",
           "DecisionTree", "Advection", "PlanarArm", "WORLDS"]
__all__ += ["PoseLattice", "LatticePath", "AppearingObstacles"]
__all__ += ["ArmPush", "CellView", "CellState"]

WORLDS = {"gripper": GripperBlock, "fetch": FetchGripper, "obstructed": ObstructedGripper,
          "navigation": Navigation, "rod": RodPositioning,
          "decision-tree": DecisionTree, "advection": Advection,
          "arm": PlanarArm}
"""World classes by CLI name."""
WORLDS["arm-push"] = ArmPush
