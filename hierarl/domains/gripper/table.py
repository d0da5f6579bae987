"""The gripper's declared difference tables: planning knowledge written as plain Python.

Each entry restates a rule of the world's docstring as effects on the pre-state (see
`table.py` for why the automatic grip and the block following the arm are effects of the step
that causes them). `gripper_effects` is separate from `gripper_table` so that a variant (a table
with a deliberately wrong entry, a world with extra rules) starts from the same declaration.
"""

from __future__ import annotations

from hierarl.domains.gripper.fetch import FetchGripper
from hierarl.domains.gripper.world import GripperBlock
from hierarl.planner.table import DifferenceTable, Effect

__all__ = ["gripper_effects", "gripper_table", "fetch_effects", "fetch_table"]


def gripper_effects(world: GripperBlock) -> dict[str, list[Effect]]:
    """The physics of `GripperBlock` (its docstring) as effects, for its block width and
    solidity. Conditions are on the state before the step."""
    w = world.block_width
    free = "gripping == -1"
    held = "gripping == 1"
    grip_at = (f"aperture == {w}", "arm_height == 0")
    if world.solid:
        # the block between the jaws stops closing below its width, moving onto it and the
        # arm descending onto it with a narrower aperture: each disjunct is one effect
        toward = [Effect("distance", delta=-1, conditions=(free, "distance >= 2")),
                  Effect("distance", delta=-1, conditions=(free, "distance == 1",
                                                           f"aperture >= {w}"))]
        close = [Effect("aperture", delta=-1, conditions=(free, "aperture >= 1", "distance >= 1")),
                 Effect("aperture", delta=-1, conditions=(free, "aperture >= 1", "distance == 0",
                                                          "arm_height >= 1")),
                 Effect("aperture", delta=-1, conditions=(free, "distance == 0", "arm_height == 0",
                                                          f"aperture >= {w + 1}"))]
        lower = [Effect("arm_height", delta=-1, conditions=("arm_height >= 2",)),
                 Effect("arm_height", delta=-1, conditions=("arm_height == 1", held)),
                 Effect("arm_height", delta=-1, conditions=("arm_height == 1", free,
                                                            "distance >= 1")),
                 Effect("arm_height", delta=-1, conditions=("arm_height == 1", free,
                                                            "distance == 0", f"aperture >= {w}"))]
    else:
        toward = [Effect("distance", delta=-1, conditions=(free, "distance >= 1"))]
        close = [Effect("aperture", delta=-1, conditions=(free, "aperture >= 1"))]
        lower = [Effect("arm_height", delta=-1, conditions=("arm_height >= 1",))]
    return {
        "loc+1": toward + [
            # the step onto the block completes the grip configuration (or, at distance 0,
            # keeps it: a state only `set_state` makes)
            Effect("gripping", set_to=1, conditions=(free, "distance <= 1") + grip_at)],
        "loc-1": [Effect("distance", delta=+1, conditions=(free, "distance <= 24"))],
        "aperture+1": [
            Effect("aperture", delta=+1, conditions=("aperture <= 9",)),
            Effect("gripping", set_to=-1, conditions=(held, "aperture <= 9")),
            Effect("block_elevation", set_to=0, conditions=(held, "aperture <= 9")),
            Effect("gripping", set_to=1, conditions=(free, f"aperture == {w - 1}",
                                                     "distance == 0", "arm_height == 0"))],
        "aperture-1": close + [
            Effect("gripping", set_to=1, conditions=(free, f"aperture == {w + 1}",
                                                     "distance == 0", "arm_height == 0"))],
        "arm+1": [
            Effect("arm_height", delta=+1, conditions=("arm_height <= 19",)),
            Effect("block_elevation", delta=+1, conditions=(held, "arm_height <= 19"))],
        "arm-1": lower + [
            Effect("block_elevation", delta=-1, conditions=(held, "arm_height >= 1")),
            Effect("gripping", set_to=1, conditions=(free, "distance == 0", "arm_height <= 1",
                                                     f"aperture == {w}"))],
    }


def gripper_table(world: GripperBlock) -> DifferenceTable:
    """The declared difference table of `world` (any block width, solid or not)."""
    return DifferenceTable(world.space, [e.name for e in world.effectors], gripper_effects(world))


def fetch_effects(world: FetchGripper) -> dict[str, list[Effect]]:
    """The physics of `FetchGripper` (its docstring): the gripper's effects, and the moves
    carrying a gripped block."""
    effects = gripper_effects(world)
    held = "gripping == 1"
    effects["loc+1"].append(Effect("block_position", delta=+1,
                                   conditions=(held, "block_position <= 24")))
    effects["loc-1"].append(Effect("block_position", delta=-1,
                                   conditions=(held, "block_position >= 1")))
    return effects


def fetch_table(world: FetchGripper) -> DifferenceTable:
    """The declared difference table of `world` (any block width, solid or not)."""
    return DifferenceTable(world.space, [e.name for e in world.effectors], fetch_effects(world))
