"""The trials procedure: learning trials toward a goal, with an optional change of task mid-run.

A cell is a `RunConfig` (one agent at one sweep point with one seed; `spec.expand`), which
runs its trials through `TrialRun`. The summary is the world's quality (efficiency, or e.g.
Advection's cost reduction) over the last 10 blocks per configuration: mean, IQM with its 95 %
bootstrap interval over seeds, the first block, failed trials and throughput.
"""

from __future__ import annotations

from pathlib import Path

from hierarl.experiments.document import Document, Table, TableCell, Text
from hierarl.experiments.procedures import Procedure, Summary
from hierarl.experiments.results import EFFICIENCY, group_results, quality_of, results_table
from hierarl.experiments.spec import ExperimentSpec, RunConfig, expand
from hierarl.experiments.store import RunStore

__all__ = ["TrialsProcedure", "TRIALS"]


class TrialsProcedure(Procedure):
    """`ExperimentSpec` -> one `RunConfig` cell per sweep point x agent x seed."""

    name = "trials"
    spec_model = ExperimentSpec

    def cells(self, spec: ExperimentSpec) -> list[RunConfig]:
        return expand(spec)

    def summarize(self, spec: ExperimentSpec, out: Path, block: int | None = None) -> Summary:
        quality = quality_of(spec.world.build())
        rows = results_table(group_results(RunStore(out), block or spec.block,
                                           quality=quality))
        table = Table(f"{spec.name}: {quality.noun} over the last 10 blocks of "
                      f"{block or spec.block} trials",
                      ["configuration", "seeds", "mean", "IQM [95% CI]", "first block",
                       "failed trials", "steps/s"])
        for r in rows:
            key = r["configuration"]
            table.rows.append([
                key, str(r["seeds"]), TableCell(f"{r['final_mean']:.3f}", f"{key}.mean"),
                TableCell(f"{r['final_iqm']:.3f} [{r['final_low']:.3f}, {r['final_high']:.3f}]",
                          f"{key}.iqm"),
                f"{r['first_block_mean']:.2f}",
                str(r["failures"]) if quality is EFFICIENCY else "-",  # no goal to fail
                f"{r['steps_per_second']:,.0f}" if r["steps_per_second"] else "-"])
        document = Document(spec.name, [Text("h1", spec.name), table])
        return Summary(document, {"name": spec.name, "quality": quality.noun, "results": rows})


TRIALS = TrialsProcedure()
