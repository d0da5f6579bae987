"""Runtime of learning runs and of the world, each against a baseline measured in this run.

Run as `python benchmarks/bench_runtime.py [--trials N]` (about a minute at the default 2000
trials; the compiled loop's first compilation by numba, cached on disk after, adds about 15
CPU-seconds once, printed apart and not in any ratio). Every ratio compares two measurements
taken in this run, printed beside the absolute rates. The learning runs' ratios are of CPU
seconds (`time.process_time`), not wall seconds: another process on the core stretches a run's
wall time, not its CPU time, so the ratio means the same on a loaded or a faster machine
(wall-clock ratios of one pair of runs were seen to vary 2.5x under load). Targets are printed
as PASS / MISS and never fail the script: speed depends on the machine.

(a) Primitive steps per second of the paper's configuration (`QSpec.utgoff_cohen_1998()`, the
    Obtain hierarchy, `run_trials` with its step cap of 1000) against the barest learner that
    solves the same task: the flat tabular one-step Q-learner `FlatQ` (alpha 0.3, gamma 0.95,
    epsilon 0.02) through the same `run_trials`, on the same world, goal and start states. The
    hierarchy runs in the Python loop (`loop="python"`, the reference) and in the compiled
    one (`loop="compiled"`, numba), whose records must be the same (checked). Ratio = the
    run's rate over the flat learner's: how much of the per-step budget the hierarchy, mapped
    states and ATIs cost. Targets for 2000 trials on one core: <= 10 s wall and >= 30,000
    steps/s, and issue 15's >= 0.6 x flat Q for the compiled loop. Without numba the compiled
    rows are left out.
(b) `GripperBlock.step` over a pre-drawn random effector sequence against a bare Python loop
    calling a no-op function as often; ratio = the world's rate over the loop's, i.e. the share
    of a step that is Python's call overhead. Target >= 1,000,000 steps/s.
(c) The default `QSpec()`, in Python and compiled, against the paper's configuration in
    Python, same trials and seed; ratio = steps/s over that baseline's; and the compiled
    default against flat Q from (a) (target >= 0.6).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np

import hierarl
from hierarl.examples import obtain
from hierarl.worlds import GripperBlock

from _timing import positive_int

SEED = 0
MAX_STEPS = 1000  # run_trials' default cap, shared by the flat baseline
TARGET_SECONDS = 10.0  # faithful run, 2000 trials
TARGET_RUN_RATE = 30_000
TARGET_WORLD_RATE = 1_000_000
TARGET_FLAT_RATIO = 0.6  # issue 15: 5x the Python loop's 0.12-0.15 x flat Q
N_WORLD_STEPS = 1_000_000
REPEATS = 5  # best of, for (b), interleaving the two loops against other load on the machine


@dataclass(frozen=True)
class _Timed:
    """A learning run and the CPU and wall seconds of the whole `run_trials` call (set-up
    included)."""

    result: hierarl.TrialsResult
    seconds: float  # CPU seconds of this process
    wall: float

    @property
    def steps(self) -> int:
        return self.result.primitive_steps

    @property
    def rate(self) -> float:
        """Primitive steps per CPU second."""
        return self.steps / self.seconds


def _timed(run) -> _Timed:
    """`run()`'s result with its CPU and wall seconds."""
    cpu, wall = time.process_time(), time.perf_counter()
    result = run()
    return _Timed(result, time.process_time() - cpu, time.perf_counter() - wall)


def _learning_run(trials: int, spec: hierarl.QSpec | None, loop: str = "python") -> _Timed:
    """Obtain on a fresh `GripperBlock` with `spec` (None: the default) in `loop`, timed
    whole."""
    world = GripperBlock()
    return _timed(lambda: hierarl.run_trials(world, obtain(world), trials=trials, seed=SEED,
                                             spec=spec, max_steps=MAX_STEPS, loop=loop))


def _same_records(a: _Timed, b: _Timed) -> bool:
    """Whether two runs' records are the same but for their wall times."""
    def strip(run: _Timed) -> list[dict]:
        return [{k: v for k, v in r.items() if k != "wall_seconds"} for r in run.result.records]
    return strip(a) == strip(b)


def _warm_up() -> bool:
    """Compile the compiled loop (or load it from numba's cache) before anything is timed,
    printing what that cost; False without numba."""
    from hierarl._numba import numba_missing

    missing = numba_missing()
    if missing:
        print(f"compiled loop: not measured ({missing})\n")
        return False
    cpu = time.process_time()
    for spec in (hierarl.QSpec.utgoff_cohen_1998(), None):
        _learning_run(2, spec, "compiled")
    print(f"compiled loop: {time.process_time() - cpu:.1f} CPU-s to compile it or load it from "
          f"numba's cache, before the timed runs\n")
    return True


def _row(label: str, run: _Timed, base_rate: float) -> None:
    """Print one learning run's line, its CPU rate as a ratio to `base_rate`."""
    print(f"    {label:<38}{run.steps:>11,}{run.seconds:>8.2f}{run.wall:>8.2f}"
          f"{run.rate:>12,.0f}{run.rate / base_rate:>8.2f}")


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def _header(title: str) -> None:
    print(title)
    print(f"    {'run':<38}{'steps':>11}{'CPU s':>8}{'wall s':>8}{'steps/s':>12}{'ratio':>8}")


