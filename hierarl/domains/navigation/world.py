"""`Navigation`: the sonar robot of Peterson, Owens & Carroll (2001) in a pymunk arena.

The paper's robot has 8 sonars evenly spaced over 360 degrees and 5 actions, each a turn of
0, +-20 or +-60 degrees while it keeps moving forward (it cannot stop or back up). Its tasks,
wall avoidance and wall following (`hierarl.shaping.tasks`), reward what the sonars see and the
collisions; go-to-goal adds x, y as goal variables. The geometry is a pymunk `Space` of static
shapes, queried, never simulated: the robot is kinematic, so every step is exact and a seed
gives the same trajectory on any machine.

Physics of one step, effector `k` with turn `TURNS[k]`:

* The heading turns by `TURNS[k]` degrees (a round body turning in place cannot collide).
* The robot then tries to advance `step_length` along the new heading. The move is swept: a
  circle of the robot's radius is swept from the old centre to the new one
  (`Space.segment_query_first` with that radius), and the destination is checked on its own
  (`Space.point_query_nearest` within the radius). If either finds a shape, the move is
  blocked: the position stays where it was and `bumped` is 1 -- a collision. A robot can
  therefore never pass into, or end inside, a wall or obstacle, however thin the wall.
* Sonar `i` looks along heading + 45 i degrees (0 ahead, 2 left, 4 behind, 6 right) from the
  robot's rim out to `sonar_range`; its reading is the distance to the first shape hit as a
  fraction of the range (`segment_query_first(...).alpha`), 1 when nothing is in range.

An obstacle on the robot: an obstacle added where the robot stands (it appeared there mid-trial)
would freeze it for good under the rule above, since every sweep starts inside it. So a robot
that overlaps shapes may make a move that touches no other shape and ends farther from each
shape it overlaps (`_backs_out`); it backs out over one or more steps and is then bound by the
rule above again. With `step_length <= radius` such a move cannot cross a shape to its far
side (leaving it there needs more than `radius` of travel), so it is a move out, never through.

Motion noise (`turn_noise`, degrees; 0 by default): the paper's robot is a physical one, and it
names "inherent noise in the sensors and the actuators" as what a simulator leaves out. With
`turn_noise > 0`, `step` adds a Gaussian error of that standard deviation to every turn before
the move, drawn from the generator last passed to `reset` (before any reset, one seeded with
`seed`), so a run stays a function of its seed. `model` and `_transition` stay the nominal,
noise-free motion: what a planner can predict.

Departure from the issue's wording ("a blocked move leaves the pose unchanged"): the position
is unchanged, the turn is kept. With the heading frozen too, a robot facing a corner could be
blocked under every one of the five actions and stuck for good, which no sonar reading would
let a learner escape; the paper's robot "must continue moving forward as it turns".

State variables: `sonar_0` .. `sonar_7` in [0, 1], `x`, `y` (the centre, in arena units),
`heading` in [0, 360) degrees counter-clockwise from +x, `bumped` (1 when the last move was
blocked), and two goal-relative ones, what a go-to-goal activity should see: `goal_gap`, the
distance from the centre to the goal disc (exactly 0 inside it, so a goal `{goal_gap: 0}` is met
exactly where the disc is), and `goal_bearing`, the direction of the goal point from the
heading in degrees in [-180, 180), positive to the left. The state is a pure function of the
pose, the goal point and the shapes present, so `model` and `_transition` are pure for a fixed
arena.

Arenas (`arena=`): `"empty"` (a walled room), `"loop"` (the room with an inner walled block, a
corridor loop around it), `"random"` (the room with `n_obstacles` boxes and discs placed from
`seed`). Obstacles can be added or removed at any time (`add_obstacle`, `remove_obstacle`);
`elements()` lists them, so a planner sees what is present now.

Go-to-goal: `goal_holds` treats `x` and `y` together as a disc of `goal_radius` around the goal
point and any other variable within `goal_tolerance`. There is no exact oracle in a continuous
world: `min_steps` is the APPROXIMATE shortest path on a lattice of poses over the obstacles
present now (`hierarl.domains.navigation.lattice.PoseLattice`): a path the robot can execute in
exactly that many steps, which can exceed the continuous optimum by lattice effects.
"""

