"""`RodPositioning`: the rod-positioning task of Konidaris & Barto (2006), after Moore & Atkeson.

A rod of length `rod_length` lies in a square `size` x `size` workspace with rectangular
obstacles. Its state is its base point on the unit lattice and its orientation in 10-degree
steps; the agent moves the rod one unit along its axis either way or rotates it 10 degrees
either way, until the rod's tip touches the target. Five beacons emit signals that the tip
senses: the agent-space of the learned shaping function (`hierarl.shaping`).

The paper's text is silent on several points; these are the decisions, and why:

* **Axis moves at a non-axis angle.** The base stays on the integer lattice (so that the
  problem-space is a finite table, as in the paper's "unit x and y coordinates"): a move along
  the axis at angle `theta` goes to the one of the eight lattice neighbours whose direction is
  nearest `theta`, i.e. direction `45 * round(theta / 45)` degrees. Angles are multiples of 10
  and never fall on a tie (22.5 + 45 k). So at 0 +- 20 degrees the rod moves (+1, 0), at 30..60
  degrees (+1, +1), and so on; a diagonal move is sqrt(2) units. The rod keeps its exact angle.
* **Geometry and collisions.** The rod is the segment from its base `(x, y)` to its tip
  `(x, y) + rod_length * (cos theta, sin theta)`. Obstacles are closed axis-aligned
  rectangles with integer corners; the walls are the workspace boundary. A pose is free when
  the whole segment is inside `[0, size]^2` (lying along a wall is allowed) and meets no
  obstacle, edges included: touching an obstacle is a collision, so an obstacle that touches a
  wall or another obstacle leaves no zero-width gap for the (infinitely thin) rod to slide
  through. A move is legal when every pose it sweeps through is free; the sweep is checked at
  the destination and at intermediate poses, 8 along a translation (at most 0.18 units apart)
  and 5 along a rotation (2 degrees apart). A blocked move leaves the state unchanged.
* **Goal.** The target is a point; the tip touches it when it is within `goal_radius`
  (default 1.0, about the largest tip displacement of one move, so every target is reachable
  where the rod fits) of it. Goals are `{"target_x": tx, "target_y": ty}`; the default goal is
  the task's target.
* **Reward.** -1 per action and +1000 on the action that reaches the goal (it replaces the -1),
  which ends the episode: `step_reward` and `goal_reward`. The world states them; the learner
  (`SarsaLambda`) is given them.
* **Beacons.** Each beacon's signal is `max(0, 1 - (d / 60)^2)` at Euclidean distance `d`
  ("drops off with the square of the distance from 1 at the beacon to 0 at 60 units").
  `agent_space(state)` is the five signals at the rod's tip; `agent_space_ahead(state)` is,
  for each action, the five signals at the tip of the pose that action aims at (obstacles
  ignored: a sensor reads the place, not whether the rod can get there). That is the paper's
  "gradient sensor array that can detect the values of each of these signals at the adjacent
  state in each action direction".

Every transition, tip and sensor reading is computed once, vectorised, when the task is built,
so `step` is a table lookup; the tests check the table against a scalar, pose-by-pose
computation of the same geometry. The oracle `min_steps` is a breadth-first search over that
table, and `generate_rod_task` draws seeded tasks with the paper's two beacon layouts.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from typing import Literal

import numpy as np

from hierarl.errors import WorldError
from hierarl.state import StateSpace, StateVar
from hierarl.worlds.base import Effector, GoalValues, State, World

__all__ = ["RodPositioning", "generate_rod_task", "rod_walls", "BEACON_LAYOUTS", "beacon_signal"]

ANGLES = 36
"""Orientations: multiples of 10 degrees."""

BEACON_RANGE = 60.0
"""Distance at which a beacon's signal has fallen to 0."""

N_BEACONS = 5

BEACON_LAYOUTS = ("homing", "triangle")
"""`homing`: beacon 0 on the target, the rest anywhere. `triangle`: beacon 0 on the left edge
level with the target, beacon 1 on the top edge above it, beacon 2 on the right edge level with
it, the other two anywhere."""

