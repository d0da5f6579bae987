"""Transitions per second of `DQNJoints` (the curriculum thesis's DQN, one head per joint)
against tabular `FlatQ` on the same arm, in one run.

Run as `python benchmarks/bench_dqn_joints.py [--transitions N]` (no extra: DQNJoints is
numpy; a few seconds at the default 10,000 transitions). Both learners run the thesis's
reaching task of `experiments/curriculum_reach_thesis.toml`: the 3-link `PlanarArm` (10-degree
lattice, limit 8) from the fixed start (-8, 0, 0), 50-step trials. DQNJoints learns from its
first transition (`learning_starts=0`: one Adam step on a minibatch of 32 per transition, the
steady state of a run); FlatQ backs up its table per step (its pessimistic -50 of
`curriculum_arm.toml`, so it follows its greedy path to the target instead of exploring).
Printed: transitions per CPU second of this process (OpenBLAS does not thread products this
small, so CPU time is compute time whatever else loads the machine; wall-clock rates beside),
and DQNJoints' rate as a ratio to FlatQ's in this run. No target: it is the measurement that
says how long the thesis's 250,000-transition runs take (`transitions / rate` per run).
"""

from __future__ import annotations

import argparse
import time

from hierarl import DQNJoints, FlatQ
from hierarl.domains.arm.world import PlanarArm
from hierarl.experiments.trials import TrialRun

from _timing import positive_int

EPISODE = 50


def _rate(factory, transitions: int) -> tuple[float, float]:
    world = PlanarArm([0.4, 0.3, 0.2], resolution=10.0, limit=8, target=[3, -4, 5],
                      start=[-8, 0, 0])
    run = TrialRun(world, factory, trials=transitions, seed=0, max_steps=EPISODE)
    run.step()  # warm-up: first allocations (the network's scratch arrays)
    done, w0, c0 = 0, time.perf_counter(), time.process_time()
    while done < transitions:
        done += run.step()["steps"]
    return done / (time.process_time() - c0), done / (time.perf_counter() - w0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--transitions", type=positive_int, default=10_000)
    args = parser.parse_args()
    flat_cpu, flat_wall = _rate(FlatQ(initial_value=-50.0), args.transitions)
    dqn_cpu, dqn_wall = _rate(DQNJoints(learning_starts=0, reward="shaped"), args.transitions)
    print(f"FlatQ       {flat_cpu:10,.0f} transitions/CPU s ({flat_wall:,.0f}/wall s)")
    print(f"DQNJoints   {dqn_cpu:10,.0f} transitions/CPU s ({dqn_wall:,.0f}/wall s)")
    print(f"ratio DQNJoints / FlatQ: {dqn_cpu / flat_cpu:.4f} "
          f"(FlatQ {flat_cpu / dqn_cpu:,.0f} x faster)")
    print(f"one 250,000-transition run: {250_000 / dqn_cpu / 60:.1f} CPU minutes")


if __name__ == "__main__":
    main()
