"""The trials procedure: learning trials toward a goal, with an optional change of task mid-run
and optional periodic tests.

A cell is a `RunConfig` (one agent at one sweep point with one seed; `spec.expand`), which
runs its trials through `TrialRun`. The summary is the world's quality (efficiency, or e.g.
Advection's cost reduction) over the last 10 blocks per configuration: mean, IQM with its 95 %
bootstrap interval over seeds, the first block, failed trials and throughput. With a
`milestone` trial, a table of how far learning had got by then: the block ending there, the
trials failed after it and the learning cost (steps until every later block is settled, median
over seeds; `results.learning_cost`). With periodic
tests (`evaluate`), a second table: the last test's success rate and held-out efficiency
(mean over seeds [95 % CI]), and how long learning took until a test was optimal (held-out
efficiency 1.0): trials, primitive steps and exploration steps before it, median over seeds.
"""

from __future__ import annotations

import json
from pathlib import Path

from hierarl.errors import SpecError
from hierarl.experiments.document import Document, Table, TableCell, Text
from hierarl.experiments.procedures import Procedure, Summary
from hierarl.experiments.results import (EFFICIENCY, Quality, group_records, group_results,
                                         learning_cost, quality_of, results_table)
from hierarl.experiments.stats import iqm, mean_interval, median_text, stratified_bootstrap_ci
from hierarl.experiments.spec import ExperimentSpec, RunConfig, expand
from hierarl.experiments.store import RunStore

__all__ = ["TrialsProcedure", "TRIALS", "summary_document"]


class TrialsProcedure(Procedure):
    """`ExperimentSpec` -> one `RunConfig` cell per sweep point x agent x seed."""

    name = "trials"
    spec_model = ExperimentSpec

    def cells(self, spec: ExperimentSpec) -> list[RunConfig]:
        """The spec's runs, each agent first asked whether it supports its world (a hierarchy
        built for another world, a planner on a continuous one): refused here, before any
        run starts, rather than failing in every run."""
        runs = expand(spec)
        checked: set[str] = set()
        for run in runs:
            key = json.dumps([run.label, run.point], sort_keys=True, default=str)
            if key not in checked:
                checked.add(key)
                reason = run.agent.factory(run.change).supports(run.world.build())
                if reason is not None:
                    raise SpecError(f"agents.{run.label}"
                                    f"{f' at {run.point}' if run.point else ''}: {reason}")
        if spec.change is not None and spec.change.goal:
            _check_goal(spec)
        return runs

    def summarize(self, spec: ExperimentSpec, out: Path, block: int | None = None) -> Summary:
        block = block or spec.block
        store = RunStore(out)
        quality = quality_of(spec.world.build())
        results = group_results(store, block, quality=quality)
        data = {"name": spec.name, "quality": quality.noun, "block": block,
                "results": results_table(results)}
        if spec.milestone is not None:
            data["milestone"] = _milestone(store, results, spec.milestone, block, quality)
        if spec.evaluate is not None:
            data["evaluate"] = spec.evaluate.model_dump(mode="json")
            data["evaluation"] = _evaluations(store, spec.seed)
        return Summary(self.document(spec, data), data)

    def document(self, spec: ExperimentSpec, data: dict) -> Document:
        return summary_document(data)


def summary_document(data: dict) -> Document:
    """The trials summary of `data` (`Summary.data`, i.e. `summary.json`): a function of the
    data alone, so a stored summary renders exactly as `hierarl run` printed it."""
    blocks = [Text("h1", data["name"]), _results_table(data)]
    if "milestone" in data:
        blocks.append(_milestone_table(data["milestone"]))
    if "evaluation" in data:
        blocks.append(_evaluation_table(data["evaluate"], data["evaluation"]))
    return Document(data["name"], blocks)


def _results_table(data: dict) -> Table:
    table = Table(f"{data['name']}: {data['quality']} over the last 10 blocks of "
                  f"{data['block']} trials",
                  ["configuration", "seeds", "mean", "IQM [95% CI]", "first block",
                   "failed trials", "steps/s"])
    for r in data["results"]:
        key = r["configuration"]
        table.rows.append([
            key, str(r["seeds"]), TableCell(f"{r['final_mean']:.3f}", f"{key}.mean"),
            TableCell(f"{r['final_iqm']:.3f} [{r['final_low']:.3f}, {r['final_high']:.3f}]",
                      f"{key}.iqm"),
            f"{r['first_block_mean']:.2f}",
            str(r["failures"]) if data["quality"] == EFFICIENCY.noun else "-",  # no goal to fail
            f"{r['steps_per_second']:,.0f}" if r["steps_per_second"] else "-"])
    return table


