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

`--wiring N` (issue 15) measures instead what hierarl's wiring of SB3 saves: `SB3("DQN")` and
`SB3("PPO")` for N trials (seed [0, 0]) as `SB3Agent` builds them (`TrialVecEnv`, the policies
that switch modes only when they change, distributions unvalidated while learning, the trial
env's unchecked step) against SB3's stock wiring of the same env (`DummyVecEnv` over
`Monitor`, `"MlpPolicy"`, validated distributions, `WorldEnv.step`), interleaved, best of
`--repeats` in CPU seconds; the two wirings' records must be identical (the script fails
otherwise), and the ratio is stock / ours.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from typing import Iterator

import numpy as np

from hierarl import FlatQ, SB3, run_trials
from hierarl.experiments.trials import block_means
from hierarl.worlds import GripperBlock

BLOCK = 10
AGENTS = {"DQN (SB3)": SB3("DQN"), "PPO (SB3)": SB3("PPO"), "flat Q": FlatQ(alpha=1.0)}


@contextlib.contextmanager
def _stock_wiring() -> Iterator[None]:
    """SB3 wired as it comes, for the comparison: what `hierarl.baselines.sb3` used before
    issue 15, put back for the block."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from hierarl.baselines import _sb3_parts as parts, sb3
    from hierarl.worlds.gym import WorldEnv

    saved = (parts.TrialVecEnv, parts.QPolicy, parts.ActorCritic, sb3._unvalidated,
             sb3._TrialEnv._advance)
    parts.TrialVecEnv = lambda env: DummyVecEnv([lambda: Monitor(env)])
    parts.QPolicy = parts.ActorCritic = "MlpPolicy"
    sb3._unvalidated = contextlib.nullcontext
    sb3._TrialEnv._advance = WorldEnv.step
    try:
        yield
    finally:
        (parts.TrialVecEnv, parts.QPolicy, parts.ActorCritic, sb3._unvalidated,
         sb3._TrialEnv._advance) = saved


def _wiring(trials: int, repeats: int) -> None:
    """Our wiring against SB3's stock one, interleaved (the module docstring)."""
    from hierarl.experiments.store import _without_wall

    for label in ("DQN", "PPO"):
        best = {"ours": float("inf"), "stock": float("inf")}
        records = {}
        for _ in range(repeats):
            for wiring in ("stock", "ours"):
                with _stock_wiring() if wiring == "stock" else contextlib.nullcontext():
                    c0 = time.process_time()
                    result = run_trials(GripperBlock(), SB3(label), trials, [0, 0])
                    best[wiring] = min(best[wiring], time.process_time() - c0)
                records[wiring] = _without_wall(result.records)
        if records["ours"] != records["stock"]:
            raise SystemExit(f"{label}: the two wirings' records differ")
        steps = sum(r["steps"] for r in records["ours"])
        print(f"{label}: {trials} trials, {steps:,} steps; stock {best['stock']:.2f} CPU s "
              f"({best['stock'] / steps * 1e6:.0f} us per step), ours {best['ours']:.2f} "
              f"({best['ours'] / steps * 1e6:.0f} us per step): x{best['stock'] / best['ours']:.2f}, "
              f"identical records")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--wiring", type=int, default=0, metavar="N",
                        help="measure our SB3 wiring against SB3's stock one over N trials")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    if args.wiring:
        _wiring(args.wiring, args.repeats)
        return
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