# effector numbers, in the order of RodPositioning.effectors
_FORWARD, _BACKWARD, _CCW, _CW = range(4)
_KING = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))
_TRANSLATION_SAMPLES = 8
_ROTATION_SAMPLES = 5
_EPS = 1e-9
_GOAL_KEYS = frozenset({"target_x", "target_y"})


def _unit(degrees: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin, rounded so that axis angles give exact 0 and 1 (a rod at 90 degrees along a
    lattice line must touch an obstacle's edge, not graze its interior by 1e-16)."""
    rad = np.deg2rad(degrees)
    return np.round(np.cos(rad), 12), np.round(np.sin(rad), 12)


def _axis_step(angle_index: int) -> tuple[int, int]:
    """The lattice neighbour an axis move at `angle_index * 10` degrees goes to (forward)."""
    return _KING[round(angle_index * 10 / 45) % 8]


def beacon_signal(points: np.ndarray, beacons: np.ndarray) -> np.ndarray:
    """Signals `max(0, 1 - (d / 60)^2)` of every beacon at every point: shape (..., n_beacons)."""
    d2 = ((points[..., None, :] - beacons) ** 2).sum(axis=-1)
    return np.maximum(0.0, 1.0 - d2 / BEACON_RANGE ** 2)


def _segments_free(x0, y0, x1, y1, size: int, obstacles: np.ndarray) -> np.ndarray:
    """True where segment (x0, y0)-(x1, y1) is inside the workspace (walls may be touched) and
    misses every closed obstacle (Liang-Barsky clipping against each rectangle), elementwise."""
    inside = ((np.minimum(x0, x1) >= -_EPS) & (np.maximum(x0, x1) <= size + _EPS)
              & (np.minimum(y0, y1) >= -_EPS) & (np.maximum(y0, y1) <= size + _EPS))
    dx, dy = x1 - x0, y1 - y0
    for ox0, oy0, ox1, oy1 in obstacles:
        t0 = np.zeros_like(dx)
        t1 = np.ones_like(dx)
        hit = np.ones(dx.shape, dtype=bool)
        for p, q in ((-dx, x0 - ox0), (dx, ox1 - x0), (-dy, y0 - oy0), (dy, oy1 - y0)):
            parallel = np.abs(p) < _EPS
            hit &= ~(parallel & (q < -_EPS))
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
            t0 = np.where(~parallel & (p < 0), np.maximum(t0, r), t0)
            t1 = np.where(~parallel & (p > 0), np.minimum(t1, r), t1)
        inside &= ~(hit & (t1 - t0 >= -_EPS))
    return inside


class RodPositioning(World):
    """Maneuver a rod on a lattice, past obstacles, until its tip touches the target.

    Parameters
    ----------
    size : int >= 2
        The workspace is `[0, size]^2`; the base takes integer coordinates 0..size.
    obstacles : sequence of (x0, y0, x1, y1)
        Integer rectangles with x0 < x1 and y0 < y1 inside the workspace (closed sets).
    start : (x, y, angle_index) or None
        The start pose (every episode starts here, as in the paper); must be free. None: the
        first free pose in (x, y, angle) order.
    target : (tx, ty) or None
        The point the tip must touch; None: `(size - 3, size - 3)`.
    beacons : five (bx, by) points
        Beacon positions (anywhere in the workspace).
    rod_length : float > 0
        Length of the rod (default 3; the paper does not give it).
    goal_radius : float > 0
        The tip touches the target within this distance (default 1).

    State variables: `x`, `y` (base, 0..size), `angle` (0..35, units of 10 degrees).
    Effectors: `forward`, `backward` (one lattice unit along the axis, see the module
    docstring), `ccw`, `cw` (10 degrees counter-clockwise / clockwise, about the base).
    """

    name = "rod"
    step_reward = -1.0
    goal_reward = 1000.0
    agent_space_names = tuple(f"beacon{i}" for i in range(N_BEACONS))

    def __init__(self, size: int = 20, obstacles: Sequence[Sequence[int]] = (),
                 start: Sequence[int] | None = (2, 2, 0), target: Sequence[float] | None = None,
                 beacons: Sequence[Sequence[float]] | None = None, *,
                 rod_length: float = 3.0, goal_radius: float = 1.0):
        if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 2:
            raise WorldError(f"RodPositioning.size must be an integer >= 2, got {size!r}")
        self.size = int(size)
        for field, v in (("rod_length", rod_length), ("goal_radius", goal_radius)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise WorldError(f"RodPositioning.{field} must be a finite number > 0, got {v!r}")
        self.rod_length, self.goal_radius = float(rod_length), float(goal_radius)
        self.obstacles = tuple(self._check_obstacle(i, o) for i, o in enumerate(obstacles))
        if target is None:
            target = (float(max(self.size - 3, 0)),) * 2
        self.target = self._check_point("target", target)
        if beacons is None:
            beacons = [self.target] + [(0.0, 0.0)] * (N_BEACONS - 1)
        if len(beacons) != N_BEACONS:
            raise WorldError(f"RodPositioning.beacons must be {N_BEACONS} (x, y) points, "
                             f"got {len(beacons)}")
        self.beacons = tuple(self._check_point(f"beacons[{i}]", b) for i, b in enumerate(beacons))
        self.space = StateSpace([
            StateVar("x", 0, self.size, doc="base x on the unit lattice"),
            StateVar("y", 0, self.size, doc="base y on the unit lattice"),
            StateVar("angle", 0, ANGLES - 1, doc="orientation, units of 10 degrees"),
        ])
        self.effectors = tuple(Effector(n, i, d) for i, (n, d) in enumerate([
            ("forward", "one lattice unit toward the tip (nearest of the 8 neighbours)"),
            ("backward", "one lattice unit away from the tip"),
            ("ccw", "rotate 10 degrees counter-clockwise about the base"),
            ("cw", "rotate 10 degrees clockwise about the base"),
        ]))
        self._build_tables()
        super().__init__()
        if start is None:
            free = np.flatnonzero(self._free)
            if not free.size:
                raise WorldError("RodPositioning: the rod fits nowhere in this workspace")
            start = self._states[free[0]]
        self._place_start(start)

    def _place_start(self, start: Sequence[int]) -> None:
        start = tuple(int(v) for v in start)
        self.space.validate(start)
        if not self._free[self._row(start)]:
            raise WorldError(f"RodPositioning.start {start} collides with an obstacle or a wall")
        self.start = start
        self.set_state(start)

    # -- construction -------------------------------------------------------------------
    def _check_obstacle(self, i: int, o: Sequence[int]) -> tuple[int, int, int, int]:
        ok = len(o) == 4 and all(float(v).is_integer() for v in o)
        if ok:
            x0, y0, x1, y1 = (int(v) for v in o)
            ok = 0 <= x0 < x1 <= self.size and 0 <= y0 < y1 <= self.size
        if not ok:
            raise WorldError(f"RodPositioning.obstacles[{i}] must be integers (x0, y0, x1, y1) "
                             f"with 0 <= x0 < x1 <= {self.size} and 0 <= y0 < y1 <= {self.size}, "
                             f"got {tuple(o)}")
        return x0, y0, x1, y1

    def _check_point(self, field: str, p: Sequence[float]) -> tuple[float, float]:
        if not (len(p) == 2 and all(math.isfinite(float(v)) and 0 <= float(v) <= self.size
                                    for v in p)):
            raise WorldError(f"RodPositioning.{field} must be a point (x, y) in "
                             f"[0, {self.size}]^2, got {tuple(p)}")
        return float(p[0]), float(p[1])

    def _row(self, state: Sequence[int]) -> int:
        x, y, a = state
        return (int(x) * (self.size + 1) + int(y)) * ANGLES + int(a)

    def _build_tables(self) -> None:
        """Every pose's freedom and tip, every move's target pose, sweep and sensor reading."""
        n = self.size + 1
        xs, ys, ks = np.meshgrid(np.arange(n), np.arange(n), np.arange(ANGLES), indexing="ij")
        x, y, k = xs.ravel().astype(float), ys.ravel().astype(float), ks.ravel()
        self.n_states = x.size
        obstacles = np.array(self.obstacles, dtype=float).reshape(-1, 4)
        L = self.rod_length

        def free(bx, by, degrees):
            c, s = _unit(degrees)
            return _segments_free(bx, by, bx + L * c, by + L * s, self.size, obstacles)

        self._free = free(x, y, 10.0 * k)
        c, s = _unit(10.0 * k)
        self._tips = np.stack([x + L * c, y + L * s], axis=1)
        step = np.array([_axis_step(i) for i in range(ANGLES)], dtype=float)[k]
        nxt = np.empty((self.n_states, 4), dtype=np.int64)
        aimed = np.empty((self.n_states, 4, 2))
        rows = np.arange(self.n_states)
        for e, sign in ((_FORWARD, 1.0), (_BACKWARD, -1.0)):
            dx, dy = sign * step[:, 0], sign * step[:, 1]
            ok = self._free.copy()
            for j in range(1, _TRANSLATION_SAMPLES + 1):
                f = j / _TRANSLATION_SAMPLES
                ok &= free(x + f * dx, y + f * dy, 10.0 * k)
            tx, ty = x + dx, y + dy
            aimed[:, e] = self._tips + np.stack([dx, dy], axis=1)
            inside = (tx >= 0) & (tx <= self.size) & (ty >= 0) & (ty <= self.size)
            target_row = ((np.clip(tx, 0, self.size) * n + np.clip(ty, 0, self.size))
                          .astype(np.int64) * ANGLES + k)
            nxt[:, e] = np.where(ok & inside, target_row, rows)
        for e, sign in ((_CCW, 1), (_CW, -1)):
            ok = self._free.copy()
            for j in range(1, _ROTATION_SAMPLES + 1):
                ok &= free(x, y, 10.0 * k + sign * 10.0 * j / _ROTATION_SAMPLES)
            k2 = (k + sign) % ANGLES
            c2, s2 = _unit(10.0 * k2)
            aimed[:, e] = np.stack([x + L * c2, y + L * s2], axis=1)
            nxt[:, e] = np.where(ok, rows - k + k2, rows)
        self._next = nxt
        self._next_list = nxt.tolist()
        self._states = [(int(a), int(b), int(c)) for a, b, c in zip(xs.ravel(), ys.ravel(), k)]
        beacons = np.array(self.beacons)
        self._sense = beacon_signal(self._tips, beacons)
        self._sense_ahead = beacon_signal(aimed, beacons)
        self._at_target = (np.hypot(self._tips[:, 0] - self.target[0],
                                    self._tips[:, 1] - self.target[1])
                           <= self.goal_radius + _EPS) & self._free

    # -- the World protocol ---------------------------------------------------------------
    @property
    def default_goal(self) -> GoalValues:
        """The task's own goal: the tip touches the target."""
        return {"target_x": self.target[0], "target_y": self.target[1]}

    def _transition(self, state: State, effector: int) -> State:
        if not (isinstance(effector, (int, np.integer)) and 0 <= effector < 4):
            raise WorldError(f"rod has effectors 0..3 ({[e.name for e in self.effectors]}), "
                             f"got {effector!r}")
        return self._states[self._next_list[self._row(state)][effector]]

    def _sample_start(self, rng: np.random.Generator) -> State:
        return self.start

    def reset(self, rng: np.random.Generator) -> State:
        self._i = self._row(self.start)
        return super().reset(rng)

    def set_state(self, state: Sequence[float]) -> State:
        self.space.validate(state)
        i = self._row(state)
        if not self._free[i]:
            raise WorldError(f"rod pose {tuple(state)} collides with an obstacle or a wall")
        self._i, self.state = i, self._states[i]
        return self.state

    def step(self, effector: int) -> State:
        try:
            self._i = i = self._next_list[self._i][effector]
        except (IndexError, TypeError):
            self._transition(self.state, effector)  # raises the WorldError naming the effectors
            raise
        self.state = s = self._states[i]
        return s

    def goal_holds(self, state: Sequence[float], goal: GoalValues) -> bool:
        """The tip within `goal_radius` of `(goal["target_x"], goal["target_y"])`."""
        if goal.keys() != _GOAL_KEYS:
            raise WorldError(f"rod goals are {{'target_x': x, 'target_y': y}}, got {dict(goal)}")
        if goal["target_x"] == self.target[0] and goal["target_y"] == self.target[1]:
            return bool(self._at_target[self._row(state)])
        tip = self._tips[self._row(state)]
        return bool(math.hypot(tip[0] - goal["target_x"], tip[1] - goal["target_y"])
                    <= self.goal_radius + _EPS)

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> int | None:
        """Breadth-first search over the transition table (whole frontier per numpy pass)."""
        if dict(goal) != self.default_goal:
            return self.bfs_min_steps(state, goal)
        depth = self.goal_depths()[self._row(state)]
        return None if depth < 0 else int(depth)

    def goal_depths(self) -> np.ndarray:
        """Steps to the target from every pose (-1: unreachable), one backward BFS, cached."""
        if getattr(self, "_depths", None) is None:
            src = np.repeat(np.arange(self.n_states), 4)
            dst = self._next.ravel()
            moved = src != dst
            src, dst = src[moved], dst[moved]
            order = np.argsort(dst, kind="stable")
            preds, starts = src[order], np.searchsorted(dst[order], np.arange(self.n_states + 1))
            depth = np.full(self.n_states, -1, dtype=np.int64)
            frontier = np.flatnonzero(self._at_target)
            depth[frontier] = 0
            d = 0
            while frontier.size:
                d += 1
                lo, hi = starts[frontier], starts[frontier + 1]
                counts = hi - lo
                idx = np.repeat(lo - np.cumsum(counts) + counts, counts) + np.arange(counts.sum())
                cand = np.unique(preds[idx])
                frontier = cand[depth[cand] < 0]
                depth[frontier] = d
            self._depths = depth
        return self._depths

    def goal_states(self, goal: GoalValues) -> np.ndarray:
        """Every free pose whose tip touches `goal`'s point, as rows (x, y, angle)."""
        if goal.keys() != _GOAL_KEYS:
            raise WorldError(f"rod goals are {{'target_x': x, 'target_y': y}}, got {dict(goal)}")
        if goal["target_x"] == self.target[0] and goal["target_y"] == self.target[1]:
            mask = self._at_target
        else:
            mask = (np.hypot(self._tips[:, 0] - goal["target_x"],
                             self._tips[:, 1] - goal["target_y"])
                    <= self.goal_radius + _EPS) & self._free
        return np.array(self._states, dtype=np.int64)[mask]

    def start_states(self) -> Iterator[State]:
        """Every state the start distribution can produce: the task's one start pose."""
        yield self.start

    # -- agent-space --------------------------------------------------------------------
    def agent_space(self, state: Sequence[float]) -> np.ndarray:
        """The five beacon signals at the tip of `state` (read-only view)."""
        return self._sense[self._row(state)]

    def agent_space_ahead(self, state: Sequence[float]) -> np.ndarray:
        """For each effector, the five signals at the tip of the pose it aims at: (4, 5)."""
        return self._sense_ahead[self._row(state)]

    def tip(self, state: Sequence[float]) -> tuple[float, float]:
        """The tip's position in `state`."""
        t = self._tips[self._row(state)]
        return float(t[0]), float(t[1])

    def pose_free(self, state: Sequence[float]) -> bool:
        """True when the rod in `state` is inside the walls and clear of every obstacle."""
        return bool(self._free[self._row(state)])

    def __repr__(self) -> str:
        return (f"RodPositioning(size={self.size}, obstacles={list(self.obstacles)}, "
                f"start={self.start}, target={self.target}, beacons={list(self.beacons)}, "
                f"rod_length={self.rod_length}, goal_radius={self.goal_radius})")


def generate_rod_task(rng: np.random.Generator, size: int,
                      layout: Literal["homing", "triangle"] = "homing", *,
                      n_obstacles: int | None = None, rod_length: float = 3.0,
                      goal_radius: float = 1.0, min_start_steps: int | None = None,
                      walls: int = 0, gap: int = 1, attempts: int = 200) -> RodPositioning:
    """A random solvable task drawn only from `rng`.

    Obstacles: `n_obstacles` (default `size // 5`) rectangles with sides 1..max(2, size // 6) at
    uniform integer positions. Target: a uniform lattice point outside every obstacle. Start: a
    uniform free pose from which BFS reaches the target in at least `min_start_steps` (default
    `size // 2`) steps. Beacons by `layout` (`BEACON_LAYOUTS`). A draw that fails any condition
    is redrawn; after `attempts` failures a `WorldError` says which sizes to try.

    `walls` > 0 adds that many walls (`rod_walls`): the workspace becomes a serpentine of
    `walls + 1` chambers joined by gaps `gap` units wide, the start is drawn in the bottom
    chamber and the target in the top one, so the rod crosses every chamber and, where the gap
    is narrower than the rod, turns to pass each gap end-on. `walls = 0` draws exactly the tasks
    it drew before the option existed (the same numbers from `rng`, in the same order).
    """
    if layout not in BEACON_LAYOUTS:
        raise WorldError(f"generate_rod_task: layout must be one of {BEACON_LAYOUTS}, got {layout!r}")
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 4:
        raise WorldError(f"generate_rod_task: size must be an integer >= 4, got {size!r}")
    n_obstacles = size // 5 if n_obstacles is None else n_obstacles
    if isinstance(n_obstacles, bool) or not isinstance(n_obstacles, (int, np.integer)) or n_obstacles < 0:
        raise WorldError(f"generate_rod_task: n_obstacles must be an integer >= 0, got {n_obstacles!r}")
    min_start_steps = size // 2 if min_start_steps is None else min_start_steps
    fixed = rod_walls(size, walls, gap)
    # the start's chamber ends below the first wall, the target's begins above the last
    start_top = fixed[0][1] if fixed else size
    target_bottom = fixed[-1][3] if fixed else 0
    side = max(2, size // 6)
    for _ in range(attempts):
        obstacles = []
        for _ in range(n_obstacles):
            w, h = (int(v) for v in rng.integers(1, side + 1, size=2))
            x0, y0 = int(rng.integers(0, size - w + 1)), int(rng.integers(0, size - h + 1))
            obstacles.append((x0, y0, x0 + w, y0 + h))
        obstacles += fixed
        tx, ty = (int(v) for v in rng.integers((0, target_bottom), size + 1, size=2))
        if any(x0 < tx < x1 and y0 < ty < y1 for x0, y0, x1, y1 in obstacles):
            continue
        others = [tuple(float(v) for v in p) for p in rng.uniform(0, size, size=(N_BEACONS, 2))]
        if layout == "homing":
            beacons = [(float(tx), float(ty))] + others[1:]
        else:
            beacons = [(0.0, float(ty)), (float(tx), float(size)), (float(size), float(ty))] + others[3:]
        start = (int(rng.integers(0, size + 1)), int(rng.integers(0, start_top + 1)),
                 int(rng.integers(0, ANGLES)))
        try:
            world = RodPositioning(size, obstacles, None, (tx, ty), beacons,
                                   rod_length=rod_length, goal_radius=goal_radius)
        except WorldError:  # no free pose at all
            continue
        if not world.pose_free(start) or world.goal_depths()[world._row(start)] < max(min_start_steps, 1):
            continue
        world._place_start(start)
        return world
    raise WorldError(f"generate_rod_task: no solvable {size}x{size} task with {n_obstacles} "
                     f"obstacles and {walls} walls (gap {gap}) in {attempts} draws; use fewer "
                     f"obstacles or walls, a wider gap or a larger size")


def rod_walls(size: int, walls: int, gap: int) -> list[tuple[int, int, int, int]]:
    """`walls` horizontal walls, 1 unit thick, at evenly spaced heights across a `size`-wide
    workspace, each open by a gap `gap` units wide at its right end (the first, lowest wall),
    then its left, and so on: a serpentine in which a rod travels the whole width of every
    chamber. Chambers must be at least 2 units high (`WorldError` otherwise)."""
    for field, v, lo in (("walls", walls, 0), ("gap", gap, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise WorldError(f"generate_rod_task: {field} must be an integer >= {lo}, got {v!r}")
    if walls and not gap < size:
        raise WorldError(f"generate_rod_task: gap must be below the size {size}, got {gap}")
    heights = [round((i + 1) * size / (walls + 1)) for i in range(walls)]
    low = [b - a - 1 for a, b in zip([-1] + heights, heights + [size])]  # the chambers' heights
    if walls and min(low) < 2:
        raise WorldError(f"generate_rod_task: {walls} walls leave chambers {min(low)} units high "
                         f"in a {size}x{size} workspace; at most {(size - 2) // 3} walls fit")
    return [(0, y, size - gap, y + 1) if i % 2 == 0 else (gap, y, size, y + 1)
            for i, y in enumerate(heights)]
