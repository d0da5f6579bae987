"""Peterson, Owens & Carroll's robot navigation (pymunk): the world, obstacles that appear,
the pose lattice and its planner, the go-to-goal hierarchies, the wall tasks and the spec
entry."""

from hierarl.domains.navigation.hierarchies import go_to_goal, go_to_goal_flat
from hierarl.domains.navigation.lattice import LatticePath, PoseLattice
from hierarl.domains.navigation.obstacles import AppearingObstacles
from hierarl.domains.navigation.planner import LatticePlanner, LatticePlannerAgent
from hierarl.domains.navigation.spec import NavigationSpec
from hierarl.domains.navigation.world import Navigation
from hierarl.domains.registry import Domain

__all__ = ["Navigation", "AppearingObstacles", "PoseLattice", "LatticePath", "LatticePlanner",
           "LatticePlannerAgent", "go_to_goal", "go_to_goal_flat", "NavigationSpec",
           "NAVIGATION_ID", "DOMAIN"]

NAVIGATION_ID = "hierarl/Navigation-v0"
"""Gymnasium id of `Navigation` (go to its goal point; keyword arguments configure the arena)."""

DOMAIN = Domain(
    "navigation",
    worlds={"navigation": Navigation},
    hierarchies={"go-to-goal": go_to_goal, "go-to-goal-flat": go_to_goal_flat},
    specs=(NavigationSpec,),
    gym={NAVIGATION_ID: "navigation"},
    doc="Peterson et al.'s sonar robot in a pymunk arena, with obstacles that appear")
