"""The Reach hierarchy, on `PlanarArm`: goal-parameterized per-joint activities under Reach.

The thesis gives its arm "one output head per joint": each joint's action is chosen by its own
part of the policy. The hierarchy says the same in activities: one goal-parameterized activity
per joint, `Joint{i}` with goal `{q_i: Param("angle")}`, whose Q function is compiled for
"bring joint i to a given angle" and which may use every effector (which of the 3^n combined
actions move joint i which way is learned, not declared); and a root, Reach, whose goal is the
target configuration (`PlanarArm.joint_goal`) and whose operators are the per-joint activities
bound to the target's angles.

What that costs, by construction: Reach invokes one joint activity at a time, so a learned
hierarchy moves the joints in turn, and its best trial takes the sum of the per-joint
distances where the oracle's Chebyshev distance (all joints together) is their maximum. A joint
activity may still move other joints on its way (it is free to pick any effector), so the
gap is not fixed; the planner, which searches the combined actions, has no such cost.
"""

from __future__ import annotations

from hierarl.activities import Activity, Param, QSpec
from hierarl.worlds.arm import PlanarArm

__all__ = ["reach"]


def reach(world: PlanarArm, spec: QSpec | None = None) -> Activity:
    """The Reach hierarchy over `world`: Reach {q_i: target_i} over Joint{i} {q_i: angle}."""
    joints = [
        Activity(f"Joint{i}", goal={var: Param("angle")}, operators=world.effectors, spec=spec,
                 doc=f"bring joint {i} to a given angle; learns which effectors move it")
        for i, var in enumerate(world.space)
    ]
    return Activity(
        "Reach", goal={var: t for var, t in zip(world.space, world.target)},
        operators=[j.bind(angle=t) for j, t in zip(joints, world.target)], spec=spec,
        doc="bring the arm to its target configuration, one joint activity at a time")
