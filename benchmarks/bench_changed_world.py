"""What a changed world costs the declared planner: its trials after "block width 3" against
its trials before, in the same runs.

Run as `python benchmarks/bench_changed_world.py [--seeds N] [--before B] [--after A]` (about a
minute at the defaults). The built-in comparison's adaptation case "world: block width 3":
`Planner("declared")` on `GripperBlock()` for `B` trials (800), then retargeted to
`GripperBlock(block_width=3)` for `A` trials (400), seeds `[0, s]` as the comparison's. The
declared table is wrong after the change; it learns the new grip within a few trials, and from
then on means-ends analysis plans from every start: routes through entries that failed more
often than they worked are tried last (`MeansEnds`, "Doubtful entries last"; before, such an
entry made means-ends analysis fail on most starts and every plan was an A* search). Printed
per seed: CPU milliseconds per trial before and after the change, and the ratio after /
before.

(b) The same for one seed and the first `--cold` trials after the change (30) with the
planner's memos emptied before every plan (estimates, successors and plans remembered per
table version: `MeansEnds`, "Memos"), which is about what a plan cost before issue 15 (then an
estimate was not even remembered within one search), against the same trials with the memos.

Target (issue 15): after / before <= 10 (it was about 670; 19-26 with the memos alone).
"""

from __future__ import annotations

import argparse
import time

from hierarl.experiments.trials import TrialRun
from hierarl.planner import Planner
from hierarl.planner.agent import PlannerAgent
from hierarl.worlds import GripperBlock

from _timing import positive_int

TARGET = 10.0


def _cpu(run: TrialRun, trials: int, forget: bool = False) -> float:
    """CPU seconds per trial over the next `trials` of `run`; `forget` empties the planner's
    memos before every plan."""
    agent: PlannerAgent = run.agent
    planner = agent.planner
    if forget:
        plan = planner.plan

        def plan_afresh(*args, **kwargs):
            planner._estimates, planner._successors, planner._plans = {}, {}, {}
            return plan(*args, **kwargs)

        planner.plan = plan_afresh
    t0 = time.process_time()
    for _ in range(trials):
        run.step()
    if forget:
        del planner.plan
    return (time.process_time() - t0) / trials


def _changed(seed: int, before: int) -> tuple[TrialRun, float]:
    run = TrialRun(GripperBlock(), Planner("declared"), before + 10**6, seed=[0, seed])
    per_trial = _cpu(run, before)
    run.retarget(GripperBlock(block_width=3))
    return run, per_trial


def main(seeds: int, before: int, after: int, cold: int) -> None:
    t0 = time.perf_counter()
    print(f"(a) declared planner, {before} trials on GripperBlock() then {after} on "
          f"block_width=3; CPU ms per trial; ratio = after / before")
    print(f"    {'seed':<8}{'before':>10}{'after':>10}{'ratio':>8}")
    ratios = []
    for seed in range(seeds):
        run, unchanged = _changed(seed, before)
        changed = _cpu(run, after)
        ratios.append(changed / unchanged)
        print(f"    {seed:<8}{unchanged * 1e3:>10.2f}{changed * 1e3:>10.2f}{ratios[-1]:>8.1f}")
    worst = max(ratios)
    print(f"    target: after / before <= {TARGET:g} on every seed: "
          f"{'PASS' if worst <= TARGET else 'MISS'} (worst {worst:.1f})")

    print(f"\n(b) seed 0, the first {cold} trials after the change; ratio = without memos / "
          f"with")
    cost = {}
    for forget in (False, True):
        run, _ = _changed(0, before)
        cost[forget] = _cpu(run, cold, forget)
    print(f"    with memos {cost[False] * 1e3:.1f} ms per trial, without "
          f"{cost[True] * 1e3:.1f} ms: {cost[True] / cost[False]:.1f}x")
    print(f"\ntotal {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=3)
    parser.add_argument("--before", type=positive_int, default=800)
    parser.add_argument("--after", type=positive_int, default=400)
    parser.add_argument("--cold", type=positive_int, default=30)
    args = parser.parse_args()
    main(args.seeds, args.before, args.after, args.cold)
