"""Export a `GripperBlock` task to STRIPS PDDL, for a peer check of `MeansEnds`.

**Why this module exists.** Our planner is checked against `GripperBlock.min_steps`, a closed
form written by the same people who wrote the planner and the declared table. This module
writes the same task (world physics, start state, goal) in standard PDDL so that an independent,
off-the-shelf optimal planner (pyperplan's A* with an admissible heuristic, `tests/test_peer.py`,
marker `peer`) can solve it: if its optimal plan lengths equal ours and the oracle's, and its
plans replayed through `world.model` reach the goal, three independent readings of the world's
docstring agree.

**The encoding** (typed STRIPS, positive preconditions only: what pyperplan parses). Numbers are
objects, one type per variable so that the bounds are the ends of the `succ` chains:
`a0..a10 - apt`, `h0..h20 - hgt` (arm height and block elevation), `d0..d25 - dst`. Static facts:
`(succ ?x ?y)` for y = x + 1 within a chain, `(zero ?x)` / `(nonzero ?x)`, and for the aperture
`(is-width ?a)`, `(not-width ?a)`, `(above-width ?a)` (a > width) and `(wide ?a)` (a >= width).
State facts: `(aperture ?a)`, `(arm ?h)`, `(distance ?d)`, `(elevation ?h)`, and `(gripping)` /
`(free)` (exactly one holds). Each world effector becomes one or more actions (the variants
split the world's conditionals into cases with positive preconditions; `ACTIONS` maps every
action to its effector):

========== ===================================================================================
effector   actions
========== ===================================================================================
loc+1      free only. `toward-far` (lands at distance >= 1); landing at 0 splits on the grip
           configuration: `toward-raised` (arm >= 1), `toward-offwidth` (aperture != width),
           `toward-grip` (arm 0, aperture = width: also `free` -> `gripping`). Solid block:
           landing at 0 needs aperture >= width (`wide`, and `above-width` for offwidth).
loc-1      free only. `away` (lands at >= 1: never grips).
aperture+1 free: `open-offwidth` (new aperture != width), `open-far` / `open-raised` (new
           aperture = width but distance / arm >= 1), `open-grip` (new aperture = width,
           distance 0, arm 0: grips). Gripping: `open-release` (gripping -> free, elevation
           -> 0; the new aperture is width + 1, so it never re-grips).
aperture-1 free only. `close-offwidth`, `close-far`, `close-raised`, `close-grip` as for
           opening. Solid block: closing at distance 0 and arm 0 needs aperture > width, so
           `close-offwidth` splits into `close-offwidth-far`, `close-offwidth-raised` and
           `close-above` (new aperture > width).
arm+1      free: `raise` (lands at >= 1: never grips). Gripping: `raise-held` (elevation too).
arm-1      free: `lower-high` (lands at >= 1), `lower-far`, `lower-offwidth`, `lower-grip`
           (lands at 0: split on the grip configuration as for loc+1). Solid block: landing at 0
           at distance 0 needs aperture >= width, so `lower-offwidth` needs `above-width`.
           Gripping: `lower-held` (elevation too).
========== ===================================================================================

**Why this is faithful for shortest plans.** Every exported start state satisfies the
invariants of every state reachable by the world's physics (checked here, `ValueError`
otherwise): while gripping, aperture = width, distance = 0 and elevation = arm; while free,
elevation = 0 and the grip configuration (distance 0, arm 0, aperture = width) does not hold
(the world grips on the step that completes it). The actions preserve these invariants and,
from such a state, for every effector and every state exactly one of two things holds: the world
step is a no-op (a move past a bound; moving or closing while gripping; opening at the widest
aperture) and no action of that effector applies; or the world step changes the state and the
actions of that effector that apply all lead to the encoding of the world's successor (several
may apply, e.g. `toward-raised` and `toward-offwidth`, with the same effect). So the PDDL state
graph is the world's state graph without its self-loops. A self-loop never shortens a plan
(deleting it gives a shorter plan to the same state), so shortest plan lengths are equal and
every PDDL plan, mapped to effectors with `effector_of`, is a world plan of the same length. A
state in the grip configuration but not gripping (only `set_state` makes one) is refused: there
a no-op would change the state (it completes the grip), which the encoding does not represent.
"""

