"""The Reach hierarchy, on `PlanarArm`: goal-parameterized per-joint activities under Reach.

The thesis gives its arm "one output head per joint": each joint's action is chosen by its own
part of the policy. The hierarchy says the same in activities: one goal-parameterized activity
per joint, `Joint{i}` with goal `{q_i: Param("angle")}`, whose Q function is compiled for
"bring joint i to a given angle"; and a root, Reach, whose goal is the target configuration
(`PlanarArm.joint_goal`) and whose operators are the per-joint activities bound to the
target's angles.

Which effectors a joint activity may use (`effectors`):

* `"own"` (the default): the two combined actions that move joint i and hold every other
  joint. The activities are then independent -- one never undoes another's work -- and a
  learned hierarchy moves the joints in turn, so its best trial takes the *sum* of the
  per-joint distances where the oracle's Chebyshev distance (all joints together) is their
  maximum: efficiency sum/max, at most n, by construction. Measured on the 3-link arm
  (`experiments/compare_arm.toml`'s world, 600 trials, seed 0): 1.97 over the last 300
  trials, no failed trial.
* `"all"`: every one of the 3^n combined actions, learning which move joint i which way. It
  could in principle beat sum/max (moving other joints on the way), but each joint activity
  then drags the joints the others have set and they undo each other: on the same world
  efficiency 9.3 with 244 of 1,800 trials failed (the previous default, kept to show why).
"""

from __future__ import annotations

from typing import Literal

from hierarl.activities.hierarchy import require_world
from hierarl.activities import Activity, Param, QSpec
from hierarl.errors import SpecError
from hierarl.domains.arm.world import PlanarArm
from hierarl.worlds.base import Effector

__all__ = ["reach"]


def reach(world: PlanarArm, spec: QSpec | None = None,
          effectors: Literal["own", "all"] = "own") -> Activity:
    """The Reach hierarchy over `world`: Reach {q_i: target_i} over Joint{i} {q_i: angle}, each
    joint activity over its own joint's effectors (`"own"`) or all of them (`"all"`)."""
    require_world(world, PlanarArm, "reach")
    if effectors not in ("own", "all"):
        raise SpecError(f"reach: effectors must be 'own' or 'all', got {effectors!r}")
    joints = [
        Activity(f"Joint{i}", goal={var: Param("angle")}, operators=_joint_effectors(world, i, effectors),
                 spec=spec, doc=f"bring joint {i} to a given angle")
        for i, var in enumerate(world.space)
    ]
    return Activity(
        "Reach", goal={var: t for var, t in zip(world.space, world.target)},
        operators=[j.bind(angle=t) for j, t in zip(joints, world.target)], spec=spec,
        doc="bring the arm to its target configuration, one joint activity at a time")


def _joint_effectors(world: PlanarArm, joint: int, effectors: str) -> list[Effector]:
    """Joint `joint`'s operators: all effectors, or those that move it and hold the others
    (an effector's name has one symbol per joint, "0" for held)."""
    if effectors == "all":
        return list(world.effectors)
    return [e for e in world.effectors
            if e.name[joint] != "0" and all(c == "0" for j, c in enumerate(e.name) if j != joint)]