def _compared(python: _Timed, compiled: _Timed, flat: _Timed) -> None:
    """The compiled run's line against the Python one's, and issue 15's target."""
    ratio = compiled.rate / flat.rate
    print(f"    compiled / Python loop: {compiled.rate / python.rate:.2f}x steps per CPU "
          f"second, identical records: {_same_records(compiled, python)}; target compiled "
          f">= {TARGET_FLAT_RATIO:g} x flat Q: {_verdict(ratio >= TARGET_FLAT_RATIO)} "
          f"({ratio:.2f})")


def bench_flat(faithful: _Timed, compiled: _Timed | None) -> _Timed:
    """(a): the faithful runs against the flat learner on the same start states (the same
    seed draws the same starts whatever the agent does); the flat run."""
    records = faithful.result.records
    world = GripperBlock()
    flat_q = hierarl.FlatQ(alpha=0.3, gamma=0.95, exploration=hierarl.EpsilonGreedy(0.02))
    flat = _timed(lambda: hierarl.run_trials(world, flat_q, trials=len(records), seed=SEED,
                                             max_steps=MAX_STEPS))
    assert [r["start"] for r in flat.result.records] == [r["start"] for r in records]

    _header(f"(a) {len(records)} trials on GripperBlock, seed {SEED}, the same start states; "
            f"ratio = steps per CPU second over the flat learner's")
    _row("flat tabular Q (baseline)", flat, flat.rate)
    _row("utgoff_cohen_1998, Python loop", faithful, flat.rate)
    fastest = faithful
    if compiled is not None:
        _row("utgoff_cohen_1998, compiled loop", compiled, flat.rate)
        _compared(faithful, compiled, flat)
        fastest = compiled
    wall = (f"{_verdict(fastest.wall <= TARGET_SECONDS)} ({fastest.wall:.1f} s)"
            if len(records) == 2000 else "n/a (the target is for 2000 trials)")
    print(f"    targets (the faster faithful run): wall <= {TARGET_SECONDS:g} s for 2000 "
          f"trials: {wall}; >= {TARGET_RUN_RATE:,} steps/s: "
          f"{_verdict(fastest.rate >= TARGET_RUN_RATE)}")
    return flat


def bench_default(faithful: _Timed, flat: _Timed, compiled: bool) -> None:
    """(c): the default spec's runs, same trials and seed as the faithful one."""
    trials = len(faithful.result.records)
    default = _learning_run(trials, None)
    _header("\n(c) default QSpec() against the faithful run in Python, same trials and seed; "
            "ratio = steps per CPU second over the faithful run's")
    _row("utgoff_cohen_1998, Python (baseline)", faithful, faithful.rate)
    _row("QSpec(), Python loop", default, faithful.rate)
    if compiled:
        fast = _learning_run(trials, None, "compiled")
        _row("QSpec(), compiled loop", fast, faithful.rate)
        print(f"    against flat Q in (a), {flat.rate:,.0f} steps/s: Python "
              f"{default.rate / flat.rate:.2f}, compiled {fast.rate / flat.rate:.2f}")
        _compared(default, fast, flat)


def _noop(effector: int) -> None:
    """The baseline of (b): a call that does nothing with its argument."""


def bench_world() -> None:
    """(b): the world's raw step rate against a loop of no-op calls."""
    rng = np.random.default_rng(SEED)
    world = GripperBlock()
    world.reset(rng)
    effectors = rng.integers(0, len(world.effectors), N_WORLD_STEPS).tolist()
    loops = [_noop, world.step]
    best = [np.inf] * len(loops)
    for _ in range(REPEATS):
        for i, call in enumerate(loops):
            start = time.perf_counter()
            for e in effectors:
                call(e)
            best[i] = min(best[i], time.perf_counter() - start)
    print(f"\n(b) {N_WORLD_STEPS:,} calls over pre-drawn random effectors, best of {REPEATS}; "
          f"ratio = calls/s over the no-op loop's")
    print(f"    {'loop':<34}{'calls/s':>12}{'ratio':>8}")
    for label, seconds in zip(["no-op function (baseline)", "GripperBlock().step"], best):
        print(f"    {label:<34}{N_WORLD_STEPS / seconds:>12,.0f}{best[0] / seconds:>8.2f}")
    rate = N_WORLD_STEPS / best[1]
    print(f"    target: >= {TARGET_WORLD_RATE:,} steps/s: {_verdict(rate >= TARGET_WORLD_RATE)}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=positive_int, default=2000,
                        help="trials per learning run in (a) and (c) (default 2000)")
    args = parser.parse_args()
    start = time.perf_counter()
    compiled = _warm_up()
    paper = hierarl.QSpec.utgoff_cohen_1998()
    faithful = _learning_run(args.trials, paper)
    fast = _learning_run(args.trials, paper, "compiled") if compiled else None
    flat = bench_flat(faithful, fast)
    bench_world()
    bench_default(faithful, flat, compiled)
    print(f"\ntotal {time.perf_counter() - start:.1f} s")