def _milestone(store: RunStore, results: list, at: int, block: int,
               quality: Quality) -> dict:
    """Per configuration: the block ending at trial `at` (IQM over seeds with its interval),
    the trials failed after it, and each seed's learning cost."""
    records = group_records(store)
    rows = []
    for r in results:
        column = r.curves[:, at // block - 1]
        ci = stratified_bootstrap_ci({r.key: column}, lambda s: iqm(s[r.key]), rng=0)
        runs = records[r.key]
        rows.append({"configuration": r.key, "seeds": len(r.seeds), "block_iqm": ci.estimate,
                     "block_low": ci.low, "block_high": ci.high,
                     "failures_after": sum(not t["success"] for run in runs
                                           for t in run.trials[at:]),
                     "trials_after": sum(len(run.trials[at:]) for run in runs),
                     "learning_costs": [learning_cost(run.trials, block, quality.settled,
                                                      quality) for run in runs]})
    return {"trial": at, "block": block, "settled": quality.bound, "results": rows}


def _milestone_table(m: dict) -> Table:
    at, block = m["trial"], m["block"]
    table = Table(f"By trial {at:,}: the block of trials {at - block + 1:,}-{at:,} (IQM over "
                  f"seeds [95% CI]), failed trials after it, learning cost (median over seeds)",
                  ["configuration", "seeds", f"block ending at trial {at:,}",
                   f"failed trials after trial {at:,}",
                   f"learning cost (steps until {m['settled']} for good)"])
    for r in m["results"]:
        key = r["configuration"]
        table.rows.append([
            key, str(r["seeds"]),
            TableCell(f"{r['block_iqm']:.3f} [{r['block_low']:.3f}, {r['block_high']:.3f}]",
                      f"{key}.milestone_block"),
            TableCell(f"{r['failures_after']:,} of {r['trials_after']:,}",
                      f"{key}.failures_after_milestone"),
            TableCell(median_text(r["learning_costs"], "never"), f"{key}.learning_cost")])
    return table


def _check_goal(spec: ExperimentSpec) -> None:
    """A changed goal names the changed world's variables, within their bounds."""
    change = spec.change
    space = (change.world or spec.world).build().space
    for name, value in change.goal.items():
        if name not in space.names:
            raise SpecError(f"change.goal.{name}: not a state variable of the world; its "
                            f"variables are {list(space.names)}")
        var = getattr(space, name)
        if not isinstance(value, str) and not var.low <= value <= var.high:
            raise SpecError(f"change.goal.{name}: given {value}; {name} ranges over "
                            f"[{var.low:g}, {var.high:g}]")


def _until_optimal(trials: list[dict]) -> dict:
    """One run's learning before its first optimal test (None where no test was)."""
    steps = explored = 0
    for t in trials:
        steps += t["steps"]
        explored += (t.get("info") or {}).get("exploration_steps", 0)
        if (t.get("evaluation") or {}).get("mean_efficiency") == 1.0:
            return {"trials": t["trial"] + 1, "steps": steps, "exploration_steps": explored}
    return {"trials": None, "steps": None, "exploration_steps": None}


def _evaluations(store: RunStore, seed: int) -> dict:
    out = {}
    for key, runs in group_records(store).items():
        tests = [[t["evaluation"] for t in r.trials if "evaluation" in t] for r in runs]
        if not all(tests):
            continue
        entry = {"seeds": len(runs),
                 "final_success_rate": mean_interval([t[-1]["success_rate"] for t in tests],
                                                     seed)}
        if all("mean_efficiency" in t[-1] for t in tests):
            entry["final_efficiency"] = mean_interval([t[-1]["mean_efficiency"] for t in tests],
                                                      seed)
            entry["until_optimal"] = [_until_optimal(r.trials) for r in runs]
        out[key] = entry
    return out


def _evaluation_table(e: dict, evaluations: dict) -> Table:
    how = "exploring and learning within each" if e["learn"] else "greedy, learning paused"
    table = Table(f"Tests every {e['every']} trial(s): {e['episodes']} episodes from held-out starts "
                  f"({how}); mean over seeds [95 % CI], medians over seeds",
                  ["configuration", "seeds", "last test: success", "last test: efficiency",
                   "trials until a test is optimal", "steps until then",
                   "exploration steps until then"])

    for key, entry in evaluations.items():
        until = entry.get("until_optimal")
        table.rows.append([
            key, str(entry["seeds"]),
            TableCell.interval(entry["final_success_rate"], ".3f", f"{key}.test_success"),
            TableCell.interval(entry["final_efficiency"], ".3f", f"{key}.test_efficiency")
            if "final_efficiency" in entry else "-",
            *([TableCell(median_text([u[k] for u in until], "never"), f"{key}.until_optimal.{k}")
               for k in ("trials", "steps", "exploration_steps")] if until else ["-"] * 3)])
    return table


TRIALS = TrialsProcedure()
