"""Replanning time of the go-to-goal lattice planner when an obstacle appears on its path.

Run as `python benchmarks/bench_navigation_planner.py` (under a minute). Every ratio compares
two measurements taken in this run. Targets print as PASS / MISS and never fail the script.

Setting: `Navigation("random", n_obstacles=6)` over 10 arena seeds, 10 random starts each,
toward the default goal (near the far corner). For each start:

(a) the baseline: the first plan, `PoseLattice.search` from the start over the arena as it is
    (what every trial begins with);
(b) the replan: the robot executes the first third of that plan, then a disc of radius 0.5
    appears on the plan, 6 steps ahead of the robot; `LatticePlannerAgent.plan(replan=True)` plans
    from where the robot is over the obstacles present now.

Reported: median and 90th percentile of (a) and (b), the ratio of the medians, and the nodes
expanded. Target: (b) median <= 10 ms.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from hierarl.domains.navigation.planner import LatticePlannerAgent
from hierarl.worlds import Navigation
from hierarl.worlds.base import Element
from hierarl.domains.navigation.lattice import PoseLattice

TARGET_MEDIAN_MS = 10.0


def measure() -> tuple[list[float], list[float], list[int]]:
    first, replan, expanded = [], [], []
    for seed in range(10):
        world = Navigation("random", n_obstacles=6, seed=seed)
        rng = np.random.default_rng(seed)
        agent = LatticePlannerAgent(world, rng, max_steps=1000)
        for _ in range(10):
            start = world.reset(rng)
            t0 = time.perf_counter()
            path = PoseLattice(world).search(start, world.default_goal)
            first.append(time.perf_counter() - t0)
            if path is None or len(path) < 12:
                continue
            for e in path.effectors[:len(path) // 3]:
                state = world.step(e)
            x, y, _ = path.poses[len(path) // 3 + 6]
            ob = world.add_obstacle(Element("disc", x=x, y=y, radius=0.5))
            t0 = time.perf_counter()
            new = agent.plan(state, replan=True)
            replan.append(time.perf_counter() - t0)
            expanded.append(new.expanded if new is not None else -1)
            world.remove_obstacle(ob)
    return first, replan, expanded


def main() -> None:
    first, replan, expanded = measure()
    ms = lambda xs, q: 1000 * float(np.quantile(xs, q))  # noqa: E731
    print(f"(a) first plan  : median {ms(first, .5):7.2f} ms  p90 {ms(first, .9):7.2f} ms  "
          f"({len(first)} plans)")
    print(f"(b) replan      : median {ms(replan, .5):7.2f} ms  p90 {ms(replan, .9):7.2f} ms  "
          f"({len(replan)} replans, median {statistics.median(expanded):.0f} nodes expanded)")
    ratio = statistics.median(replan) / statistics.median(first)
    print(f"    ratio (b)/(a) of the medians: {ratio:.2f}")
    verdict = "PASS" if ms(replan, .5) <= TARGET_MEDIAN_MS else "MISS"
    print(f"    target median replan <= {TARGET_MEDIAN_MS:g} ms: {verdict}")


if __name__ == "__main__":
    main()
