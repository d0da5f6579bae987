"""A learned difference table's re-induction: incremental against every row afresh, in one run.

Run as `python benchmarks/bench_induction.py [--trials N] [--seed S]` (about a minute at the
defaults under load). The comparison's costliest learned-table run: the plan-learned agent
(`PlanLearned("learned")`) on the fetch world toward Obtain's goal, the goal changed to
fetching the block back at trial 800 (`hierarl compare`'s adaptation case "goal: fetch the
block back", its seed S). Its table re-induces a learned effect's conditions whenever its
operator meets a new pre-state, thousands of times over a memory of thousands of rows.

The run twice, interleaved with nothing else: as `DifferenceTable` induces (each outcome's
induction takes only the rows new since the last, `induction._Intersection`), and with every
outcome's induction memo dropped before each induction, so that every row is induced afresh
each time, as the table did before issue 15 (the same greedy, over all rows). CPU seconds
(`time.process_time`) of the whole run and of the inductions alone (`DifferenceTable._induce`),
their ratios, and the records, which must be identical (the script fails otherwise).
"""

from __future__ import annotations

import argparse
import time

from hierarl.experiments.compare import builtin_spec
from hierarl.experiments.spec import expand
from hierarl.experiments.store import _without_wall
from hierarl.planner import table

from _timing import positive_int

CASE = "adapt-goal-fetch-the-block-back"
LABEL = "plan-learned (learned)"


def _run(trials: int, seed: int, afresh: bool) -> tuple[list[dict], float, float]:
    """(records, CPU s of the run, CPU s in `_induce`) of the case's cell."""
    part = builtin_spec().experiments()[CASE].model_copy(update={"trials": trials})
    cell = next(c for c in expand(part) if c.label == LABEL and c.seed == seed)
    induce, induced = table.DifferenceTable._induce, table.DifferenceTable._induced
    spent = [0.0]

    def timed(self):
        c0 = time.process_time()
        try:
            induce(self)
        finally:
            spent[0] += time.process_time() - c0

    def from_row_0(self, outcome, memory):
        outcome.induction = None
        return induced(self, outcome, memory)

    table.DifferenceTable._induce = timed
    if afresh:
        table.DifferenceTable._induced = from_row_0
    try:
        records: list[dict] = []
        c0 = time.process_time()
        cell.execute(records, False)
        return _without_wall(records), time.process_time() - c0, spent[0]
    finally:
        table.DifferenceTable._induce, table.DifferenceTable._induced = induce, induced


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=positive_int, default=1200,
                        help="trials of the case (default 1200, the comparison's; the goal "
                             "changes at 800)")
    parser.add_argument("--seed", type=int, default=2, help="the case's seed (default 2, its "
                        "costliest of three)")
    args = parser.parse_args()
    fresh, fresh_cpu, fresh_induce = _run(args.trials, args.seed, afresh=True)
    ours, cpu, induce = _run(args.trials, args.seed, afresh=False)
    if ours != fresh:
        raise SystemExit("the incremental and the fresh induction give different records")
    print(f"{LABEL}, {CASE}, seed {args.seed}, {args.trials} trials: identical records")
    print(f"  every row afresh: {fresh_cpu:6.2f} CPU s, of which induction {fresh_induce:6.2f}")
    print(f"  incremental:      {cpu:6.2f} CPU s, of which induction {induce:6.2f}")
    print(f"  run x{fresh_cpu / cpu:.2f}, induction x{fresh_induce / induce:.1f}")


if __name__ == "__main__":
    main()
