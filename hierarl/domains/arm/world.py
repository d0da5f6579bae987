"""`PlanarArm`: an n-link planar arm reaching a target, after the curriculum thesis (seed 002).

The thesis drives a jointed arm by per-joint velocity actions, "+v, -v or 0 for each joint",
one output head per joint, all joints moving together; the task is to bring the end effector
within 5 cm of a target. This world keeps exactly that action structure on a lattice of joint
angles, so that a tabular learner, a hierarchy and the planner can all act in it and the
oracle is exact. The decisions, and why:

* **Kinematics.** Joint `i` has angle `q_i * resolution` degrees relative to link `i - 1`
  (joint 0 relative to the x axis); link `i` has length `links[i]` metres; the base is at the
  origin. The end effector is the forward kinematics
  `sum_i links[i] * (cos phi_i, sin phi_i)` with `phi_i = resolution * (q_0 + ... + q_i)`.
  The arm is a kinematic chain with no masses: a velocity action is a joint displacement per
  step, as in the thesis's position-controlled simulation.
* **Actions.** One effector per combination of per-joint actions, the product over joints of
  (+v, -v, 0): `3 ** n` effectors, named by one symbol per joint (`"+-0"`: joint 0 up, joint 1
  down, joint 2 held); effector 0 holds every joint. Joint `i` moves by `speeds[i]` lattice
  units per step.
* **Joint limits.** `q_i` stays in `[-limit, limit]`; a joint whose move would pass its limit
  stays where it is while the others move (the gripper's rule: a move past a bound is a no-op,
  per joint). Nothing else obstructs: the links may cross each other (a planar arm's links sit
  in different layers), and there are no obstacles.
* **Goal.** Reaching: `{"target_x": x, "target_y": y}` holds when the end effector is within
  `radius` (default 0.05 m, the thesis's 5 cm) of the point; the default goal is the task's
  target, the end effector at the target configuration `target`. A joint-space goal
  `{"q0": a, ...}` (any subset of the joints) holds when those joints are at those angles: the
  goal of the per-joint activities and of the planner.
* **Curricula** (the thesis's three), as constructor parameters, each changing the task and
  never the state space or the effectors, so a learner carries everything over between
  sub-tasks (`TrialRun.retarget`):
  `locked` joints do not move (their speed is 0; they start and stay at their target angle, so
  the target stays reachable with the others: the increasing-joints curriculum unlocks them in
  turn); `speeds` set how far a joint moves per step (the decreasing-speed curriculum); and
  `start_range` bounds how far, in lattice units per joint, a start is drawn from the target
  configuration (the closer-start curriculum; None: anywhere within the limits).
  `start` fixes one initial configuration instead (the thesis's protocol: every episode
  begins there); a locked joint then never leaves its *initial* angle, as in the thesis's
  increasing-joints curriculum, and the target point may be out of reach until it is unlocked.
* **Starts.** Joint `i` starts at `target_i + speeds[i] * m_i` for a uniform integer `m_i`
  with the start inside the limits and `|start_i - target_i| <= start_range`, and never on the
  goal: on the target's own residue class modulo the speed, so that every start can reach the
  target configuration exactly whatever the speed.
* **Oracle.** With nothing to obstruct, the joints move independently and simultaneously, so
  the fewest steps from `q` to a configuration `c` is the Chebyshev distance in joint steps,
  `max_i |c_i - q_i| / speeds[i]`, where every `c_i - q_i` is a multiple of the speed
  (unreachable otherwise; a locked joint must already be there). For a joint goal that is the
  answer; for a reaching goal it is minimised over every lattice configuration whose end
  effector is within the radius (one vectorised pass over those configurations: for the
  target, precomputed with the kinematics, and its answers remembered per state and joint
  moves; for another point, found by a pass over the kinematics). Both are exact on the
  lattice; the tests check them against a breadth-first search over `_transition`.
* **Shared tables.** The precomputed kinematics (every configuration's end effector) and the
  target's goal set are a pure function of the geometry (`links`, `resolution`, `limit`;
  `target`, `radius`), read-only, and shared: by every arm of one geometry in a process (a
  curriculum's stage worlds differ only in speeds, locks and starts) and by every copy of an
  arm (an evaluation probe deep-copies the learner and its world at every test point), and
  pickled as their geometry, not their contents. On a lattice of millions of configurations,
  copying the tables per test point, or turning the goal mask into an array per oracle call,
  cost more than the learning itself.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Iterator, Sequence

import numpy as np

from hierarl.errors import WorldError
from hierarl.state import StateSpace, StateVar
from hierarl.worlds.base import Effector, GoalValues, State, World

__all__ = ["PlanarArm"]

MAX_CONFIGURATIONS = 20_000_000
"""Largest joint lattice whose kinematics `PlanarArm` precomputes: per configuration 16 bytes
of end effector, 2 per joint of angles and 1 of goal flag, so 20 M configurations of 4 joints
are ~500 MB, once per process (shared: see the module docstring), built in ~5 CPU seconds."""

_MEMO = 100_000
"""Most start states whose shortest path to the target `PlanarArm` remembers per geometry."""

_REACH_KEYS = frozenset({"target_x", "target_y"})
_SYMBOL = {1: "+", -1: "-", 0: "0"}
_EPS = 1e-9


_CHUNK = 1 << 20
"""Configurations per block when the kinematics are computed (bounds the temporaries)."""


class _Lattice:
    """Every configuration of one arm geometry (`grid`, rows in lexicographic order) and its
    end effector (`tips`): read-only, shared by every arm of the geometry and its copies.
    `_Lattice(links, resolution, limit)` is this process's table of that geometry (built on
    first use), which is also how a pickle holds one: by its geometry, not its contents."""

    __slots__ = ("key", "grid", "tips", "strides")

    def __new__(cls, links: tuple[float, ...], resolution: float, limit: int) -> "_Lattice":
        return _lattice(tuple(links), float(resolution), int(limit))

    def __reduce__(self):
        return _Lattice, self.key

    def __deepcopy__(self, memo: dict) -> "_Lattice":
        return self  # never written: a copy of the arm shares it

    def within(self, point: tuple[float, float], radius: float) -> np.ndarray:
        """Which rows' end effectors are within `radius` of `point`."""
        return np.hypot(self.tips[:, 0] - point[0], self.tips[:, 1] - point[1]) <= radius + _EPS


