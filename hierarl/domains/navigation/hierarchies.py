"""A go-to-goal hierarchy for `Navigation`: GoTo over Approach and Clear over the effectors.

* The root, GoTo, has `{goal_gap: 0}` as its goal: the robot's centre inside the disc of
  `goal_radius` around the world's goal point (`goal_gap` is the distance to that disc, exactly
  0 inside it, so the goal holds exactly where `Navigation.goal_holds` says the disc is).
* `Approach` `{goal_gap: 0}` over the five effectors closes in on the goal; it learns which
  turn, given the goal's bearing from the heading (`goal_bearing`) and the sonars, shortens the
  gap without bumping. Persistence returns it to GoTo when it is stuck: `patience` applications
  in a row that do not reach a new smallest gap (an obstacle between the robot and the goal).
* `Clear` `{sonar_0: Maximize}` over the five effectors turns and steps until nothing is within
  sonar range straight ahead (the front sonar reads 1), which gets the robot off the face of the
  obstacle that stopped Approach.
* GoTo learns, from where the robot is and what its sonars see, when to approach and when to
  clear the way first.

Why this design and not the first one (GoTo {x: gx, y: gy} over four compass moves {x: Delta(+-1)}
and {y: Delta(+-1)}), which hit the step cap on every trial of `compare_navigation`: the
executors test a goal by the mapped distance being within 1e-9 (`MappedState.achieved`), not by
the world's goal disc, and x and y are continuous, so neither the root's goal point nor a
compass move's target one unit on could ever hold exactly. The root never ended (even when the
robot crossed the goal disc) and every compass move ended only after overshooting its target
and failing `patience` times. Their features were world-frame offsets and the heading, from
which "which turn brings me nearer" is a non-linear function a per-operator regressor learns
slowly. The goal-relative variables fix both: `goal_gap` is clamped at 0, so its goal is met
exactly, and `goal_bearing` says in the robot's frame where the goal is. `Clear`'s goal is a
bound of the front sonar, also met exactly. The issue's example (turn-to-heading, advance,
go-to) needs a heading goal met within 1e-9 on a lattice of headings 20 degrees apart, which
is not reachable exactly either.

The flat baseline is GoTo alone over the five effectors with the same learner and inputs.
"""

from __future__ import annotations

from hierarl.activities.hierarchy import require_world
from hierarl.activities import Activity, Maximize, QSpec
from hierarl.domains.navigation.world import Navigation

__all__ = ["go_to_goal", "go_to_goal_flat"]


def go_to_goal(world: Navigation, spec: QSpec | None = None) -> Activity:
    """The GoTo hierarchy over `world`, toward its goal point (see the module docstring)."""
    require_world(world, Navigation, "go-to-goal")
    v = world.space
    approach = Activity("Approach", goal={v.goal_gap: 0}, operators=world.effectors, spec=spec,
                        doc="close in on the goal point; returns when stuck (patience)")
    clear = Activity("Clear", goal={v.sonar_0: Maximize}, operators=world.effectors, spec=spec,
                     doc="turn until nothing is within sonar range straight ahead")
    return Activity("GoTo", goal={v.goal_gap: 0}, operators=[approach, clear], spec=spec,
                    doc="reach the goal disc: approach it, clearing the way when stuck")


def go_to_goal_flat(world: Navigation, spec: QSpec | None = None) -> Activity:
    """The flat baseline: GoTo alone over the five effectors, with the same learner (same
    approximator, inputs and exploration) as the hierarchy's activities."""
    require_world(world, Navigation, "go-to-goal-flat")
    return Activity("GoTo", goal={world.space.goal_gap: 0}, operators=world.effectors,
                    spec=spec, doc="reach the goal disc by the effectors directly")
