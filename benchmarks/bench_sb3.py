"""Speed and learning of the Stable-Baselines3 baselines against the flat table, in one run.

Run as `python benchmarks/bench_sb3.py [--trials N] [--seeds S]` (needs the baselines extra:
`pip install torch==2.13.0 && pip install '.[baselines]'`; about 3.5 minutes at the default
50 trials x 2 seeds on one core). For each seed it runs `SB3("DQN")`, `SB3("PPO")`
and the flat tabular baseline `FlatQ(alpha=1)` (the comparison's) through `run_trials` on the
full `GripperBlock` with the step cap of 1000, on the same start states (seed k is
`[0, k]`, as in `hierarl compare`). Printed per agent: primitive steps per CPU second of
this process (torch runs on one thread, so CPU time is compute time, whatever else loads the
machine; wall-clock rates are printed beside) and its ratio to the flat table's in this run (what the networks, the replay buffer or rollouts and
SB3's Python loop cost per step), successes, and the efficiency per block of 10 trials (IQM is
left to the report; these are means over seeds). No target: it is a measurement.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hierarl import FlatQ, SB3, run_trials
from hierarl.experiments.trials import block_means
from hierarl.worlds import GripperBlock

BLOCK = 10
AGENTS = {"DQN (SB3)": SB3("DQN"), "PPO (SB3)": SB3("PPO"), "flat Q": FlatQ(alpha=1.0)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--seeds", type=int, default=2)
    args = parser.parse_args()
    rows = {}
    for label, agent in AGENTS.items():
        steps = wall = cpu = successes = 0
        curves = []
        for k in range(args.seeds):
            w0, c0 = time.perf_counter(), time.process_time()
            result = run_trials(GripperBlock(), agent, args.trials, [0, k])
            wall += time.perf_counter() - w0
            cpu += time.process_time() - c0
            steps += result.primitive_steps
            successes += sum(r["success"] for r in result.records)
            curves.append(block_means(result.efficiencies, BLOCK))
        rows[label] = (steps / cpu, steps / wall, cpu, successes, np.mean(curves, axis=0))
    flat_rate = rows["flat Q"][0]
    print(f"{args.trials} trials x {args.seeds} seeds, full GripperBlock, step cap 1000")
    for label, (rate, wall_rate, cpu, successes, curve) in rows.items():
        print(f"{label:10s} {rate:10,.0f} steps per CPU second ({wall_rate:,.0f} per wall "
              f"second; x{rate / flat_rate:.4f} of flat Q), {cpu:.1f} CPU s in all, "
              f"successes {successes}/{args.trials * args.seeds}, efficiency per {BLOCK} "
              f"trials: {' '.join(f'{b:.2f}' for b in curve)}")


if __name__ == "__main__":
    main()