@functools.lru_cache(maxsize=2)  # an arm holds its own tables; this only shares them
def _lattice(links: tuple[float, ...], resolution: float, limit: int) -> _Lattice:
    n, side = len(links), 2 * limit + 1
    kind = np.int16 if limit < 2 ** 15 else np.int64
    grids = np.meshgrid(*[np.arange(-limit, limit + 1, dtype=kind)] * n, indexing="ij")
    grid = np.stack([g.ravel() for g in grids], axis=1)  # row -> configuration
    del grids
    lengths = np.array(links)
    tips = np.empty((len(grid), 2))
    for lo in range(0, len(grid), _CHUNK):
        phi = np.deg2rad(resolution * np.cumsum(grid[lo:lo + _CHUNK], axis=1, dtype=np.int64))
        tips[lo:lo + _CHUNK, 0] = (lengths * np.cos(phi)).sum(axis=1)
        tips[lo:lo + _CHUNK, 1] = (lengths * np.sin(phi)).sum(axis=1)
    grid.flags.writeable = tips.flags.writeable = False
    table = object.__new__(_Lattice)
    table.key, table.grid, table.tips = (links, resolution, limit), grid, tips
    table.strides = tuple(side ** (n - 1 - i) for i in range(n))
    return table


class _Reach:
    """The target of one geometry: its point, which rows reach it (`at_target`, and as bytes
    `flags`: the per-step goal test indexes those, a numpy scalar lookup costing three times
    as much), those rows' configurations (`goal`), and `steps`, the memo of the oracle's
    answers by (state, joint moves) (a fixed start is asked once per trial and per test
    episode, each a pass over every goal row). Shared, and pickled, like `_Lattice`."""

    __slots__ = ("key", "point", "at_target", "flags", "goal", "steps")

    def __new__(cls, links: tuple[float, ...], resolution: float, limit: int,
                target: tuple[int, ...], radius: float) -> "_Reach":
        return _reach(tuple(links), float(resolution), int(limit), tuple(target), float(radius))

    def __reduce__(self):
        return _Reach, self.key

    def __deepcopy__(self, memo: dict) -> "_Reach":
        return self


