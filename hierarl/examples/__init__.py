"""Named example hierarchies, usable from Python and from the CLI (`--agent NAME`)."""

from hierarl.examples.gripper import obtain

__all__ = ["obtain", "AGENTS"]

AGENTS = {"obtain": obtain}
"""Agent builders by CLI name: each is `builder(world, spec=None) -> Activity`."""
