"""`PlanarArm`: the step rate of the 3-link arm (27 combined actions), and its oracle's cost.

Run as `python benchmarks/bench_arm.py` (about ten seconds). Every rate is printed beside a
baseline measured in the same run, so the ratios mean the same on a loaded or faster machine.

(a) `PlanarArm.step` plus the reaching goal test (`goal_holds` on the default goal, as every
    learner calls it after every step) over a pre-drawn random effector sequence, best of 5,
    against `GripperBlock.step`'s raw rate; target >= 150,000 steps/s.
(b) `min_steps` on the reaching goal (one vectorised pass over the lattice configurations
    within the radius) per call, the first call for each state (the arm's memo of the
    target's answers emptied before each pass), against the joint-goal closed form; and a
    repeated call (the memo's lookup: a fixed start is asked once per trial).
"""

from __future__ import annotations

import numpy as np
from _timing import best_of

from hierarl.worlds import GripperBlock, PlanarArm

N_STEPS = 500_000


def step_rate(world, goal=None) -> float:
    rng = np.random.default_rng(0)
    world.reset(rng)
    effectors = rng.integers(0, len(world.effectors), N_STEPS).tolist()
    step, holds = world.step, world.goal_holds

    def with_goal():
        for e in effectors:
            holds(step(e), goal)

    def bare():
        for e in effectors:
            step(e)

    return N_STEPS / best_of(bare if goal is None else with_goal)


def main() -> None:
    arm = PlanarArm()
    arm_rate = step_rate(arm, arm.default_goal)
    gripper_rate = step_rate(GripperBlock())
    print(f"(a) arm step + goal test: {arm_rate:,.0f} steps/s; gripper step (baseline): "
          f"{gripper_rate:,.0f} steps/s; ratio {arm_rate / gripper_rate:.2f} "
          f"(target >= 150,000: {'met' if arm_rate >= 150_000 else 'NOT met'})")
    starts = [arm.reset(np.random.default_rng(i)) for i in range(200)]

    def first_calls():
        arm._reach.steps.clear()  # the oracle's pass, not its memo
        return [arm.min_steps(s, arm.default_goal) for s in starts]

    reach = best_of(first_calls) / len(starts)
    again = best_of(lambda: [arm.min_steps(s, arm.default_goal) for s in starts]) / len(starts)
    joint = best_of(lambda: [arm.min_steps(s, arm.joint_goal()) for s in starts]) / len(starts)
    print(f"(b) reaching oracle {reach * 1e3:.3f} ms/call ({again * 1e3:.4f} ms repeated); "
          f"joint-goal oracle {joint * 1e3:.3f} ms/call; ratio {reach / joint:.1f}")


if __name__ == "__main__":
    main()
