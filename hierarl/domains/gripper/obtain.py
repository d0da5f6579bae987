"""The paper's activity hierarchy for Obtain, on `GripperBlock`.

Figure 1 of Utgoff & Cohen (the hierarchy) is missing from the text, so this is designed from
its words:

* "Obtain is the distinguished root activity"; its goal is "to be gripping the block, and be
  holding it at as high an elevation as possible", stated on the block's elevation, not the
  arm's, so that raising an empty arm is no progress: {gripping: 1, block_elevation: Maximize}.
* The task "requires that the agent move to the block, grasp it, and raise its arm", and grip
  needs the arm at the floor, so the middle level is Reach {distance: 0}, Grasp
  {aperture: block width}, and one goal-parameterized Arm {arm_height: Param("height")} bound
  twice, as Lower (height 0) and Lift (height Maximize). One Arm activity, not two, because the
  paper parameterizes goals so that "Q is compiled with respect to a parameterized goal".
* "The lowest level activities" connect effectors to intended action: "there is an effector
  'loc+1' ... The agent needs to learn that to move in the positive direction, this is the
  effector to use", and "the same connections exist for all the siblings of Pos". So there are
  six intended-change activities {variable = value at invocation +/- 1} for distance, aperture
  and arm height, each with all six effectors as operators, and every middle-level activity
  may use all six of them: which one serves which goal is learned, not declared.
"""

from __future__ import annotations

from hierarl.activities.hierarchy import require_world
from hierarl.activities import Activity, Delta, Maximize, Param, QSpec, Target
from hierarl.domains.gripper.world import GripperBlock

__all__ = ["obtain"]


def obtain(world: GripperBlock, spec: QSpec | None = None,
           elevation: Target = Maximize) -> Activity:
    """The Obtain hierarchy over `world`; `elevation` is the goal height of the block."""
    require_world(world, GripperBlock, "obtain")
    v = world.space
    moves = [
        Activity(f"{x.name}{d:+d}", goal={x: Delta(d)}, operators=world.effectors, spec=spec,
                 doc=f"change {x.name} by {d:+d}; learns which effector does it")
        for x in (v.distance, v.aperture, v.arm_height) for d in (-1, +1)
    ]
    reach = Activity("Reach", goal={v.distance: 0}, operators=moves, spec=spec,
                     doc="move to the block")
    grasp = Activity("Grasp", goal={v.aperture: world.block_width}, operators=moves, spec=spec,
                     doc="set the aperture to the block's width")
    arm = Activity("Arm", goal={v.arm_height: Param("height")}, operators=moves, spec=spec,
                   doc="bring the arm to a given height")
    return Activity(
        "Obtain", goal={v.gripping: 1, v.block_elevation: elevation},
        operators=[reach, grasp, arm.bind(height=0), arm.bind(height=Maximize)], spec=spec,
        doc="grip the block and hold it as high as possible")
