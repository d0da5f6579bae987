"""Simulated worlds behind one small protocol (`worlds.base.World`)."""

from hierarl.worlds.base import Effector, GoalValues, State, World
from hierarl.worlds.gripper import GripperBlock

__all__ = ["Effector", "GoalValues", "State", "World", "GripperBlock", "WORLDS"]

WORLDS = {"gripper": GripperBlock}
"""World classes by CLI name."""
