"""`ArmPush`: steps per second of the pushing world, against `PlanarArm`'s own step.

Run as `python benchmarks/bench_arm_push.py [--steps N]` (about half a minute). The world is
the learning task's (`experiments/curriculum_push.toml`: 2 links, 9 combined actions, the block
0.2 m from its target); every rate is printed beside the baseline measured in the same run, so
the ratios mean the same on a loaded or faster machine.

(a) `ArmPush.step` plus the goal test over a pre-drawn random effector sequence, episodes of 50
    steps from the world's own starts (anywhere within the joint limits: most steps are far
    from the block and skip the physics), against `PlanarArm.step` plus its reaching goal test
    on the same arm and effector sequence.
(b) The same from starts within 2 lattice units of the contact configuration, episodes of 10
    steps, so most steps are near the block and run the pymunk substeps; with the share of
    steps that moved the block.
(c) One simulated push (the contact configuration, the effector that pushes the block furthest
    toward the target), per call, against one `PlanarArm.step`.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from _timing import best_of, positive_int

from hierarl.worlds import ArmPush, PlanarArm

TASK = dict(links=(0.4, 0.3), limit=8, block=(0.62, -0.1), target=(0.62, 0.1))


def _episodes(world, n_steps: int, length: int, seed: int = 0) -> list[tuple[tuple, list[int]]]:
    """Pre-drawn (start, effectors) episodes, so timing sees only the steps."""
    rng = np.random.default_rng(seed)
    return [(world.reset(rng), rng.integers(0, len(world.effectors), length).tolist())
            for _ in range(n_steps // length)]


def _rate(world, episodes, goal) -> float:
    step, holds, put = world.step, world.goal_holds, world.set_state

    def run():
        for start, effectors in episodes:
            put(start)
            for e in effectors:
                holds(step(e), goal)

    return sum(len(e) for _, e in episodes) / best_of(run, 3)


def _moved_share(world: ArmPush, episodes) -> float:
    n, moved, total = world.n_joints, 0, 0
    for start, effectors in episodes:
        state = world.set_state(start)
        for e in effectors:
            after = world.step(e)
            moved += after[n:n + 2] != state[n:n + 2]
            total += 1
            state = after
    return moved / total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=positive_int, default=20_000,
                        help="steps per measured regime (default 20,000)")
    steps = parser.parse_args().steps
    arm = PlanarArm(TASK["links"], limit=TASK["limit"])
    arm_episodes = _episodes(arm, steps, 50)
    arm_rate = _rate(arm, arm_episodes, arm.default_goal)
    print(f"baseline: PlanarArm step + reaching goal test {arm_rate:,.0f} steps/s")

    push = ArmPush(**TASK)
    anywhere = [((*s, *push.block_start, 0.0), e) for s, e in arm_episodes
                if push.overlap((*s, *push.block_start, 0.0)) == 0.0]
    rate = _rate(push, anywhere, push.default_goal)
    print(f"(a) ArmPush step + goal test, starts anywhere: {rate:,.0f} steps/s, ratio "
          f"{rate / arm_rate:.3f}; {_moved_share(push, anywhere):.1%} of steps moved the block")

    near = ArmPush(**TASK, start_range=2)
    near_episodes = _episodes(near, steps // 4, 10)
    rate = _rate(near, near_episodes, near.default_goal)
    print(f"(b) ArmPush step + goal test, starts near the block: {rate:,.0f} steps/s, ratio "
          f"{rate / arm_rate:.3f}; {_moved_share(near, near_episodes):.1%} of steps moved "
          f"the block")

    state, n = (*push.contact, *push.block_start, 0.0), push.n_joints
    best = min(range(len(push.effectors)),
               key=lambda e: math.dist(push.model(state, e)[n:n + 2], push.target))
    calls = 500
    push_time = best_of(lambda: [push.model(state, best) for _ in range(calls)], 3) / calls
    arm.set_state(push.contact)
    arm_time = best_of(lambda: [arm.model(push.contact, best) for _ in range(calls)], 3) / calls
    print(f"(c) one simulated push ({push.effectors[best].name!r} from the contact "
          f"configuration): {push_time * 1e3:.3f} ms; PlanarArm model {arm_time * 1e6:.2f} us; "
          f"ratio {push_time / arm_time:,.0f}")


if __name__ == "__main__":
    main()