from __future__ import annotations

from typing import Mapping

from hierarl.domains.gripper.world import GripperBlock

__all__ = ["gripper_to_pddl", "ACTIONS", "effector_of"]

ACTIONS: dict[str, str] = {
    "toward-far": "loc+1", "toward-raised": "loc+1", "toward-offwidth": "loc+1",
    "toward-grip": "loc+1",
    "away": "loc-1",
    "open-offwidth": "aperture+1", "open-far": "aperture+1", "open-raised": "aperture+1",
    "open-grip": "aperture+1", "open-release": "aperture+1",
    "close-offwidth": "aperture-1", "close-offwidth-far": "aperture-1",
    "close-offwidth-raised": "aperture-1", "close-above": "aperture-1",
    "close-far": "aperture-1", "close-raised": "aperture-1", "close-grip": "aperture-1",
    "raise": "arm+1", "raise-held": "arm+1",
    "lower-high": "arm-1", "lower-far": "arm-1", "lower-offwidth": "arm-1",
    "lower-grip": "arm-1", "lower-held": "arm-1",
}
"""Every PDDL action schema (either solidity) -> the world effector it encodes."""

_GRIP = "(not (free)) (gripping)"


def effector_of(action: str) -> str:
    """The world effector of a PDDL action, by schema name or as a grounded operator name,
    e.g. `"(toward-far d5 d4)"` -> `"loc+1"`."""
    name = action.strip().strip("()").split()[0]
    try:
        return ACTIONS[name]
    except KeyError:
        raise ValueError(f"{action!r} is not an action of the gripper PDDL domain; actions are "
                         f"{sorted(ACTIONS)}") from None


def _action(name: str, params: str, pre: str, eff: str) -> str:
    return (f"  (:action {name}\n    :parameters ({params})\n"
            f"    :precondition (and {pre})\n    :effect (and {eff}))\n")


