"""`ArmPush`: a planar arm pushing a block across a table to a target, after the curriculum
thesis (seed 002), with pymunk for the contact.

The thesis's second task: "pushing an object to a pre-defined target position"; "the initial
position of the object and the target position do not change between episodes"; success when
the object is within 5 cm of the target. The arm is `PlanarArm`'s (composed, not copied: its
joint lattice, per-joint +v/-v/0 actions applied together, joint limits, locked joints, speeds
and closer starts decide every joint move), seen from above over a table. The decisions, and
why:

* **What touches the block.** Only a round finger at the end effector (radius
  `effector_radius`) reaches down to the table; the links pass above the block, as a real
  arm's do when it pushes with its end effector. The finger is a pymunk *kinematic* body: it
  moves exactly where the arm's kinematics put it, whatever the block does, and pushes the
  block with unbounded force (a position-controlled arm, as in the thesis's simulator).
* **The block** is a square of side `block_size` and mass `block_mass` (a pymunk dynamic body)
  on a horizontal table, so there is no gravity in the plane. Friction against the table is
  the usual pymunk top-down construction (Chipmunk's Tank demo): a `PivotJoint` and a
  `GearJoint` from the static body to the block with `max_bias = 0` (they only resist
  velocity, never pull the block back) and maximum forces equal to Coulomb friction, `mu m g`
  for sliding and `mu m g * 0.383 block_size` for turning (the mean distance from the centre of
  a uniformly pressed square, so the torque a square's pressure distribution can resist). A
  block no longer pushed decelerates at `mu g` and stops: no drifting across the table.
  Finger-block contact has Coulomb friction `contact_friction` and no restitution.
* **One action = `step_time` seconds** (default 1 s). The joints move linearly in joint space
  from the lattice configuration `q` to the next one `q'` (every joint at its own constant
  velocity, all together, as the thesis's joint-velocity actions) over physics substeps so
  short that the finger advances at most `max_substep_travel` metres per substep (a bound on
  the arc length: sum over moved joints of |dtheta_i| x the length of the chain beyond joint
  i), so it cannot jump through the block. Then the finger stops and the block settles for up
  to 1 s, until it is at rest (speeds below 1e-6 m/s, 1e-5 rad/s), after which any residual
  velocity is removed; so every step ends with the block at rest and the state below is the
  whole physical state. Each step starts from the state alone: the block is put at its pose
  with zero velocity and pymunk's cached contacts are cleared, so `_transition` is a pure
  function of (state, effector), `model` equals `step`, and the same seed gives the same
  trajectory in any process.
* **Skipped physics.** The finger's path from `A = finger(q)` to `B = finger(q')` is no longer
  than the arc-length bound `L`, so it stays inside the ellipse `|x - A| + |x - B| <= L`; when
  the block's centre is farther out than that by the finger radius plus the block's
  half-diagonal (on both sums), the finger cannot touch it and the step is the arm's lattice
  move alone. Within a simulated move, substeps before the finger first comes within one
  substep's advance of touching the block are not simulated either. Both are exact (a block
  at rest and untouched stays where it is), not approximations, and make the steps away from
  the block, most of a learner's, cheap.
* **No tunnelling, stated:** after every step the finger overlaps the block by at most
  `OVERLAP_TOLERANCE` (1 mm; the property test checks it over many random action sequences).
  The table has a rim (static segments along its edges). A block held by the rim is the one
  case where a kinematic pusher can press into it (and pymunk would then resolve the overlap
  by flinging the block away), so a move is refused, leaving the state unchanged (the arm's
  rule for a move past a joint limit), as soon as the finger is deeper in the block than one
  substep's advance plus the tolerance (a free block never lets it in that far), or when it
  ends with an overlap above the tolerance. Along a straight rim the block slides (the rim is
  frictionless); in a corner it jams. The default table is wider than the arm's reach plus the
  block, so there it never happens.
* **Starts.** The block starts at `block` with angle 0 (the thesis: fixed); the arm starts as
  a `PlanarArm` start around the *contact configuration* -- the lattice configuration whose
  finger is nearest the point just behind the block on the line from the target (where a push
  toward the target begins) without touching it. So the thesis's curricula act on pushing as
  on reaching: `locked` joints stay at their contact angles, `start_range` draws the arm's
  start within that many lattice units per joint of the contact configuration (the closer
  start), `speeds` sets joint units per step. Starts whose finger would overlap the block are
  redrawn from the same generator.
* **State variables**: `q0 .. q{n-1}` (the arm's lattice units), `block_x`, `block_y` (the
  block's centre, metres, within the table) and `block_angle` (degrees in [-45, 45): a square
  looks the same after a quarter turn, so the angle is taken modulo 90).
* **Goal**: `{"block_x": x, "block_y": y}` holds when the block's centre is within `radius`
  (0.05 m, the thesis's 5 cm) of the point; one of them alone is a band of that half-width;
  joint variables must be equal; `block_angle` within `angle_tolerance` degrees.
* **No efficiency oracle.** The fewest pushes to the target depend on the contact mechanics
  (where the finger meets the block decides how it turns and slides), and no closed form or
  finite search is exact in a continuous block pose. `min_steps` returns None, so trial
  efficiency is None; measure success rate and steps to the goal instead.
"""

