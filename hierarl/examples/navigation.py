"""A go-to-goal hierarchy for `Navigation`: GoTo(x, y) over four compass moves over the effectors.

Designed after the gripper's Obtain (`hierarl.examples.gripper`):

* The root, GoTo, has the world's goal point as its goal, {x: gx, y: gy}: the disc of
  `goal_radius` around it (`Navigation.goal_holds`).
* The middle level is four intended-change activities, East/West {x: Delta(+-1)} and
  North/South {y: Delta(+-1)}: move about one unit along an axis (a goal on one coordinate is a
  band of `goal_radius`, so each ends 0.5 to 1.5 units on). GoTo chooses among them; which of
  them brings the robot nearer the goal from where it is, and round which obstacle, is learned.
* Each compass move has the five effectors as operators and learns which turns, from the
  current heading and sonar readings, carry it along its axis without bumping.

Departure from the issue's example (turn-to-heading, advance, go-to): a heading goal would
have to be met within the world's `goal_tolerance` on a variable that wraps at 360 degrees,
and reachable headings are the start heading plus multiples of 20 degrees, so a fixed target
heading is generally unreachable exactly; a displacement goal on x or y is reachable from any
pose and still gives the level a meaning of its own (a direction of travel).
"""

from __future__ import annotations

from hierarl.activities import Activity, Delta, QSpec
from hierarl.worlds.navigation import Navigation

__all__ = ["go_to_goal", "go_to_goal_flat"]


def go_to_goal(world: Navigation, spec: QSpec | None = None) -> Activity:
    """The GoTo hierarchy over `world`, toward its goal point."""
    v = world.space
    moves = [
        Activity(name, goal={var: Delta(d)}, operators=world.effectors, spec=spec,
                 doc=f"move about one unit {name.lower()}; learns which turns do it")
        for name, var, d in (("East", v.x, +1), ("West", v.x, -1),
                             ("North", v.y, +1), ("South", v.y, -1))
    ]
    gx, gy = world.goal
    return Activity("GoTo", goal={v.x: gx, v.y: gy}, operators=moves, spec=spec,
                    doc="reach the goal point (the disc of goal_radius around it)")


def go_to_goal_flat(world: Navigation, spec: QSpec | None = None) -> Activity:
    """The flat baseline: GoTo alone over the five effectors, with the same learner (same
    approximator, inputs and exploration) as the hierarchy's activities."""
    v = world.space
    gx, gy = world.goal
    return Activity("GoTo", goal={v.x: gx, v.y: gy}, operators=world.effectors, spec=spec,
                    doc="reach the goal point by the effectors directly")