def _domain(solid: bool) -> str:
    acts: list[str] = []

    def act(name: str, params: str, pre: str, eff: str) -> None:
        assert name in ACTIONS, name
        acts.append(_action(name, params, pre, eff))

    # loc+1: toward the block, distance ?d -> ?e (= ?d - 1); never while gripping
    move = "(free) (distance ?d) (succ ?e ?d)"
    step = "(not (distance ?d)) (distance ?e)"
    act("toward-far", "?d ?e - dst", f"{move} (nonzero ?e)", step)
    act("toward-raised", "?d ?e - dst ?h - hgt ?a - apt",
        f"{move} (zero ?e) (arm ?h) (nonzero ?h)" + (" (aperture ?a) (wide ?a)" if solid else ""),
        step)
    act("toward-offwidth", "?d ?e - dst ?a - apt",
        f"{move} (zero ?e) (aperture ?a) ({'above-width' if solid else 'not-width'} ?a)", step)
    act("toward-grip", "?d ?e - dst ?h - hgt ?a - apt",
        f"{move} (zero ?e) (arm ?h) (zero ?h) (aperture ?a) (is-width ?a)", f"{step} {_GRIP}")
    # loc-1: away from the block, lands at distance >= 1
    act("away", "?d ?e - dst", "(free) (distance ?d) (succ ?d ?e)",
        "(not (distance ?d)) (distance ?e)")

    # aperture+1 and aperture-1 while free: aperture ?a -> ?b, grip check on ?b
    for verb, chain in (("open", "(succ ?a ?b)"), ("close", "(succ ?b ?a)")):
        base = f"(free) (aperture ?a) {chain}"
        step = "(not (aperture ?a)) (aperture ?b)"
        if verb == "close" and solid:
            # with the block between the jaws (distance 0, arm 0) closing needs aperture > width
            act("close-offwidth-far", "?a ?b - apt ?d - dst",
                f"{base} (not-width ?b) (distance ?d) (nonzero ?d)", step)
            act("close-offwidth-raised", "?a ?b - apt ?h - hgt",
                f"{base} (not-width ?b) (arm ?h) (nonzero ?h)", step)
            act("close-above", "?a ?b - apt", f"{base} (above-width ?b)", step)
        else:
            act(f"{verb}-offwidth", "?a ?b - apt", f"{base} (not-width ?b)", step)
        act(f"{verb}-far", "?a ?b - apt ?d - dst",
            f"{base} (is-width ?b) (distance ?d) (nonzero ?d)", step)
        act(f"{verb}-raised", "?a ?b - apt ?h - hgt",
            f"{base} (is-width ?b) (arm ?h) (nonzero ?h)", step)
        act(f"{verb}-grip", "?a ?b - apt ?d - dst ?h - hgt",
            f"{base} (is-width ?b) (distance ?d) (zero ?d) (arm ?h) (zero ?h)",
            f"{step} {_GRIP}")
    # aperture+1 while gripping: release, the block drops to the floor
    act("open-release", "?a ?b - apt ?y ?z - hgt",
        "(gripping) (aperture ?a) (is-width ?a) (succ ?a ?b) (elevation ?y) (zero ?z)",
        "(not (gripping)) (free) (not (aperture ?a)) (aperture ?b) "
        "(not (elevation ?y)) (elevation ?z)")

    # arm+1 / arm-1: arm ?h -> ?k; while gripping the block follows (elevation = arm)
    act("raise", "?h ?k - hgt", "(free) (arm ?h) (succ ?h ?k)", "(not (arm ?h)) (arm ?k)")
    lower = "(free) (arm ?h) (succ ?k ?h)"
    step = "(not (arm ?h)) (arm ?k)"
    act("lower-high", "?h ?k - hgt", f"{lower} (nonzero ?k)", step)
    act("lower-far", "?h ?k - hgt ?d - dst", f"{lower} (zero ?k) (distance ?d) (nonzero ?d)",
        step)
    act("lower-offwidth", "?h ?k - hgt ?a - apt",
        f"{lower} (zero ?k) (aperture ?a) ({'above-width' if solid else 'not-width'} ?a)", step)
    act("lower-grip", "?h ?k - hgt ?d - dst ?a - apt",
        f"{lower} (zero ?k) (distance ?d) (zero ?d) (aperture ?a) (is-width ?a)",
        f"{step} {_GRIP}")
    held = "(not (arm ?h)) (arm ?k) (not (elevation ?h)) (elevation ?k)"
    act("raise-held", "?h ?k - hgt", "(gripping) (arm ?h) (elevation ?h) (succ ?h ?k)", held)
    act("lower-held", "?h ?k - hgt", "(gripping) (arm ?h) (elevation ?h) (succ ?k ?h)", held)

    name = "gripper-block-solid" if solid else "gripper-block"
    return (f"(define (domain {name})\n"
            "  (:requirements :strips :typing)\n"
            "  (:types num - object apt hgt dst - num)\n"
            "  (:predicates (succ ?x ?y - num) (zero ?x - num) (nonzero ?x - num)\n"
            "               (is-width ?a - apt) (not-width ?a - apt) (above-width ?a - apt)\n"
            "               (wide ?a - apt)\n"
            "               (aperture ?a - apt) (arm ?h - hgt) (distance ?d - dst)\n"
            "               (elevation ?h - hgt) (gripping) (free))\n"
            + "".join(acts) + ")\n")


def _int(name: str, value: float, low: int, high: int, what: str) -> int:
    if value != int(value) or not low <= value <= high:
        raise ValueError(f"{what} {name} = {value!r} must be an integer in {low}..{high}")
    return int(value)


