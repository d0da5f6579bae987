"""Raw `Navigation.step` speed with 8 sonars, as ratios to baselines measured in the same run.

Run from the repository root: `python benchmarks/bench_navigation.py [--steps N]`.

(a) `Navigation.step` calls per second over a pre-drawn random effector sequence, in each arena
(every step: one swept circle query, one destination query, 8 sonar ray queries), as a ratio to
`GripperBlock.step` over the same kind of sequence and to the 10 bare pymunk queries a step
makes, with no Python world around them. Target: >= 15,000 steps/s in every arena. Targets
print PASS / MISS and never fail the script: speed depends on the machine.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import pymunk

from hierarl.worlds import GripperBlock, Navigation

TARGET = 15_000


def _rate(step, actions) -> float:
    t0 = time.perf_counter()
    for a in actions:
        step(a)
    return len(actions) / (time.perf_counter() - t0)


def _bare_queries_rate(world: Navigation, n: int) -> float:
    """The pymunk calls of one step, in a loop: the floor any Python world over pymunk has."""
    space, f = world._space, pymunk.ShapeFilter()
    seg, pt = space.segment_query_first, space.point_query_nearest
    x, y, r = world.size / 2, world.size / 2, world.radius
    ends = [(x + 2 * math.cos(k), y + 2 * math.sin(k)) for k in range(8)]
    t0 = time.perf_counter()
    for _ in range(n):
        seg((x, y), (x + 0.2, y), r, f)
        pt((x + 0.2, y), r, f)
        for e in ends:
            seg((x, y), e, 0.0, f)
    return n / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    actions = [int(a) for a in rng.integers(0, 5, size=args.steps)]
    gripper = GripperBlock()
    gripper.reset(rng)
    gripper_rate = _rate(gripper.step, [int(a) for a in rng.integers(0, 6, size=args.steps)])
    print(f"baseline GripperBlock.step: {gripper_rate:,.0f} steps/s")
    for arena in ("empty", "loop", "random"):
        world = Navigation(arena, seed=0)
        world.reset(rng)
        bare = _bare_queries_rate(world, args.steps // 4)
        rate = _rate(world.step, actions)
        print(f"Navigation({arena!r}).step: {rate:,.0f} steps/s "
              f"({rate / gripper_rate:.3f} x GripperBlock.step, {rate / bare:.2f} x the bare "
              f"10 pymunk queries at {bare:,.0f}/s) target >= {TARGET:,}: "
              f"{'PASS' if rate >= TARGET else 'MISS'}")


if __name__ == "__main__":
    main()
