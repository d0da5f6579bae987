"""The flat tabular Q-learning baseline (`FlatQ`) on the paper's world: its speed and its curve.

Run as `python benchmarks/bench_flat.py [--trials N]` (about half a minute at the default
2000 trials). The speed is a ratio against a baseline measured in this run, printed beside the
absolute rates, so it means the same on a loaded or a faster machine.

(a) Primitive steps per second of `FlatQ()` learning on the full `GripperBlock` (the paper's
    goal and start distribution, `TrialRun` with its step cap of 1000, seed 0), against the
    world's raw step rate: `GripperBlock.step` over a pre-drawn random effector sequence, best of
    5. Ratio = the learner's rate over the world's, i.e. the share of a learning step that is the
    world's own step. Both trial loops, the compiled one (`FlatQAgent.loop = "auto"`, issue 15;
    numba's first compilation is done before the timing, in a few warm-up trials) and the
    Python one (`"python"`), with their ratio; the two runs' records must be identical (the
    script fails otherwise).
(b) The efficiency curve of the same run, mean per block of 100 trials, with the trial of the
    first success and the failures from trial 500 on, and the same for `FlatQ(alpha=1.0)`, the
    exact backup in a deterministic world, to show how much of the curve is the step size. The
    paper's hierarchy reaches a block mean of ~1.07-1.8 after 2000 trials (bench_runtime.py and
    `hierarl run` measure it on the same start states).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hierarl.activities import FlatQ
from hierarl.experiments.trials import TrialRun, TrialsResult
from hierarl.worlds import GripperBlock

from _timing import best_of, positive_int

SEED = 0
MAX_STEPS = 1000  # TrialRun's default cap, as for the hierarchy
BLOCK = 100
SETTLED = 500  # the paper's curve has settled by this trial
N_WORLD_STEPS = 1_000_000
REPEATS = 5  # best of, for the world's rate


def world_rate() -> float:
    """Raw `GripperBlock.step` calls per second over pre-drawn random effectors, best of 5."""
    rng = np.random.default_rng(SEED)
    world = GripperBlock()
    world.reset(rng)
    effectors = rng.integers(0, len(world.effectors), N_WORLD_STEPS).tolist()
    step = world.step

    def loop() -> None:
        for e in effectors:
            step(e)

    return N_WORLD_STEPS / best_of(loop, REPEATS)


def learning_run(agent: FlatQ, trials: int, loop: str = "auto") -> tuple[TrialsResult, float]:
    """`agent` on a fresh full `GripperBlock` in the trial loop `loop`, and the wall seconds
    of the whole run."""
    run = TrialRun(GripperBlock(), agent, trials, SEED, max_steps=MAX_STEPS)
    run.agent.loop = loop
    start = time.perf_counter()
    while not run.done:
        run.step()
    return run.result(), time.perf_counter() - start


def print_curve(label: str, result: TrialsResult) -> None:
    records = result.records
    first = next((f"trial {r['trial']}" for r in records if r["success"]), "none")
    late = [r for r in records if r["trial"] >= SETTLED]
    blocks = result.efficiency_curve(BLOCK)
    print(f"    {label}: {sum(r['success'] for r in records)} of {len(records)} trials reach the "
          f"goal (first: {first}); failures from trial {SETTLED} on: "
          f"{sum(not r['success'] for r in late)} of {len(late)}; "
          f"states seen: {records[-1]['info']['states_seen']:,}")
    for i in range(0, len(blocks), 10):
        print("      " + "".join(f"{b:>7.2f}" for b in blocks[i:i + 10]))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=positive_int, default=2000,
                        help="trials per learning run (default 2000)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    base = world_rate()
    learning_run(FlatQ(), 3)  # the compiled loop's first compilation (cached on disk after)
    default, seconds = learning_run(FlatQ(), args.trials)
    rate = default.primitive_steps / seconds
    python, python_seconds = learning_run(FlatQ(), args.trials, "python")
    python_rate = python.primitive_steps / python_seconds
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rs]  # noqa
    if strip(python.records) != strip(default.records):
        raise SystemExit("the compiled and the Python loop's records differ")

    print(f"(a) FlatQ() on GripperBlock, {args.trials} trials, seed {SEED}; "
          f"ratio = steps/s over the world's raw step rate")
    print(f"    {'run':<34}{'steps':>11}{'wall s':>9}{'steps/s':>12}{'ratio':>8}")
    print(f"    {'GripperBlock().step (baseline)':<34}{N_WORLD_STEPS:>11,}"
          f"{N_WORLD_STEPS / base:>9.2f}{base:>12,.0f}{1.0:>8.2f}")
    print(f"    {'FlatQ() learning, compiled loop':<34}{default.primitive_steps:>11,}"
          f"{seconds:>9.2f}{rate:>12,.0f}{rate / base:>8.2f}")
    print(f"    {'FlatQ() learning, Python loop':<34}{python.primitive_steps:>11,}"
          f"{python_seconds:>9.2f}{python_rate:>12,.0f}{python_rate / base:>8.2f}")
    print(f"    compiled / Python: x{rate / python_rate:.1f}, identical records")

    exact, _ = learning_run(FlatQ(alpha=1.0), args.trials)
    print(f"\n(b) efficiency (steps / min_steps, a failure charged the cap of {MAX_STEPS}), "
          f"mean per block of {BLOCK} trials")
    print_curve("FlatQ() (alpha 0.1)", default)
    print_curve("FlatQ(alpha=1.0)", exact)
    print(f"\ntotal {time.perf_counter() - t0:.1f} s")
