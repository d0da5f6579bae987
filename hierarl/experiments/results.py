"""Reading a run store back as results: runs grouped by configuration, curves over seeds with
confidence intervals, and the state of every run.

A configuration is one agent label at one sweep point; its runs are its seeds. Everything here
is computed from the run files alone, so a report or a table can be rebuilt at any time from a
store without rerunning anything.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from hierarl.errors import SpecError
from hierarl.experiments.spec import ExperimentSpec, expand
from hierarl.experiments.stats import BlockStats, Interval, block_statistics, iqm, stratified_bootstrap_ci
from hierarl.experiments.store import RunRecord, RunStatus, RunStore
from hierarl.experiments.trials import block_means

__all__ = ["ConfigResult", "config_key", "group_records", "group_results", "results_table",
           "store_status"]


def config_key(label: str, point: dict) -> str:
    """One configuration's name: its agent label, and its sweep point when there is one."""
    if not point:
        return label
    return label + " @ " + ", ".join(f"{k}={json.dumps(v)}" for k, v in sorted(point.items()))


@dataclass(frozen=True)
class ConfigResult:
    """The complete runs of one configuration, one row per seed.

    `curves` are block means of efficiency (seeds x blocks); `final` is each seed's mean over
    its last `last_blocks` blocks, the number a configuration is judged by.
    """

    key: str
    label: str
    point: dict
    seeds: list[Any]
    curves: np.ndarray
    final: np.ndarray
    primitive_steps: np.ndarray
    wall_seconds: np.ndarray
    failures: np.ndarray
    block: int

    def block_stats(self, rng: "np.random.Generator | int" = 0,
                    confidence: float = 0.95) -> list[BlockStats]:
        """Mean and IQM per block over seeds, with bootstrap intervals."""
        return block_statistics(self.curves, confidence, rng=rng, block=self.block)

    def final_interval(self, rng: "np.random.Generator | int" = 0,
                       confidence: float = 0.95) -> Interval:
        """IQM of the final efficiency over seeds, with its bootstrap interval."""
        return stratified_bootstrap_ci({self.key: self.final}, lambda s: iqm(s[self.key]),
                                       confidence, rng=rng)


def group_records(store: RunStore, status: RunStatus = "complete") -> dict[str, list[RunRecord]]:
    """The store's runs of one `status` by configuration, in sweep order, each configuration's
    runs ordered by seed (the order of `ConfigResult.seeds`), so that a per-run number computed
    from the trials lines up with the curves; "failed" gives what diverged or raised."""
    if status == "complete":
        records = store.results()
    else:
        records = [r for r in (store.record(rid) for rid, s in store.status().items()
                               if s == status) if r is not None and r.header is not None]
    groups: dict[str, list[RunRecord]] = {}
    for record in records:
        config = record.config or {}
        key = config_key(config.get("label", record.run_id), config.get("point", {}))
        groups.setdefault(key, []).append(record)
    for runs in groups.values():
        runs.sort(key=lambda r: json.dumps(r.header.get("seed")))
    return groups


def group_results(store: RunStore, block: int = 50, last_blocks: int = 10) -> list[ConfigResult]:
    """The store's complete runs by configuration, in sweep order; runs of one configuration
    with different trial counts cannot share one curve and are refused."""
    results = []
    for key, records in group_records(store).items():
        lengths = {len(r.trials) for r in records}
        if len(lengths) > 1:
            raise SpecError(f"configuration {key!r} has runs of {sorted(lengths)} trials; "
                            f"a store should hold one experiment")
        curves = np.array([block_means([t["efficiency"] for t in r.trials], block)
                           for r in records], dtype=float)
        if not np.all(np.isfinite(curves)):
            raise SpecError(f"configuration {key!r} has non-finite efficiencies (a world "
                            f"without an oracle cannot be summarised by efficiency)")
        config = records[0].config
        results.append(ConfigResult(
            key=key, label=config.get("label", key), point=config.get("point", {}),
            seeds=[r.header.get("seed") for r in records], curves=curves,
            final=curves[:, -last_blocks:].mean(axis=1),
            primitive_steps=np.array([sum(t["steps"] for t in r.trials) for r in records]),
            wall_seconds=np.array([sum(t.get("wall_seconds", 0.0) for t in r.trials)
                                   for r in records]),
            failures=np.array([sum(not t["success"] for t in r.trials) for r in records]),
            block=block))
    return results


def results_table(results: list[ConfigResult], rng: "np.random.Generator | int" = 0,
                  confidence: float = 0.95) -> list[dict]:
    """One row per configuration: seeds, final efficiency (mean, IQM and its interval), first
    block mean, failures, primitive steps and trial throughput."""
    rows = []
    for r in results:
        ci = r.final_interval(rng, confidence)
        steps, wall = r.primitive_steps.sum(), r.wall_seconds.sum()
        rows.append({"configuration": r.key, "label": r.label, "point": r.point,
                     "seeds": len(r.seeds), "final_mean": float(r.final.mean()),
                     "final_iqm": ci.estimate, "final_low": ci.low, "final_high": ci.high,
                     "confidence": confidence, "first_block_mean": float(r.curves[:, 0].mean()),
                     "failures": int(r.failures.sum()), "primitive_steps": int(steps),
                     "steps_per_second": float(steps / wall) if wall > 0 else None})
    return rows


def store_status(store: RunStore) -> list[dict]:
    """Per configuration: how many runs are complete, partial, failed, corrupt and pending,
    and the last error of its failed runs. Runs not yet started are named through the
    manifest's spec."""
    labels = _manifest_labels(store)
    rows: dict[str, dict] = {}
    for rid, status in store.status().items():
        record = store.record(rid)
        config = record.config if record is not None and record.config else None
        key = config_key(config.get("label", rid), config.get("point", {})) if config \
            else labels.get(rid, rid)
        row = rows.setdefault(key, {"configuration": key, "complete": 0, "partial": 0,
                                    "failed": 0, "corrupt": 0, "pending": 0, "last_error": None})
        row[status] += 1
        if status in ("failed", "corrupt") and record is not None:
            row["last_error"] = (record.problem or "").strip().splitlines()[0] if record.problem \
                else None
    return list(rows.values())


def _manifest_labels(store: RunStore) -> dict[str, str]:
    """Run id -> configuration name, from the manifest's spec (empty when it has none or it
    no longer validates under this version of hierarl)."""
    manifest = store.read_manifest()
    if not manifest or "spec" not in manifest:
        return {}
    try:
        runs = expand(ExperimentSpec.model_validate(manifest["spec"]))
    except (SpecError, ValueError):
        return {}
    return {c.run_id: config_key(c.label, c.point) for c in runs}