from __future__ import annotations

import math
from typing import Literal, Sequence

import numpy as np
import pymunk

from hierarl.errors import PlanningError, WorldError
from hierarl.state import StateSpace, StateVar
from hierarl.worlds.base import Effector, Element, GoalValues, State, World

__all__ = ["Navigation", "ARENAS", "TURNS", "N_SONARS"]

TURNS: tuple[float, ...] = (0.0, 20.0, -20.0, 60.0, -60.0)
"""Turn of each effector in degrees (positive = left, counter-clockwise), in effector order."""

N_SONARS = 8
"""Sonars, evenly spaced over 360 degrees: sonar i looks along heading + 45 i degrees."""

ARENAS = ("empty", "loop", "random")
"""Arena layouts by name."""

_X, _Y, _HEADING, _BUMPED = N_SONARS, N_SONARS + 1, N_SONARS + 2, N_SONARS + 3
_FILTER = pymunk.ShapeFilter()
_START_CLEARANCE = 0.05  # a start pose keeps at least this much beyond the radius from any shape


def _positive(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value > 0):
        raise WorldError(f"Navigation {name} must be a positive finite number, got {value!r}")
    return float(value)


class Navigation(World):
    """A round robot with 8 range-normalised sonars in a walled arena (see the module docstring).

    Parameters
    ----------
    arena : "empty", "loop" or "random"
    size : float
        Side of the square room.
    n_obstacles : int
        Obstacles of the "random" arena (ignored by the others).
    seed : int
        Layout of the "random" arena (a `numpy` Generator seeded with it); the same seed gives
        the same obstacles. Start poses come from the generator passed to `reset`.
    radius, step_length, sonar_range : float
        The robot's radius, its advance per step, and the sonars' range.
    turn_noise : float
        Standard deviation in degrees of the Gaussian error `step` adds to every turn (0: the
        exact motion; see the module docstring).
    goal : (x, y) or None
        The go-to-goal point behind `default_goal` (default: near the room's far corner).
    goal_radius, goal_tolerance : float
        How close to the goal point counts as there; tolerance for any other goal variable.
    """

    name = "navigation"

    def __init__(self, arena: Literal["empty", "loop", "random"] = "empty", *,
                 size: float = 10.0, n_obstacles: int = 8, seed: int = 0,
                 radius: float = 0.25, step_length: float = 0.2, sonar_range: float = 2.0,
                 turn_noise: float = 0.0, goal: Sequence[float] | None = None, goal_radius: float = 0.5,
                 goal_tolerance: float = 1e-6) -> None:
        if arena not in ARENAS:
            raise WorldError(f"Navigation arena={arena!r}; valid arenas are {list(ARENAS)}")
        if isinstance(n_obstacles, bool) or not isinstance(n_obstacles, int) or n_obstacles < 0:
            raise WorldError(f"Navigation n_obstacles must be an integer >= 0, got {n_obstacles!r}")
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise WorldError(f"Navigation seed must be an integer, got {seed!r}")
        self.arena = arena
        self.size = _positive("size", size)
        self.n_obstacles = n_obstacles
        self.seed = seed
        self.radius = _positive("radius", radius)
        self.step_length = _positive("step_length", step_length)
        self.sonar_range = _positive("sonar_range", sonar_range)
        if isinstance(turn_noise, bool) or not isinstance(turn_noise, (int, float)) or not (
                math.isfinite(turn_noise) and turn_noise >= 0):
            raise WorldError(f"Navigation turn_noise must be a finite number of degrees >= 0, "
                             f"got {turn_noise!r}")
        self.turn_noise = float(turn_noise)
        self._motion = np.random.default_rng(seed)
        self.goal_radius = _positive("goal_radius", goal_radius)
        self.goal_tolerance = _positive("goal_tolerance", goal_tolerance)
        if 4 * self.radius >= self.size:
            raise WorldError(f"Navigation radius={radius} leaves no room in a room of size {size}")
        far = self.size - 1.0
        gx, gy = (far, far) if goal is None else (float(goal[0]), float(goal[1]))
        if not (0 <= gx <= self.size and 0 <= gy <= self.size):
            raise WorldError(f"Navigation goal={goal!r} must lie in the room [0, {self.size:g}]^2")
        self.goal = (gx, gy)
        self.space = StateSpace(
            [StateVar(f"sonar_{i}", 0.0, 1.0, discrete=False,
                      doc=f"range fraction to the nearest shape at heading + {45 * i} degrees")
             for i in range(N_SONARS)]
            + [StateVar("x", 0.0, self.size, discrete=False, doc="centre, arena units"),
               StateVar("y", 0.0, self.size, discrete=False, doc="centre, arena units"),
               StateVar("heading", 0.0, 360.0, discrete=False,
                        doc="degrees counter-clockwise from +x, in [0, 360)"),
               StateVar("bumped", 0, 1, doc="1 when the last forward move was blocked"),
               StateVar("goal_gap", 0.0, math.hypot(self.size, self.size), discrete=False,
                        doc="distance from the centre to the goal disc, 0 inside it"),
               StateVar("goal_bearing", -180.0, 180.0, discrete=False,
                        doc="direction of the goal point from the heading, degrees, + = left")])
        self.effectors = tuple(
            Effector(f"turn{t:+.0f}" if t else "straight", i,
                     f"turn {t:+.0f} degrees, then step {self.step_length:g} forward")
            for i, t in enumerate(TURNS))
        self._space = pymunk.Space()
        self._walls: list[tuple[float, float, float, float]] = []
        self._obstacles: dict[Element, pymunk.Shape] = {}
        self._build_arena()
        self._sonar_dirs = [math.radians(45.0 * i) for i in range(N_SONARS)]
        super().__init__()
        self.state = self._sample_start(np.random.default_rng(seed))

    def __repr__(self) -> str:
        return (f"Navigation(arena={self.arena!r}, size={self.size:g}, n_obstacles="
                f"{self.n_obstacles}, seed={self.seed}, radius={self.radius:g}, step_length="
                f"{self.step_length:g}, sonar_range={self.sonar_range:g}, turn_noise="
                f"{self.turn_noise:g}, goal={self.goal})")

    # -- geometry -------------------------------------------------------------------------
    def _add_wall(self, a: tuple[float, float], b: tuple[float, float]) -> None:
        self._space.add(pymunk.Segment(self._space.static_body, a, b, 0.0))
        self._walls.append((a[0], a[1], b[0], b[1]))

    def _build_arena(self) -> None:
        s = self.size
        corners = [(0.0, 0.0), (s, 0.0), (s, s), (0.0, s)]
        for a, b in zip(corners, corners[1:] + corners[:1]):
            self._add_wall(a, b)
        if self.arena == "loop":
            lo, hi = 0.3 * s, 0.7 * s
            inner = [(lo, lo), (hi, lo), (hi, hi), (lo, hi)]
            for a, b in zip(inner, inner[1:] + inner[:1]):
                self._add_wall(a, b)
        elif self.arena == "random":
            rng = np.random.default_rng(self.seed)
            for _ in range(self.n_obstacles):
                cx, cy = rng.uniform(0.1 * s, 0.9 * s, size=2)
                if rng.random() < 0.5:
                    w, h = rng.uniform(0.04 * s, 0.15 * s, size=2)
                    self.add_obstacle(Element("box", x=float(cx), y=float(cy),
                                              width=float(w), height=float(h)))
                else:
                    self.add_obstacle(Element("disc", x=float(cx), y=float(cy),
                                              radius=float(rng.uniform(0.02 * s, 0.07 * s))))

    def add_obstacle(self, obstacle: Element) -> Element:
        """Put an obstacle into the arena: `Element("box", x=, y=, width=, height=)` (axis-
        aligned, centred on x, y) or `Element("disc", x=, y=, radius=)`.

        The robot's current pose is left as it is even if the obstacle covers it; `clear_at`
        tells whether a pose is free. Returns the element, for `remove_obstacle`.
        """
        body = self._space.static_body
        try:
            for name in ("x", "y"):
                value = getattr(obstacle, name)
                if not (isinstance(value, (int, float)) and math.isfinite(value)):
                    raise WorldError(f"obstacle {obstacle!r}: {name} must be a finite number")
            if obstacle.kind == "box":
                w, h = _positive("box width", obstacle.width), _positive("box height", obstacle.height)
                x0, y0 = obstacle.x - w / 2, obstacle.y - h / 2
                shape: pymunk.Shape = pymunk.Poly(
                    body, [(x0, y0), (x0 + w, y0), (x0 + w, y0 + h), (x0, y0 + h)])
            elif obstacle.kind == "disc":
                shape = pymunk.Circle(body, _positive("disc radius", obstacle.radius),
                                      (obstacle.x, obstacle.y))
            else:
                raise WorldError(f"obstacle kind {obstacle.kind!r}; valid kinds are 'box' "
                                 f"(x, y, width, height) and 'disc' (x, y, radius)")
        except AttributeError as e:
            raise WorldError(f"obstacle {obstacle!r}: {e}") from None
        if obstacle in self._obstacles:
            raise WorldError(f"obstacle {obstacle!r} is already in the arena")
        self._space.add(shape)
        self._obstacles[obstacle] = shape
        return obstacle

    def remove_obstacle(self, obstacle: Element) -> None:
        """Take an obstacle added by `add_obstacle` (or the random arena) out again."""
        shape = self._obstacles.pop(obstacle, None)
        if shape is None:
            raise WorldError(f"no obstacle {obstacle!r} in the arena; present are "
                             f"{list(self._obstacles)}")
        self._space.remove(shape)

    def elements(self) -> list[Element]:
        """The obstacles present now (the walls are fixed and not listed)."""
        return list(self._obstacles)

    @property
    def walls(self) -> list[tuple[float, float, float, float]]:
        """Every wall segment as (x0, y0, x1, y1)."""
        return list(self._walls)

    def clear_at(self, x: float, y: float, margin: float = 0.0) -> bool:
        """True when a robot centred at (x, y) is inside the room and more than `radius +
        margin` from every shape."""
        r = self.radius + margin
        if not (r < x < self.size - r and r < y < self.size - r):
            return False
        return self._space.point_query_nearest((x, y), r, _FILTER) is None

    # -- dynamics -------------------------------------------------------------------------
    def _sense(self, x: float, y: float, heading: float) -> list[float]:
        query = self._space.segment_query_first
        r, reach = self.radius, self.radius + self.sonar_range
        h = math.radians(heading)
        readings = []
        for offset in self._sonar_dirs:
            c, s = math.cos(h + offset), math.sin(h + offset)
            hit = query((x + r * c, y + r * s), (x + reach * c, y + reach * s), 0.0, _FILTER)
            readings.append(1.0 if hit is None else hit.alpha)
        return readings

    def _observe(self, x: float, y: float, heading: float, bumped: int) -> State:
        gx, gy = self.goal
        gap = max(math.hypot(gx - x, gy - y) - self.goal_radius, 0.0)
        bearing = (math.degrees(math.atan2(gy - y, gx - x)) - heading + 180.0) % 360.0 - 180.0
        return (*self._sense(x, y, heading), x, y, heading, bumped, gap, bearing)

    def _check_effector(self, effector: int) -> None:
        if not 0 <= effector < len(TURNS):
            raise WorldError(f"navigation has effectors 0..{len(TURNS) - 1} "
                             f"({[e.name for e in self.effectors]}), got {effector!r}")

    def _transition(self, state: State, effector: int) -> State:
        self._check_effector(effector)
        return self._observe(*self.move(state[_X], state[_Y], state[_HEADING], effector))

    def reset(self, rng: np.random.Generator) -> State:
        """Draw a start pose from `rng`, which also draws the motion noise from now on."""
        self._motion = rng
        return super().reset(rng)

    def step(self, effector: int) -> State:
        """The nominal step (`_transition`), or with `turn_noise` the turn perturbed by a
        Gaussian error drawn from the generator of the last `reset`."""
        if not self.turn_noise:
            return super().step(effector)
        self._check_effector(effector)
        state = self.state
        heading = state[_HEADING] + self._motion.normal(0.0, self.turn_noise)
        self.state = self._observe(*self.move(state[_X], state[_Y], heading, effector))
        return self.state

    def move(self, x: float, y: float, heading: float, effector: int
             ) -> tuple[float, float, float, int]:
        """The pose (x, y, heading, bumped) effector number `effector` leads to from a pose,
        against the shapes present now -- a step's motion without its sonar readings (the
        pose lattice searches with it, so its paths are exactly the world's)."""
        heading = (heading + TURNS[effector]) % 360.0
        h = math.radians(heading)
        nx, ny = x + self.step_length * math.cos(h), y + self.step_length * math.sin(h)
        space = self._space
        if ((space.segment_query_first((x, y), (nx, ny), self.radius, _FILTER) is None
                and space.point_query_nearest((nx, ny), self.radius, _FILTER) is None)
                or self._backs_out(x, y, nx, ny)):
            return nx, ny, heading, 0
        return x, y, heading, 1

    def _backs_out(self, x: float, y: float, nx: float, ny: float) -> bool:
        """True when a robot at (x, y) that an obstacle has appeared on may move to (nx, ny):
        the move touches only shapes it already overlaps and gets farther from each of them
        (see the module docstring, "an obstacle on the robot")."""
        space, r = self._space, self.radius
        overlapped = {q.shape: q.distance for q in space.point_query((x, y), r, _FILTER)
                      if q.distance < r}
        if not overlapped or self.step_length > r:
            return False
        if any(q.shape not in overlapped
               for q in space.segment_query((x, y), (nx, ny), r, _FILTER)):
            return False
        return all(q.shape in overlapped and q.distance > overlapped[q.shape]
                   for q in space.point_query((nx, ny), r, _FILTER) if q.distance < r)

    def _sample_start(self, rng: np.random.Generator) -> State:
        r = self.radius
        for _ in range(10_000):
            x, y = rng.uniform(r, self.size - r, size=2)
            if self.clear_at(float(x), float(y), _START_CLEARANCE):
                return self._observe(float(x), float(y), float(rng.uniform(0.0, 360.0)), 0)
        raise WorldError(f"{self!r}: no free start pose found in 10,000 draws; use fewer or "
                         f"smaller obstacles")

    def set_pose(self, x: float, y: float, heading: float) -> State:
        """Put the robot at (x, y) facing `heading` degrees; refused where it would overlap a
        shape."""
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (x, y, heading)):
            raise WorldError(f"pose (x={x!r}, y={y!r}, heading={heading!r}) must be finite numbers")
        if not self.clear_at(x, y):
            raise WorldError(f"pose ({x:g}, {y:g}) overlaps a wall or obstacle (radius "
                             f"{self.radius:g}) or leaves the room [0, {self.size:g}]^2")
        self.state = self._observe(float(x), float(y), float(heading) % 360.0, 0)
        return self.state

    def set_state(self, state: Sequence[float]) -> State:
        """Make a state current; its sonar readings are recomputed from its pose."""
        self.space.validate(state)
        self.set_pose(state[_X], state[_Y], state[_HEADING])
        return self.state

    # -- goals ----------------------------------------------------------------------------
    @property
    def default_goal(self) -> GoalValues:
        """Go to the goal point."""
        return {"x": self.goal[0], "y": self.goal[1]}

    def goal_holds(self, state: Sequence[float], goal: GoalValues) -> bool:
        rest = dict(goal)
        gx, gy = rest.pop("x", None), rest.pop("y", None)
        if gx is not None and gy is not None:
            if math.hypot(state[_X] - gx, state[_Y] - gy) > self.goal_radius:
                return False
        elif gx is not None or gy is not None:  # one coordinate alone: a band of goal_radius
            i, v = (_X, gx) if gx is not None else (_Y, gy)
            if abs(state[i] - v) > self.goal_radius:
                return False
        index = self.space.index
        return all(abs(state[index(n)] - v) <= self.goal_tolerance for n, v in rest.items())

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> int | None:
        """APPROXIMATE: the pose-lattice shortest path (`PoseLattice`) over the obstacles
        present now, for a goal on x and y or `{goal_gap: 0}` (the goal disc); None for any
        other goal, where the goal cannot be
        reached on the lattice, or where the search exceeds its bound."""
        from hierarl.domains.navigation.lattice import PoseLattice

        if dict(goal) == {"goal_gap": 0.0}:  # the goal disc, stated on the goal-relative gap
            goal = self.default_goal
        if not goal or set(goal) - {"x", "y"}:
            return None
        try:
            return PoseLattice(self).min_steps(state, goal)
        except PlanningError:
            return None

    # -- rendering ------------------------------------------------------------------------
    def figure(self, trajectory: Sequence[Sequence[float]] | None = None,
               show_sonars: bool = True, show_goal: bool = True):
        """A matplotlib `Figure` of the arena, the robot (with its sonar rays) and, if given,
        a trajectory of states or (x, y) pairs."""
        from matplotlib.figure import Figure
        from matplotlib.patches import Circle, Rectangle

        fig = Figure(figsize=(5, 5))
        ax = fig.add_subplot()
        for x0, y0, x1, y1 in self._walls:
            ax.plot([x0, x1], [y0, y1], color="black", lw=2)
        for ob in self._obstacles:
            if ob.kind == "box":
                ax.add_patch(Rectangle((ob.x - ob.width / 2, ob.y - ob.height / 2), ob.width,
                                       ob.height, color="dimgray"))
            else:
                ax.add_patch(Circle((ob.x, ob.y), ob.radius, color="dimgray"))
        if trajectory is not None and len(trajectory):
            pts = np.array([(p[_X], p[_Y]) if len(p) > 2 else p for p in trajectory])
            ax.plot(pts[:, 0], pts[:, 1], color="tab:blue", lw=1, alpha=0.7, label="trajectory")
        if show_goal:
            ax.add_patch(Circle(self.goal, self.goal_radius, fill=False, ls="--",
                                color="tab:green", label="goal"))
        x, y, heading = self.state[_X], self.state[_Y], self.state[_HEADING]
        if show_sonars:
            h = math.radians(heading)
            for i, offset in enumerate(self._sonar_dirs):
                d = self.radius + self.state[i] * self.sonar_range
                ax.plot([x, x + d * math.cos(h + offset)], [y, y + d * math.sin(h + offset)],
                        color="tab:orange", lw=0.8)
        ax.add_patch(Circle((x, y), self.radius, color="tab:red", zorder=3))
        ax.plot([x, x + self.radius * math.cos(math.radians(heading))],
                [y, y + self.radius * math.sin(math.radians(heading))], color="white", zorder=4)
        ax.set_xlim(-0.2, self.size + 0.2)
        ax.set_ylim(-0.2, self.size + 0.2)
        ax.set_aspect("equal")
        ax.set_title(f"Navigation ({self.arena})")
        return fig

