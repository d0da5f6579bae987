"""Named example hierarchies, usable from Python and from the CLI (`--agent NAME`)."""

from __future__ import annotations

from typing import Callable

from hierarl.activities import Activity
from hierarl.examples.arm import reach
from hierarl.examples.fetch import fetch
from hierarl.examples.gripper import obtain
from hierarl.examples.navigation import go_to_goal, go_to_goal_flat

__all__ = ["obtain", "fetch", "reach", "AGENTS"]
__all__ += ["go_to_goal", "go_to_goal_flat"]

AgentBuilder = Callable[..., Activity]

AGENTS: dict[str, AgentBuilder] = {"obtain": obtain, "fetch": fetch, "reach": reach}
"""Agent builders by CLI name: each is `builder(world, spec=None) -> Activity`."""
AGENTS.update({"go-to-goal": go_to_goal, "go-to-goal-flat": go_to_goal_flat})
