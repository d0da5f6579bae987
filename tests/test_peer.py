"""Peer check: our planner against pyperplan's optimal A* on the gripper task exported to PDDL.

Marked `peer` (needs the `peer` extra, pyperplan); skipped when pyperplan is not installed.
Run with `pytest -m peer tests/test_peer.py`.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pyperplan")

from pyperplan.heuristics.blind import BlindHeuristic  # noqa: E402
from pyperplan.heuristics.relaxation import hMaxHeuristic  # noqa: E402
from pyperplan.planner import _ground, _parse  # noqa: E402
from pyperplan.search.a_star import astar_search  # noqa: E402

from hierarl.planner import MeansEnds  # noqa: E402
from hierarl.domains.gripper import gripper_table
from hierarl.domains.gripper.pddl import ACTIONS, effector_of, gripper_to_pddl  # noqa: E402
from hierarl.domains.gripper.world import GripperBlock  # noqa: E402

pytestmark = pytest.mark.peer


def _task(world, start, goal, tmp_path):
    domain, problem = gripper_to_pddl(world, start, goal)
    (tmp_path / "domain.pddl").write_text(domain)
    (tmp_path / "problem.pddl").write_text(problem)
    return _ground(_parse(str(tmp_path / "domain.pddl"), str(tmp_path / "problem.pddl")))


def _optimal(task, heuristic=BlindHeuristic) -> list[str]:
    """pyperplan's A* plan (optimal: unit costs, admissible heuristic) as grounded names."""
    plan = astar_search(task, heuristic(task))
    assert plan is not None, "pyperplan found no plan"
    return [op.name for op in plan]


def _cases():
    """A seeded sample: 2 starts for each block width (2, 4) and goal elevation (0, 10, 20),
    a few solid-block starts, and goals beyond the paper's task from a gripping state."""
    rng = np.random.default_rng(20240613)
    cases = []
    for solid in (False, True):
        for width in (2, 4):
            world = GripperBlock(width, solid=solid)
            for lift in ((0, 10, 20) if not solid else (0, 20)):
                for _ in range(2 if not solid else 1):
                    cases.append((width, solid, world.reset(rng),
                                  {"gripping": 1, "block_elevation": lift}))
    cases += [(4, False, (4, 1, 12, 0, 12), {"gripping": 1, "block_elevation": 3}),
              (4, False, (4, 1, 12, 0, 12), {"gripping": -1, "distance": 3}),
              (2, True, (2, 1, 5, 0, 5), {"aperture": 0, "arm_height": 0})]
    return cases


CASES = _cases()


@pytest.mark.parametrize("width, solid, start, goal", CASES,
                         ids=[f"w{c[0]}{'s' if c[1] else ''}-{c[2]}-{c[3]}" for c in CASES])
def test_plan_lengths_equal_pyperplan_optimal(width, solid, start, goal, tmp_path):
    world = GripperBlock(width, solid=solid)
    peer = _optimal(_task(world, start, goal, tmp_path))
    ours = MeansEnds(gripper_table(world)).plan(start, goal)
    assert len(peer) == len(ours) == world.min_steps(start, goal)
    # pyperplan's plan, replayed on the real world, reaches the goal; no step is a no-op
    state = start
    for op in peer:
        nxt = world.model(state, effector_of(op))
        assert nxt != state, f"{op} is a no-op in {state}"
        state = nxt
    assert world.goal_holds(state, goal)


def test_hmax_agrees_with_blind(tmp_path):
    """A second admissible heuristic gives the same optimal length (small task: hmax is slow)."""
    world = GripperBlock(4)
    start, goal = (6, -1, 2, 3, 0), {"gripping": 1, "block_elevation": 4}
    task = _task(world, start, goal, tmp_path)
    assert len(_optimal(task, hMaxHeuristic)) == len(_optimal(task)) == world.min_steps(start, goal)


def _decode(facts) -> tuple:
    value = {}
    for fact in facts:
        name, *args = fact.strip("()").split()
        if name in ("aperture", "arm", "distance", "elevation"):
            value[name] = int(args[0][1:])
    gripping = 1 if "(gripping)" in facts else -1
    return (value["aperture"], gripping, value["arm"], value["distance"], value["elevation"])


@pytest.mark.parametrize("width, solid", [(2, False), (4, False), (2, True), (4, True)])
def test_encoding_is_the_world_graph_without_self_loops(width, solid, tmp_path):
    """Every state reachable in the PDDL task decodes to a world state whose successors (without
    self-loops), effector by effector, are exactly those of the PDDL operators."""
    world = GripperBlock(width, solid=solid)
    start = (10, -1, 20, 25, 0)
    task = _task(world, start, {"gripping": 1, "block_elevation": 20}, tmp_path)
    ops = task.operators
    frontier, seen = [task.initial_state], {task.initial_state}
    while frontier:
        facts = frontier.pop()
        s = _decode(facts)
        peer = set()
        for op in ops:
            if op.applicable(facts):
                nxt = op.apply(facts)
                peer.add((effector_of(op.name), _decode(nxt)))
                if nxt not in seen:
                    seen.add(nxt)
                    frontier.append(nxt)
        real = {(e.name, world.model(s, e)) for e in world.effectors}
        assert peer == {(e, t) for e, t in real if t != s}, s
    # the same states are reachable (every reachable world state can still grip)
    reachable = set(world.goal_distances({"gripping": 1}, [start]))
    assert {_decode(f) for f in seen} == reachable and len(seen) == len(reachable) > 5000


def test_refuses_states_off_the_reachable_set():
    world = GripperBlock(4)
    goal = {"gripping": 1}
    for bad in [(4, -1, 0, 0, 0),      # grip configuration, not gripping
                (5, 1, 3, 0, 3),       # gripping with aperture != width
                (6, -1, 3, 4, 2),      # block in the air while free
                (6, -1, 3.5, 4, 0)]:   # not a lattice state
        with pytest.raises(ValueError):
            gripper_to_pddl(world, bad, goal)
    with pytest.raises(ValueError):
        gripper_to_pddl(world, (6, -1, 3, 4, 0), {"block_elevation": 21})
    assert set(map(effector_of, ACTIONS)) == {e.name for e in world.effectors}
