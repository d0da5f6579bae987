"""Planning to derived goals (`GoalRegion`): the rod's tip, the arm's end effector.

Run as `python benchmarks/bench_region_planner.py` (about a minute). Every time is printed
beside a baseline measured in the same run, so the ratios mean the same on a loaded or faster
machine; every plan's length is checked against the world's exact oracle as it is timed.

(a) Rod: one plan by `MeansEnds.plan(start, goal, region)` (A* over the model-derived table
    under the region's bound) on tasks drawn by `generate_rod_task` (10 x 10, 20 x 20 and
    40 x 40, 5 task seeds each), median over tasks of the best of 3, against an uninformed
    breadth-first search over the same table from the same start until the goal holds (what
    the A* backbone would do with a zero heuristic); with the states each expanded. A* is
    timed with a fresh region (its bounds computed during the search) and planning again
    with the bounds a region remembers (as `PlannerAgent` does trial after trial).
(b) Arm: one plan to the target point (region A*, the declared table, a fresh region) from
    200 random starts of the default 3-link arm, median per plan, against one plan to the
    target configuration (`joint_goal`, means-ends analysis: the planner's existing path).
"""

from __future__ import annotations

import argparse
from collections import deque

import numpy as np
from _timing import best_of, positive_int

from hierarl.planner import DifferenceTable, GoalRegion, MeansEnds
from hierarl.domains import declared_table
from hierarl.domains.rod import generate_rod_task
from hierarl.worlds import PlanarArm


def _table_bfs(table: DifferenceTable, start: tuple, region: GoalRegion) -> tuple[int, int]:
    """(plan length, states expanded) of a breadth-first search over `table.predict`."""
    if region.holds(start):
        return 0, 0
    depth = {start: 0}
    frontier = deque([start])
    while frontier:
        s = frontier.popleft()
        for op in table.operators:
            t = table.predict(s, op)
            if t not in depth:
                depth[t] = depth[s] + 1
                if region.holds(t):
                    return depth[t], len(depth)
                frontier.append(t)
    raise AssertionError("goal unreachable under the table")


def rod(sizes: list[int], tasks: int) -> None:
    for size in sizes:
        astar, warm, bfs, expanded, searched = [], [], [], [], []
        for seed in range(tasks):
            world = generate_rod_task(np.random.default_rng(seed), size)
            table = DifferenceTable.from_model(world)
            goal = world.default_goal
            region = GoalRegion(world.space, goal, world.goal_states(goal))
            planner = MeansEnds(table, max_expansions=200_000)
            plan = planner.plan(world.start, goal, region)
            optimal = world.min_steps(world.start, goal)
            assert len(plan) == optimal, (size, seed, len(plan), optimal)
            length, touched = _table_bfs(table, world.start, region)
            assert length == optimal
            astar.append(best_of(lambda: planner.plan(world.start, goal, GoalRegion(
                world.space, goal, region.states)), 3))
            warm.append(best_of(lambda: planner.plan(world.start, goal, region), 3))
            bfs.append(best_of(lambda: _table_bfs(table, world.start, region), 3))
            expanded.append(plan.expansions)
            searched.append(touched)
        a, w, b = np.median(astar), np.median(warm), np.median(bfs)
        print(f"(a) rod {size}x{size} ({(size + 1) ** 2 * 36:,} poses): region A* "
              f"{a * 1e3:.1f} ms ({w * 1e3:.1f} ms planning again with the bounds it has "
              f"computed), {np.median(expanded):,.0f} states expanded; breadth-first over the "
              f"table (baseline) {b * 1e3:.1f} ms, {np.median(searched):,.0f} states; ratios "
              f"{a / b:.2f} and {w / b:.2f} (median over {tasks} tasks, every plan optimal)")


def arm(starts: int) -> None:
    world = PlanarArm()
    planner = MeansEnds(declared_table(world))
    goal, joint = world.default_goal, world.joint_goal()
    region = GoalRegion(world.space, goal, world.goal_states(goal))
    rng = np.random.default_rng(0)
    to_point, to_joints = [], []
    for _ in range(starts):
        q = world.reset(rng)
        plan = planner.plan(q, goal, region)
        assert len(plan) == world.min_steps(q, goal)
        to_point.append(best_of(lambda: planner.plan(q, goal, GoalRegion(
            world.space, goal, region.states)), 3))
        to_joints.append(best_of(lambda: planner.plan(q, joint), 3))
    a, b = np.median(to_point), np.median(to_joints)
    print(f"(b) arm: a plan to the target point (region A*, {len(region)} goal configurations) "
          f"{a * 1e3:.2f} ms; to the target configuration (means-ends, baseline) "
          f"{b * 1e3:.2f} ms; ratio {a / b:.2f} (median over {starts} starts, every plan optimal)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tasks", type=positive_int, default=5)
    parser.add_argument("--starts", type=positive_int, default=200)
    parser.add_argument("--sizes", type=positive_int, nargs="+", default=[10, 20, 40])
    args = parser.parse_args()
    rod(args.sizes, args.tasks)
    arm(args.starts)


if __name__ == "__main__":
    main()