def gripper_to_pddl(world: GripperBlock, start: tuple,
                    goal: Mapping[str, float]) -> tuple[str, str]:
    """The task "reach `goal` from `start` in `world`" as (domain, problem) PDDL text.

    `start` is a state of `world` (aperture, gripping, arm_height, distance, block_elevation);
    `goal` maps any of its variables to an integer value. Either solidity of the block is
    encoded (see the module docstring). `ValueError` for a start state that breaks the
    invariants of reachable states, or a goal outside the variables' bounds.
    """
    if not isinstance(world, GripperBlock):
        raise ValueError(f"gripper_to_pddl exports a GripperBlock, got {type(world).__name__}")
    space = world.space
    if len(start) != len(space):
        raise ValueError(f"start must have {len(space)} values {space.names}, got {start!r}")
    highs = {v.name: int(v.high) for v in space}
    values = {v.name: _int(v.name, x, int(v.low), int(v.high), "start")
              for v, x in zip(space, start)}
    a, g, h, d, z = (values[n] for n in
                     ("aperture", "gripping", "arm_height", "distance", "block_elevation"))
    w = world.block_width
    if g not in (-1, 1):
        raise ValueError(f"start gripping = {g} must be -1 or 1")
    if g == 1 and not (a == w and d == 0 and z == h):
        raise ValueError(f"start {tuple(start)} grips but breaks the invariant of reachable "
                         f"gripping states: aperture == width ({w}), distance == 0, "
                         f"block_elevation == arm_height")
    if g == -1 and z != 0:
        raise ValueError(f"start {tuple(start)} is not gripping with the block in the air "
                         f"(block_elevation {z}); a released block is on the floor")
    if g == -1 and d == 0 and h == 0 and a == w:
        raise ValueError(f"start {tuple(start)} is in the grip configuration but not gripping "
                         f"(only set_state makes such a state; the next step would grip)")
    if not goal:
        raise ValueError("the goal is empty")
    facts = {"aperture": "a", "arm_height": "h", "distance": "d", "block_elevation": "h"}
    goal_facts = []
    for name, value in goal.items():
        if name not in space:
            raise ValueError(f"goal variable {name!r} is not one of {space.names}")
        v = space[name]
        value = _int(name, value, int(v.low), int(v.high), "goal")
        if name == "gripping":
            if value not in (-1, 1):
                raise ValueError(f"goal gripping = {value} must be -1 or 1")
            goal_facts.append("(gripping)" if value == 1 else "(free)")
        else:
            pred = "elevation" if name == "block_elevation" else name.split("_")[0]
            goal_facts.append(f"({pred} {facts[name]}{value})")

    chains = {"a": (highs["aperture"], "apt"), "h": (highs["arm_height"], "hgt"),
              "d": (highs["distance"], "dst")}
    objects = [" ".join(f"{p}{i}" for i in range(top + 1)) + f" - {t}"
               for p, (top, t) in chains.items()]
    static = []
    for p, (top, _) in chains.items():
        static.append(f"(zero {p}0)")
        static += [f"(nonzero {p}{i})" for i in range(1, top + 1)]
        static += [f"(succ {p}{i} {p}{i + 1})" for i in range(top)]
    static.append(f"(is-width a{w})")
    static += [f"(not-width a{i})" for i in range(highs["aperture"] + 1) if i != w]
    static += [f"(above-width a{i})" for i in range(w + 1, highs["aperture"] + 1)]
    static += [f"(wide a{i})" for i in range(w, highs["aperture"] + 1)]
    init = [f"(aperture a{a})", f"(arm h{h})", f"(distance d{d})", f"(elevation h{z})",
            "(gripping)" if g == 1 else "(free)"]
    name = "gripper-block-solid" if world.solid else "gripper-block"
    problem = (f"(define (problem {name}-task)\n"
               f"  (:domain {name})\n"
               "  (:objects\n" + "".join(f"    {o}\n" for o in objects) + "  )\n"
               "  (:init\n" + "".join(f"    {f}\n" for f in init + static) + "  )\n"
               f"  (:goal (and {' '.join(goal_facts)}))\n)\n")
    return _domain(world.solid), problem
