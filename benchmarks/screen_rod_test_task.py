"""Screen candidate test tasks for the shaping-transfer procedure by what makes one hard: the
steps uniform-0 Sarsa(lambda) takes to first reach the goal (the paper's baseline, > 100,000
on its 40 x 40 task), before any shaping run is spent on the task.

Run from the repository root: `python benchmarks/screen_rod_test_task.py [--runs N]
[--size S] [--task-seed T] [SHAPE ...]`, each SHAPE a JSON table of `TestTaskShape` fields
(default: `{}`, the generator's random boxes, and `{"walls": 1, "gap": 2}`, the regime's
task). Each run is the procedure's own `UniformCell` (value 0, seed index k, its named seed
stream), one test episode capped at 1,000,000 steps; printed: mean, median, range of the
first-reach steps over the runs and their CPU seconds (the cost of one uniform run's first
episode, for budgets).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from _timing import positive_int

from hierarl.experiments.procedures.shaping_transfer import TestTaskShape, UniformCell

CAP = 1_000_000


def first_reach(shape: TestTaskShape, size: int, task_seed: int, runs: int) -> list[int]:
    """Steps to first reach the goal of uniform-0 runs 0..runs-1 (a capped run counts CAP)."""
    steps = []
    for k in range(runs):
        cell = UniformCell(layout="homing", value=0.0, index=k, seed=0, test_size=size,
                           test_task_seed=task_seed, test_task=shape, test_episodes=1,
                           test_max_steps=CAP)
        summary, _ = cell.execute([])
        steps.append(summary["first_steps"]["0"] or CAP)
    return steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=positive_int, default=10)
    parser.add_argument("--size", type=positive_int, default=40)
    parser.add_argument("--task-seed", type=int, default=2006)
    parser.add_argument("shapes", nargs="*", default=["{}", '{"walls": 1, "gap": 2}'])
    args = parser.parse_args()
    for text in args.shapes:
        shape = TestTaskShape(**json.loads(text))
        start = time.process_time()
        steps = first_reach(shape, args.size, args.task_seed, args.runs)
        print(f"{text}: uniform 0, first reach over {args.runs} runs: mean {np.mean(steps):,.0f}, "
              f"median {np.median(steps):,.0f}, range {min(steps):,}-{max(steps):,} "
              f"({time.process_time() - start:.0f} CPU s)", flush=True)


if __name__ == "__main__":
    main()