@functools.lru_cache(maxsize=8)
def _reach(links: tuple[float, ...], resolution: float, limit: int, target: tuple[int, ...],
           radius: float) -> _Reach:
    lattice = _lattice(links, resolution, limit)
    tx, ty = lattice.tips[sum((v + limit) * s for v, s in zip(target, lattice.strides))]
    at_target = lattice.within((float(tx), float(ty)), radius)
    goal = lattice.grid[at_target].astype(np.int64)
    at_target.flags.writeable = goal.flags.writeable = False
    table = object.__new__(_Reach)
    table.key, table.point = (links, resolution, limit, target, radius), (float(tx), float(ty))
    table.at_target, table.flags, table.goal = at_target, at_target.view(np.uint8).tobytes(), goal
    table.steps = {}
    return table


def _positive_int(field: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise WorldError(f"PlanarArm.{field} must be an integer >= 1, got {value!r}")
    return int(value)


class PlanarArm(World):
    """An n-link planar arm on a lattice of joint angles, reaching a target point.

    Parameters
    ----------
    links : sequence of float > 0
        Link lengths in metres, base first; their number is the number of joints.
    resolution : float in (0, 90]
        Degrees per lattice unit of every joint (default 10).
    limit : int >= 1
        Joint `i` ranges over `-limit..limit` lattice units (default 15: +-150 degrees).
    target : sequence of int
        The target configuration; the target point is its end effector.
    radius : float > 0
        Success when the end effector is within this many metres of the target (default 0.05).
    speeds : sequence of int >= 1, or None
        Lattice units per step of each joint (default 1 each).
    locked : sequence of int
        Joints that do not move (they start and stay at their target angle).
    start_range : int >= 1 or None
        Starts are drawn at most this many lattice units per joint from the target
        configuration; None: anywhere within the limits.
    start : sequence of int, or None
        One fixed initial configuration for every episode (the thesis's protocol); its end
        effector must not already reach the target; `start_range` must then be None.

    State variables `q0 .. q{n-1}` (lattice units); effectors as in the module docstring.
    """

    name = "arm"

    def __init__(self, links: Sequence[float] = (0.4, 0.3, 0.2), *, resolution: float = 10.0,
                 limit: int = 15, target: Sequence[int] | None = None, radius: float = 0.05,
                 speeds: Sequence[int] | None = None, locked: Sequence[int] = (),
                 start_range: int | None = None, start: Sequence[int] | None = None):
        links = tuple(links)
        if not links or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                and math.isfinite(v) and v > 0 for v in links):
            raise WorldError(f"PlanarArm.links must be one or more finite lengths > 0, got {links!r}")
        self.links = tuple(float(v) for v in links)
        n = self.n_joints = len(self.links)
        if not (isinstance(resolution, (int, float)) and math.isfinite(resolution)
                and 0 < resolution <= 90):
            raise WorldError(f"PlanarArm.resolution must be degrees in (0, 90], got {resolution!r}")
        self.resolution = float(resolution)
        self.limit = _positive_int("limit", limit)
        if (2 * self.limit + 1) ** n > MAX_CONFIGURATIONS:
            raise WorldError(f"PlanarArm: {n} joints of {2 * self.limit + 1} angles are "
                             f"{(2 * self.limit + 1) ** n:,} configurations, more than "
                             f"{MAX_CONFIGURATIONS:,}; use fewer joints or a smaller limit")
        if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
            raise WorldError(f"PlanarArm.radius must be a finite number > 0, got {radius!r}")
        self.radius = float(radius)
        target = tuple(target) if target is not None else tuple(
            (-1) ** i * (3 + 2 * i) for i in range(n))
        self.target = self._configuration("target", target)
        speeds = tuple(speeds) if speeds is not None else (1,) * n
        if len(speeds) != n:
            raise WorldError(f"PlanarArm.speeds must give one speed per joint ({n}), got {speeds!r}")
        self.speeds = tuple(_positive_int(f"speeds[{i}]", v) for i, v in enumerate(speeds))
        self.locked = tuple(sorted(set(int(j) for j in locked)))
        if any(not 0 <= j < n for j in self.locked):
            raise WorldError(f"PlanarArm.locked must name joints 0..{n - 1}, got {tuple(locked)}")
        if len(self.locked) == n:
            raise WorldError("PlanarArm.locked: at least one joint must be free to move")
        self.start_range = None if start_range is None else _positive_int("start_range", start_range)
        self.start = None if start is None else self._configuration("start", tuple(start))
        if self.start is not None and self.start_range is not None:
            raise WorldError("PlanarArm: give a fixed start or a start_range, not both")
        self._moves = tuple(0 if i in self.locked else s for i, s in enumerate(self.speeds))
        self.space = StateSpace([StateVar(f"q{i}", -self.limit, self.limit,
                                          doc=f"joint {i} angle, units of {self.resolution:g} deg")
                                 for i in range(n)])
        self._deltas = tuple(itertools.product((0, 1, -1), repeat=n))
        self.effectors = tuple(
            Effector("".join(_SYMBOL[d] for d in delta), i,
                     ", ".join(f"joint {j} {_SYMBOL[d]}v" if d else f"joint {j} held"
                               for j, d in enumerate(delta)))
            for i, delta in enumerate(self._deltas))
        self._steps = [tuple(d * m for d, m in zip(delta, self._moves)) for delta in self._deltas]
        self._build_kinematics()
        if self.start is not None and self._at_target[self._row(self.start)]:
            raise WorldError(f"PlanarArm.start {self.start} already reaches the target")
        super().__init__()
        self.state = self.target

    def _configuration(self, field: str, q: Sequence[int]) -> State:
        if len(q) != self.n_joints or not all(
                isinstance(v, (int, np.integer)) and not isinstance(v, bool)
                and -self.limit <= v <= self.limit for v in q):
            raise WorldError(f"PlanarArm.{field} must be {self.n_joints} integers in "
                             f"-{self.limit}..{self.limit}, got {tuple(q)!r}")
        return tuple(int(v) for v in q)

    def _build_kinematics(self) -> None:
        """The end effector of every lattice configuration, and where the default goal holds
        (the shared tables of this geometry: see the module docstring)."""
        self._lattice = _lattice(self.links, self.resolution, self.limit)
        self._reach = _reach(self.links, self.resolution, self.limit, self.target, self.radius)
        self._strides = self._lattice.strides
        self.target_point = self._reach.point

    @property
    def _grid(self) -> np.ndarray:
        """Row -> configuration, every lattice configuration (read-only)."""
        return self._lattice.grid

    @property
    def _tips(self) -> np.ndarray:
        """Row -> end effector (read-only)."""
        return self._lattice.tips

    @property
    def _at_target(self) -> np.ndarray:
        """Row -> whether the default goal holds there (read-only)."""
        return self._reach.at_target

    def _row(self, q: Sequence[int]) -> int:
        return sum((int(v) + self.limit) * s for v, s in zip(q, self._strides))

    def _within(self, point: tuple[float, float]) -> np.ndarray:
        return self._lattice.within(point, self.radius)

    # -- the World protocol ---------------------------------------------------------------
    @property
    def default_goal(self) -> GoalValues:
        """The task's own goal: the end effector within `radius` of the target point."""
        return {"target_x": self.target_point[0], "target_y": self.target_point[1]}

    def joint_goal(self) -> GoalValues:
        """The target configuration as a joint-space goal (the planner's and the hierarchy's)."""
        return {f"q{i}": v for i, v in enumerate(self.target)}

    def _transition(self, state: State, effector: int) -> State:
        if not (isinstance(effector, (int, np.integer)) and 0 <= effector < len(self._steps)):
            raise WorldError(f"arm has effectors 0..{len(self._steps) - 1} (one per combination "
                             f"of +v/-v/0 per joint, e.g. {self.effectors[1].name!r}), got {effector!r}")
        lim = self.limit
        return tuple(q + d if -lim <= q + d <= lim else q
                     for q, d in zip(state, self._steps[effector]))

    def step(self, effector: int) -> State:
        try:
            delta = self._steps[effector]
        except (IndexError, TypeError):
            self._transition(self.state, effector)  # raises the WorldError naming the effectors
            raise
        lim = self.limit
        self.state = s = tuple(q + d if -lim <= q + d <= lim else q
                               for q, d in zip(self.state, delta))
        return s

    def _start_choices(self) -> list[list[int]]:
        """Each joint's possible start angles (the target's residue class within range;
        the fixed start's own angle where there is one)."""
        if self.start is not None:
            return [[v] for v in self.start]
        span = self.start_range if self.start_range is not None else 2 * self.limit
        choices = []
        for t, m in zip(self.target, self._moves):
            if m == 0:
                choices.append([t])
            else:
                choices.append([t + m * k for k in range(-(span // m), span // m + 1)
                                if -self.limit <= t + m * k <= self.limit])
        return choices

    def _sample_start(self, rng: np.random.Generator) -> State:
        choices = self._start_choices()
        for _ in range(1000):
            q = tuple(c[int(rng.integers(len(c)))] for c in choices)
            if not self._at_target[self._row(q)]:
                return q
        raise WorldError(f"PlanarArm: every start within start_range={self.start_range} of the "
                         f"target already reaches it; use a larger start_range")

    def start_states(self) -> Iterator[State]:
        """Every state the start distribution can produce."""
        for q in itertools.product(*self._start_choices()):
            if not self._at_target[self._row(q)]:
                yield q

    def goal_holds(self, state: Sequence[float], goal: GoalValues) -> bool:
        """Reaching: the end effector within `radius` of the point; joint goal: the angles."""
        if goal.keys() == _REACH_KEYS:
            point = (goal["target_x"], goal["target_y"])
            if point == self.target_point:
                return self._reach.flags[self._row(state)] == 1
            tip = self._tips[self._row(state)]
            return bool(math.hypot(tip[0] - point[0], tip[1] - point[1]) <= self.radius + _EPS)
        self._check_joint_goal(goal)
        return all(state[int(k[1:])] == v for k, v in goal.items())

    def goal_states(self, goal: GoalValues) -> np.ndarray | None:
        """Reaching: every lattice configuration whose end effector is within `radius` of the
        point, as rows (reachable or not: locked joints and speeds are the planner's to
        know); None for a joint goal, which is on the state variables themselves."""
        if goal.keys() != _REACH_KEYS:
            self._check_joint_goal(goal)
            return None
        point = (goal["target_x"], goal["target_y"])
        if point == self.target_point:
            return self._reach.goal.copy()
        return self._grid[self._within(point)].astype(np.int64)

    def _check_joint_goal(self, goal: GoalValues) -> None:
        names = self.space.names
        if not goal or not set(goal) <= set(names):
            raise WorldError(f"arm goals are {{'target_x': x, 'target_y': y}} or joint angles "
                             f"over {names}, got {dict(goal)}")

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> int | None:
        """Chebyshev distance in joint steps to the nearest goal configuration (exact)."""
        q = np.asarray(state, dtype=np.int64)
        if goal.keys() == _REACH_KEYS and (goal["target_x"], goal["target_y"]) == self.target_point:
            memo, key = self._reach.steps, (tuple(q.tolist()), self._moves)
            if key not in memo:
                answer = self._fewest(np.abs(self._reach.goal - q))
                if len(memo) >= _MEMO:
                    return answer
                memo[key] = answer
            return memo[key]
        if goal.keys() == _REACH_KEYS:
            point = (goal["target_x"], goal["target_y"])
            return self._fewest(np.abs(self._grid[self._within(point)].astype(np.int64) - q))
        self._check_joint_goal(goal)
        joints = [int(k[1:]) for k in goal]
        if any(not -self.limit <= goal[f"q{j}"] <= self.limit for j in joints):
            return None
        diff = np.zeros((1, self.n_joints), dtype=np.int64)
        diff[0, joints] = np.abs(np.array([goal[f"q{j}"] for j in joints]) - q[joints])
        return self._fewest(diff)

    def _fewest(self, diff: np.ndarray) -> int | None:
        """The fewest steps covering any row of `diff` (per-joint distances), every joint
        moving by its speed at once; None if no row is a multiple of the speeds."""
        moves = np.array(self._moves, dtype=np.int64)
        safe = np.where(moves == 0, 1, moves)
        ok = np.all(np.where(moves == 0, diff == 0, diff % safe == 0), axis=1)
        if not ok.any():
            return None
        return int((diff[ok] // safe).max(axis=1).min())

    def end_effector(self, state: Sequence[float]) -> tuple[float, float]:
        """The end effector's position in `state`, metres."""
        t = self._tips[self._row(state)]
        return float(t[0]), float(t[1])

    def __repr__(self) -> str:
        return (f"PlanarArm(links={self.links}, resolution={self.resolution:g}, "
                f"limit={self.limit}, target={self.target}, radius={self.radius:g}, "
                f"speeds={self.speeds}, locked={self.locked}, start_range={self.start_range}"
                + (f", start={self.start})" if self.start is not None else ")"))
