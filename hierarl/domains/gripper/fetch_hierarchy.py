"""The Fetch hierarchy, on `FetchGripper`: bring the block back to the start.

It is what a policy needs when the goal changes from Obtain's "hold the block high" to
"bring the block back": Obtain's own Reach, Grasp and Arm activities (and their six
intended-change activities) under a new root, plus what no Obtain activity can do, carry the
block, declared in the same style (two intended-change activities for `block_position` and a
goal-parameterized Carry that may use all eight).

This is the honest comparison with the planner. A Q function is compiled for its activity's
goal variables: Obtain's root maps `gripping` and `block_elevation`, so no binding of it can
ask for the block's place, and a goal on a new variable is a new activity whose Q function
must be learned; so are the activities that change the new variable, which Obtain never
needed. Everything that can carry over does (`Executor.adopt_learners` takes Reach, Grasp,
Arm and the six moves as trained). The planner, by contrast, only needs the new goal: its
difference table is a model of the world, not of a task, and what it lacks (how a gripped
block moves) it learns while acting, as it learned everything else.
"""

from __future__ import annotations

from hierarl.activities.hierarchy import require_world
from hierarl.activities import Activity, Delta, Param, QSpec, Target
from hierarl.domains.gripper.obtain import obtain
from hierarl.domains.gripper.fetch import FetchGripper

__all__ = ["fetch"]


def fetch(world: FetchGripper, spec: QSpec | None = None, place: Target = 0) -> Activity:
    """The Fetch hierarchy over `world`; `place` is where the block is to be brought (0: the
    agent's start point)."""
    require_world(world, FetchGripper, "fetch")
    v = world.space
    # Obtain's middle level, the very activities (by name) whose learners a trained Obtain
    # executor hands over; its Lift binding serves no part of fetching
    reach, grasp, lower, _ = obtain(world, spec).operators
    carries = [
        Activity(f"block_position{d:+d}", goal={v.block_position: Delta(d)},
                 operators=world.effectors, spec=spec,
                 doc=f"change block_position by {d:+d}; learns which effector does it")
        for d in (-1, +1)
    ]
    carry = Activity("Carry", goal={v.block_position: Param("place")},
                     operators=list(reach.operators) + carries, spec=spec,
                     doc="carry the block to a given place on the line")
    return Activity(
        "Fetch", goal={v.gripping: 1, v.block_position: place},
        operators=[reach, grasp, lower, carry.bind(place=place)], spec=spec,
        doc="grip the block and carry it to its place (by default, back to the start)")
