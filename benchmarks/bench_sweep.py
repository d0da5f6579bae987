"""Throughput of a sweep on 2 workers against the same sweep run sequentially, in one command.

Run as `python benchmarks/bench_sweep.py [--runs N] [--trials T] [--jobs J]` (about a minute
at the defaults: 24 runs of 300 Obtain trials). Both sweeps run the same spec through
`run_experiment` into fresh stores, so the ratio includes everything a user pays for: expanding the
spec, starting the loky workers, shipping results back and committing every run file. The
digests of the two stores are compared too: parallel execution must not change a number.

Target (the experiments issue): on a 2-core machine, 2 workers give >= 1.7x the throughput of
`sequential` on a sweep of >= 20 runs. Reported as PASS / MISS; it never fails the script
(speed depends on what else the machine is doing).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from hierarl.experiments.spec import ExperimentSpec
from hierarl.experiments.store import RunStore
from hierarl.experiments.procedures import run_experiment

TARGET_SPEEDUP = 1.7


def _spec(runs: int, trials: int) -> ExperimentSpec:
    """`runs` runs of the default Obtain hierarchy: two sweep points x runs/2 seeds."""
    return ExperimentSpec.model_validate({
        "name": "bench_sweep", "trials": trials, "seeds": max(1, runs // 2),
        "agents": {"q": {"kind": "hierarchy", "name": "obtain"}},
        "sweep": {"agents.q.spec.alpha": [0.2, 0.3]}})


def _timed(spec: ExperimentSpec, backend: str, jobs: int, out: Path) -> float:
    t0 = time.perf_counter()
    result = run_experiment(spec, out, backend=backend, n_jobs=jobs)
    wall = time.perf_counter() - t0
    assert result.ok and len(result.computed) == len(result.runs), result.failed
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=24)
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    spec = _spec(args.runs, args.trials)
    n = len(spec.points()) * spec.seeds
    print(f"{n} runs x {args.trials} trials; {os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory() as tmp:
        seq = _timed(spec, "sequential", 1, Path(tmp) / "seq")
        par = _timed(spec, "loky", args.jobs, Path(tmp) / "loky")
        same = RunStore(Path(tmp) / "seq").digest() == RunStore(Path(tmp) / "loky").digest()
    speedup = seq / par
    verdict = "PASS" if speedup >= TARGET_SPEEDUP else "MISS"
    print(f"sequential: {seq:6.1f} s  ({n / seq:.2f} runs/s)")
    print(f"loky -j {args.jobs}: {par:6.1f} s  ({n / par:.2f} runs/s)")
    print(f"throughput ratio loky/sequential = {speedup:.2f}  (target >= {TARGET_SPEEDUP}: "
          f"{verdict});  identical stores: {same}")


if __name__ == "__main__":
    main()