from __future__ import annotations

import itertools
import math
from typing import Sequence

import numpy as np
import pymunk

from hierarl.errors import WorldError
from hierarl.state import StateSpace, StateVar
from hierarl.domains.arm.world import PlanarArm
from hierarl.worlds.base import GoalValues, State, World

__all__ = ["ArmPush", "OVERLAP_TOLERANCE"]

OVERLAP_TOLERANCE = 0.001
"""Largest overlap, in metres, of the finger and the block after any step."""

_GRAVITY = 9.81
_SQUARE_MEAN_RADIUS = 0.3826  # mean distance of a unit square's points from its centre
_SETTLE_DT = 0.01
_SETTLE_STEPS = 100
_REST_SPEED, _REST_SPIN = 1e-6, 1e-5
_RIM_RADIUS = 0.01
_CONTACT_GAP = 0.01  # the contact configuration's finger is aimed this far behind the block


def _finite(field: str, value: object, *, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not (
            math.isfinite(value) and (value > 0 or not positive)):
        kind = "a finite number > 0" if positive else "a finite number"
        raise WorldError(f"ArmPush.{field} must be {kind}, got {value!r}")
    return float(value)


def _point(field: str, value: object) -> tuple[float, float]:
    try:
        x, y = value  # type: ignore[misc]
    except (TypeError, ValueError):
        raise WorldError(f"ArmPush.{field} must be a point (x, y) in metres, got {value!r}") from None
    return _finite(f"{field}[0]", x, positive=False), _finite(f"{field}[1]", y, positive=False)


class ArmPush(World):
    """A `PlanarArm` pushing a square block on a table to a target (see the module docstring).

    Parameters
    ----------
    links, resolution, limit, speeds, locked, start_range
        The arm, as `PlanarArm` (locked joints and closer starts are relative to the contact
        configuration).
    block : (x, y)
        The block's start centre, metres (default (0.6, -0.1)).
    target : (x, y)
        Where the block's centre must go (default (0.6, 0.1)).
    radius : float > 0
        Success when the block's centre is within this many metres of the target (0.05).
    block_size, block_mass : float > 0
        The block's side (0.05 m) and mass (0.2 kg).
    effector_radius : float > 0
        The finger's radius (0.015 m).
    table : (x_min, x_max, y_min, y_max)
        The table's extent; a rim along its edges keeps the block on it (default +-1 m).
    friction, contact_friction : float >= 0
        Coulomb friction of block on table (0.4) and of finger on block (0.3).
    step_time : float > 0
        Seconds of motion per action (1.0).
    max_substep_travel : float > 0
        Largest finger advance per physics substep, metres (0.004).
    angle_tolerance : float > 0
        Degrees within which a goal on `block_angle` holds (5).
    contact : sequence of int, optional
        The contact configuration (default: found as the module docstring says).
    """

    name = "arm-push"

    def __init__(self, links: Sequence[float] = (0.4, 0.3, 0.2), *, resolution: float = 10.0,
                 limit: int = 15, block: Sequence[float] = (0.6, -0.1),
                 target: Sequence[float] = (0.6, 0.1), radius: float = 0.05,
                 block_size: float = 0.05, block_mass: float = 0.2,
                 effector_radius: float = 0.015,
                 table: Sequence[float] = (-1.0, 1.0, -1.0, 1.0), friction: float = 0.4,
                 contact_friction: float = 0.3, step_time: float = 1.0,
                 max_substep_travel: float = 0.004, angle_tolerance: float = 5.0,
                 speeds: Sequence[int] | None = None, locked: Sequence[int] = (),
                 start_range: int | None = None, contact: Sequence[int] | None = None):
        self.block_start = _point("block", block)
        self.target = _point("target", target)
        self.radius = _finite("radius", radius)
        self.block_size = _finite("block_size", block_size)
        self.block_mass = _finite("block_mass", block_mass)
        self.effector_radius = _finite("effector_radius", effector_radius)
        self.friction = _finite("friction", friction, positive=False)
        self.contact_friction = _finite("contact_friction", contact_friction, positive=False)
        if self.friction < 0 or self.contact_friction < 0:
            raise WorldError(f"ArmPush.friction and contact_friction must be >= 0, got "
                             f"{friction!r} and {contact_friction!r}")
        self.step_time = _finite("step_time", step_time)
        self.max_substep_travel = _finite("max_substep_travel", max_substep_travel)
        self.angle_tolerance = _finite("angle_tolerance", angle_tolerance)
        try:
            x0, x1, y0, y1 = (float(v) for v in table)
        except (TypeError, ValueError):
            raise WorldError(f"ArmPush.table must be (x_min, x_max, y_min, y_max), got "
                             f"{table!r}") from None
        if not (all(map(math.isfinite, (x0, x1, y0, y1))) and x0 < x1 and y0 < y1):
            raise WorldError(f"ArmPush.table must be finite with x_min < x_max and y_min < "
                             f"y_max, got {tuple(table)!r}")
        self.table = (x0, x1, y0, y1)
        self._half_diagonal = self.block_size / math.sqrt(2.0)
        for field, (px, py) in (("block", self.block_start), ("target", self.target)):
            m = self._half_diagonal
            if not (x0 + m <= px <= x1 - m and y0 + m <= py <= y1 - m):
                raise WorldError(f"ArmPush.{field}={(px, py)} must leave the block on the table "
                                 f"{self.table} (at least {m:.3g} m from every edge)")
        if math.dist(self.block_start, self.target) <= self.radius:
            raise WorldError(f"ArmPush: the block starts within radius={self.radius:g} of the "
                             f"target {self.target}; move the target or the block")
        if contact is None:  # the kinematics of the lattice, to find it
            contact = self._find_contact(PlanarArm(links, resolution=resolution, limit=limit))
        try:  # radius: PlanarArm avoids starts at its target; only the contact itself
            self.arm = PlanarArm(links, resolution=resolution, limit=limit, target=contact,
                                 radius=1e-9, speeds=speeds, locked=locked,
                                 start_range=start_range)
        except WorldError as e:
            raise WorldError(f"ArmPush (contact={tuple(contact)!r}): {e}") from None
        self.contact = self.arm.target
        arm = self.arm
        self.n_joints = arm.n_joints
        self.effectors = arm.effectors
        self.space = StateSpace(
            list(arm.space)
            + [StateVar("block_x", x0, x1, discrete=False, doc="block centre x, metres"),
               StateVar("block_y", y0, y1, discrete=False, doc="block centre y, metres"),
               StateVar("block_angle", -45.0, 45.0, discrete=False,
                        doc="block angle, degrees modulo a quarter turn, in [-45, 45)")])
        # the chain beyond joint i: how far a unit turn of joint i can move the finger
        self._beyond = tuple(sum(arm.links[i:]) for i in range(self.n_joints))
        self._rad = math.radians(arm.resolution)
        self._build_physics()
        super().__init__()
        self.state = (*self.contact, *self.block_start, 0.0)

    # -- construction ---------------------------------------------------------------------
    def _find_contact(self, probe: PlanarArm) -> State:
        """The lattice configuration whose finger is nearest the point where a push toward the
        target begins, without overlapping the block."""
        (bx, by), (tx, ty) = self.block_start, self.target
        d = math.dist(self.block_start, self.target)
        back = self._half_diagonal + self.effector_radius + _CONTACT_GAP
        aim = (bx - back * (tx - bx) / d, by - back * (ty - by) / d)
        clear = self._half_diagonal + self.effector_radius
        best, best_d = None, math.inf
        for q in itertools.product(range(-probe.limit, probe.limit + 1), repeat=probe.n_joints):
            p = probe.end_effector(q)
            gap = math.dist(p, aim)
            if gap < best_d and math.dist(p, self.block_start) > clear:
                best, best_d = q, gap
        if best is None or best_d > 2 * back:
            raise WorldError(f"ArmPush: no arm configuration puts the finger behind the block "
                             f"at {self.block_start} (the nearest is {best_d:.3g} m from "
                             f"{tuple(round(v, 3) for v in aim)}); move the block within reach")
        return tuple(best)

    def _build_physics(self) -> None:
        space = self._space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.iterations = 20
        space.collision_slop = OVERLAP_TOLERANCE / 4
        space.collision_bias = 1e-6  # overlap corrected fast: 1e-6 of it left after a second
        body = self._block = pymunk.Body()
        shape = self._block_shape = pymunk.Poly.create_box(body, (self.block_size,) * 2)
        shape.mass = self.block_mass
        shape.friction = 1.0  # pymunk multiplies the two shapes' frictions
        shape.elasticity = 0.0
        space.add(body, shape)
        normal = self.block_mass * _GRAVITY * self.friction
        slide = pymunk.PivotJoint(space.static_body, body, (0.0, 0.0), (0.0, 0.0))
        turn = pymunk.GearJoint(space.static_body, body, 0.0, 1.0)
        slide.max_bias, slide.max_force = 0.0, normal
        turn.max_bias, turn.max_force = 0.0, normal * _SQUARE_MEAN_RADIUS * self.block_size
        space.add(slide, turn)
        finger = self._finger = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        circle = pymunk.Circle(finger, self.effector_radius)
        circle.friction, circle.elasticity = self.contact_friction, 0.0
        space.add(finger, circle)
        x0, x1, y0, y1 = self.table
        r = _RIM_RADIUS
        corners = [(x0 - r, y0 - r), (x1 + r, y0 - r), (x1 + r, y1 + r), (x0 - r, y1 + r)]
        for a, b in zip(corners, corners[1:] + corners[:1]):
            rim = pymunk.Segment(space.static_body, a, b, r)
            rim.friction, rim.elasticity = 0.0, 0.0
            space.add(rim)

    # -- kinematics -----------------------------------------------------------------------
    def _finger_at(self, angles: Sequence[float]) -> tuple[float, float]:
        """The finger's centre for joint angles in lattice units, fractional ones included
        (PlanarArm tabulates only the lattice; the tests check the two agree there)."""
        x = y = phi = 0.0
        for link, a in zip(self.arm.links, angles):
            phi += a * self._rad
            x += link * math.cos(phi)
            y += link * math.sin(phi)
        return x, y

    def finger(self, state: Sequence[float]) -> tuple[float, float]:
        """The finger's centre in `state`, metres."""
        return self.arm.end_effector(state[:self.n_joints])

    def overlap(self, state: Sequence[float]) -> float:
        """How far, in metres, the finger reaches into the block in `state` (0: apart)."""
        return max(0.0, self.effector_radius - self._clearance(state))

    def _clearance(self, state: Sequence[float]) -> float:
        """Signed distance from the finger's centre to the block's outline in `state`."""
        self._place_block(state)
        return self._block_shape.point_query(self.finger(state)).distance

    # -- dynamics -------------------------------------------------------------------------
    def _place_block(self, state: Sequence[float]) -> None:
        n = self.n_joints
        block = self._block
        block.position = (state[n], state[n + 1])
        block.angle = math.radians(state[n + 2])
        block.velocity, block.angular_velocity = (0.0, 0.0), 0.0
        self._space.reindex_shapes_for_body(block)

    def _transition(self, state: State, effector: int) -> State:
        if not (isinstance(effector, (int, np.integer)) and 0 <= effector < len(self.effectors)):
            raise WorldError(f"arm-push has effectors 0..{len(self.effectors) - 1} (one per "
                             f"combination of +v/-v/0 per joint, e.g. "
                             f"{self.effectors[1].name!r}), got {effector!r}")
        n = self.n_joints
        q = tuple(state[:n])
        q_next = self.arm.model(q, effector)
        if q_next == q:
            return tuple(state)
        bound = self._rad * sum(abs(b - a) * r for a, b, r in zip(q, q_next, self._beyond))
        centre = (state[n], state[n + 1])
        # a path of length <= bound from A to B stays in the ellipse |x-A| + |x-B| <= bound
        if (math.dist(self.arm.end_effector(q), centre) + math.dist(self.arm.end_effector(q_next),
                                                                    centre)
                > bound + 2 * (self.effector_radius + self._half_diagonal)):
            return (*q_next, *state[n:])
        return self._push(state, q, q_next, bound)

    def _push(self, state: State, q: State, q_next: State, bound: float) -> State:
        """Simulate a move that may touch the block; refuse it if the block would be squeezed.

        Substeps before the finger first comes within one substep's advance of touching the
        block are not simulated: the block is at rest and untouched until then, so they would
        change nothing (exact, and most of a move's substeps)."""
        space, block, finger = self._space, self._block, self._finger
        n = self.n_joints
        bx, by = state[n], state[n + 1]
        substeps = max(1, math.ceil(bound / self.max_substep_travel))
        dt = self.step_time / substeps
        near = self.effector_radius + self._half_diagonal + self.max_substep_travel
        query = self._block_shape.point_query
        # a free block never lets the finger in deeper than one substep's advance
        jammed = self.max_substep_travel + OVERLAP_TOLERANCE
        px, py = self._finger_at(q)
        started = False
        for k in range(1, substeps + 1):
            f = k / substeps
            x, y = self._finger_at([a + (b - a) * f for a, b in zip(q, q_next)])
            if not started:
                if math.hypot(x - bx, y - by) > near:
                    px, py = x, y
                    continue
                started = True
                self._place_block(state)
                space.remove(self._block_shape)  # clears cached contacts: a pure transition
                space.add(self._block_shape)
                finger.position = (px, py)
            finger.velocity = ((x - px) / dt, (y - py) / dt)
            space.step(dt)
            finger.position = (x, y)  # exactly on the arc, with no integration drift
            px, py = x, y
            if self.effector_radius - query((x, y)).distance > jammed:
                return tuple(state)  # squeezed against the rim: the move is refused
        if not started:
            return (*q_next, *state[n:])
        finger.velocity = (0.0, 0.0)
        for _ in range(_SETTLE_STEPS):
            # at rest, and out of the finger (a free block is pushed out of an overlap the
            # last substep left, by the contact's bias, within a few settle steps)
            if (block.velocity.length < _REST_SPEED and abs(block.angular_velocity) < _REST_SPIN
                    and self.effector_radius - query(finger.position).distance <= OVERLAP_TOLERANCE):
                break
            space.step(_SETTLE_DT)
        bx, by = block.position
        angle = (math.degrees(block.angle) + 45.0) % 90.0 - 45.0
        if not all(map(math.isfinite, (bx, by, angle))):
            raise WorldError(f"arm-push: the block's pose became non-finite ({bx}, {by}, "
                             f"{angle}) moving the arm from {q} to {q_next}")
        x0, x1, y0, y1 = self.table
        if (self.effector_radius - query(finger.position).distance > OVERLAP_TOLERANCE
                or not (x0 <= bx <= x1 and y0 <= by <= y1)):
            return tuple(state)  # pressed into the block at rest against the rim: refused
        return (*q_next, float(bx), float(by), float(angle))

    def _sample_start(self, rng: np.random.Generator) -> State:
        clear = self.effector_radius + OVERLAP_TOLERANCE
        block = (*self.block_start, 0.0)
        for _ in range(1000):
            q = self.arm.reset(rng)
            state = (*q, *block)
            if self._clearance(state) > clear:
                return state
        raise WorldError(f"ArmPush: no start without the finger on the block in 1,000 draws "
                         f"(start_range={self.arm.start_range}); use a larger start_range")

    def set_state(self, state: Sequence[float]) -> State:
        """Make `state` current (validated; the joints must be lattice integers and the finger
        must not overlap the block by more than `OVERLAP_TOLERANCE`)."""
        self.space.validate(state)
        if any(v != int(v) for v in state[:self.n_joints]):
            raise WorldError(f"arm-push joint angles must be lattice integers, got "
                             f"{tuple(state[:self.n_joints])}")
        if self.overlap(state) > OVERLAP_TOLERANCE:
            raise WorldError(f"arm-push state {tuple(state)}: the finger overlaps the block by "
                             f"{self.overlap(state):.4g} m (tolerance {OVERLAP_TOLERANCE:g})")
        self.state = (*(int(v) for v in state[:self.n_joints]),
                      *(float(v) for v in state[self.n_joints:]))
        return self.state

    # -- goals ----------------------------------------------------------------------------
    @property
    def default_goal(self) -> GoalValues:
        """The task's goal: the block's centre within `radius` of the target."""
        return {"block_x": self.target[0], "block_y": self.target[1]}

    def goal_holds(self, state: Sequence[float], goal: GoalValues) -> bool:
        n = self.n_joints
        gx, gy = goal.get("block_x"), goal.get("block_y")
        if gx is not None and gy is not None:
            if math.hypot(state[n] - gx, state[n + 1] - gy) > self.radius:
                return False
        elif gx is not None and abs(state[n] - gx) > self.radius:
            return False
        elif gy is not None and abs(state[n + 1] - gy) > self.radius:
            return False
        for name, value in goal.items():
            if name in ("block_x", "block_y"):
                continue
            if name == "block_angle":
                if abs((state[n + 2] - value + 45.0) % 90.0 - 45.0) > self.angle_tolerance:
                    return False
            elif name in self.arm.space:
                if state[self.space.index(name)] != value:
                    return False
            else:
                raise WorldError(f"arm-push goal variable {name!r} is not one of "
                                 f"{self.space.names}")
        return True

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> None:
        """None: no exact oracle exists for pushing (see the module docstring)."""
        return None

    # -- rendering ------------------------------------------------------------------------
    def figure(self, trajectory: Sequence[Sequence[float]] | None = None):
        """A matplotlib `Figure` of the table from above: the arm, its finger, the block, the
        target disc and, if given, the block's path over a trajectory of states."""
        from matplotlib.figure import Figure
        from matplotlib.patches import Circle, Polygon, Rectangle

        n = self.n_joints
        fig = Figure(figsize=(5, 5))
        ax = fig.add_subplot()
        x0, x1, y0, y1 = self.table
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="wheat", zorder=0))
        ax.add_patch(Circle(self.target, self.radius, fill=False, ls="--", color="tab:green",
                            label="target"))
        if trajectory is not None and len(trajectory):
            path = np.array([(s[n], s[n + 1]) for s in trajectory])
            ax.plot(path[:, 0], path[:, 1], color="tab:blue", lw=1, label="block path")
        s = self.state
        half, a = self.block_size / 2, math.radians(s[n + 2])
        c, si = math.cos(a), math.sin(a)
        corners = [(s[n] + c * u - si * v, s[n + 1] + si * u + c * v)
                   for u, v in ((-half, -half), (half, -half), (half, half), (-half, half))]
        ax.add_patch(Polygon(corners, color="tab:brown", label="block"))
        joints = [(0.0, 0.0)] + [self._finger_at(s[:k + 1]) for k in range(n)]
        pts = np.array(joints)
        ax.plot(pts[:, 0], pts[:, 1], "-o", color="dimgray", lw=3, ms=4, label="arm")
        ax.add_patch(Circle(joints[-1], self.effector_radius, color="tab:red", zorder=3))
        ax.set_xlim(x0 - 0.05, x1 + 0.05)
        ax.set_ylim(y0 - 0.05, y1 + 0.05)
        ax.set_aspect("equal")
        ax.set_title("ArmPush")
        return fig

    def __repr__(self) -> str:
        a = self.arm
        return (f"ArmPush(links={a.links}, resolution={a.resolution:g}, limit={a.limit}, "
                f"block={self.block_start}, target={self.target}, radius={self.radius:g}, "
                f"block_size={self.block_size:g}, effector_radius={self.effector_radius:g}, "
                f"table={self.table}, speeds={a.speeds}, locked={a.locked}, "
                f"start_range={a.start_range}, contact={self.contact})")
