"""Speed of the means-ends planner and of table learning, against the world's raw step rate.

Run as `python benchmarks/bench_planner.py` (about ten seconds). Every ratio compares two
measurements taken in this run. Targets print as PASS / MISS and never fail the script.

(a) `GripperBlock.step` calls per second over a pre-drawn random effector sequence: the
    baseline.
(b) Plans per second and median planning time per plan, `MeansEnds` with the declared table
    (and the model-derived one), one plan from every start state of the gripper world for the
    paper's goal (gripping 1, block elevation 20); ratio = plans/s over raw steps/s, and
    predicted steps per second of planning over raw steps/s. Target: median <= 1 ms per plan.
(c) `DifferenceTable.observe` updates per second on a learned (initially empty) table fed the
    transitions of a random walk, with and without the lazy re-induction of preconditions a
    plan would trigger after every update; ratio to the raw step rate.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from hierarl.planner import DifferenceTable, MeansEnds
from hierarl.domains.gripper import gripper_table
from hierarl.worlds import GripperBlock

GOAL = {"gripping": 1, "block_elevation": 20}
N_WORLD_STEPS = 300_000
N_OBSERVE = 20_000
TARGET_MEDIAN_MS = 1.0


def world_rate(world: GripperBlock) -> float:
    effectors = np.random.default_rng(0).integers(0, 6, N_WORLD_STEPS).tolist()
    world.reset(np.random.default_rng(0))
    step = world.step
    t0 = time.perf_counter()
    for e in effectors:
        step(e)
    return N_WORLD_STEPS / (time.perf_counter() - t0)


def planning(world: GripperBlock, table: DifferenceTable) -> tuple[float, float, float]:
    """(plans/s, median ms per plan, predicted plan steps per second of planning)."""
    planner = MeansEnds(table)
    planner.plan((8, -1, 5, 7, 0), GOAL)  # compile the table outside the timing
    times, steps = [], 0
    for start in world.start_states():
        t0 = time.perf_counter()
        plan = planner.plan(start, GOAL)
        times.append(time.perf_counter() - t0)
        steps += len(plan)
    total = sum(times)
    return len(times) / total, 1e3 * statistics.median(times), steps / total


def observing(world: GripperBlock, induce: bool) -> float:
    rng = np.random.default_rng(1)
    state = world.reset(rng)
    stream = []
    for e in rng.integers(0, 6, N_OBSERVE).tolist():
        post = world.step(e)
        stream.append((state, world.effectors[e].name, post))
        state = post
    table = DifferenceTable(world.space, [e.name for e in world.effectors])
    t0 = time.perf_counter()
    for pre, op, post in stream:
        table.observe(pre, op, post)
        if induce:
            table.version  # noqa: B018 -- what the agent's next plan attempt triggers
    return N_OBSERVE / (time.perf_counter() - t0)


def main() -> None:
    world = GripperBlock()
    raw = world_rate(world)
    print(f"(a) GripperBlock.step: {raw:,.0f} steps/s")
    for name, table in (("declared", gripper_table(world)),
                        ("model", DifferenceTable.from_model(world))):
        rate, median_ms, step_rate = planning(world, table)
        verdict = "PASS" if median_ms <= TARGET_MEDIAN_MS else "MISS"
        print(f"(b) {name} table: {rate:,.0f} plans/s, median {median_ms:.3f} ms per plan "
              f"[{verdict} <= {TARGET_MEDIAN_MS} ms]; plans/s : raw steps/s = {rate / raw:.5f}; "
              f"planned steps/s : raw steps/s = {step_rate / raw:.3f}")
    for induce in (False, True):
        rate = observing(world, induce)
        label = "observe + re-induction" if induce else "observe"
        print(f"(c) learned table, {label}: {rate:,.0f} updates/s; "
              f"ratio to raw steps/s = {rate / raw:.4f}")


if __name__ == "__main__":
    main()
