"""Reading a run store back as results: runs grouped by configuration, curves over seeds with
confidence intervals, and the state of every run.

A configuration is one agent label at one sweep point; its runs are its seeds. Everything here
is computed from the run files alone, so a report or a table can be rebuilt at any time from a
store without rerunning anything.

A trial's quality is its step efficiency (steps / the world's `min_steps`; lower is better) on
worlds with a step oracle, and on a world whose quality is not a step count the entry of its
`trial_measure` that the world names as its `quality` (`Advection`: "cost_reduction", the
fraction of the oracle's cost reduction; higher is better). `Quality` says which, how to read
it from a trial and how to label it; `quality_of(world)` picks the world's own.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from hierarl.errors import SpecError
from hierarl.experiments.progress import saved_progress
from hierarl.experiments.stats import (BlockStats, Interval, block_statistics, iqm,
                                       stratified_bootstrap_ci)
from hierarl.experiments.store import RunRecord, RunStatus, RunStore
from hierarl.experiments.trials import block_means

__all__ = ["ConfigResult", "Quality", "QUALITIES", "EFFICIENCY", "COST_REDUCTION", "quality_of",
           "config_key", "group_records", "group_results", "learning_cost", "results_table", "store_status",
           "store_problems", "version_drift"]


@dataclass(frozen=True)
class Quality:
    """What a trial is judged by, and the words that label it.

    `name` is "efficiency" (the trial record's own field) or the key of the world's
    `trial_measure` entry; `lower_is_better` orders agents; `settled` is the level a learner
    must stay at (at or below, or at or above) for its learning cost to end; the other fields
    are the report's words: `noun` in headings and captions, `axis` on figure axes,
    `comparative` in "A ends {comparative} than B", `reference` the dashed line at 1.0, and
    `meaning` the sentences that define it for a reader.
    """

    name: str
    noun: str
    axis: str
    lower_is_better: bool
    settled: float
    comparative: str
    reference: str
    meaning: str

    def of(self, trial: dict) -> float:
        """The trial's value (NaN where its record has none)."""
        value = trial["efficiency"] if self.name == "efficiency" else \
            (trial.get("measure") or {}).get(self.name)
        return float("nan") if value is None else float(value)

    def reached(self, value: float, level: float) -> bool:
        """Whether `value` is at `level` or better."""
        return value <= level if self.lower_is_better else value >= level

    def oriented(self, values: np.ndarray) -> np.ndarray:
        """`values` turned so that lower is better (for statistics written that way)."""
        return values if self.lower_is_better else -values

    @property
    def bound(self) -> str:
        """The settled condition as written in a column heading, e.g. "≤ 1.5"."""
        return f"{'≤' if self.lower_is_better else '≥'} {self.settled:g}"


EFFICIENCY = Quality(
    "efficiency", "efficiency", "efficiency (primitive steps / minimum steps)", True, 1.5,
    "more efficient", "optimal (1.0)",
    "Efficiency is the primitive steps a trial took divided by the fewest steps that reach "
    "the goal from its start state: 1.0 is optimal, 2.0 took twice as many steps, and a "
    "failed trial counts as if it used the whole step cap. Lower is better everywhere.")
COST_REDUCTION = Quality(
    "cost_reduction", "cost reduction", "fraction of the oracle's cost reduction", False, 0.95,
    "with a higher cost reduction", "oracle (1.0)",
    "A trial is an episode of a fixed number of steps, judged by the fraction of the oracle's "
    "cost reduction it achieved, (J0 - J) / (J0 - J*) with J the episode's summed cost (the "
    "L2 norm of the wave over the cost window), J0 that cost without control and J* with the "
    "exact cancelling control from the same start: 1.0 is the oracle, 0 is doing nothing, "
    "below 0 is worse than doing nothing. Higher is better everywhere.")
QUALITIES = {q.name: q for q in (EFFICIENCY, COST_REDUCTION)}
"""The qualities a comparison can be judged by, by name (a world's `quality`)."""


def quality_of(world: Any) -> Quality:
    """The world's own quality: its `quality` attribute's entry of `QUALITIES`, efficiency
    where it declares none."""
    name = world.quality
    if name not in QUALITIES:
        raise SpecError(f"{world.name!r} declares quality {name!r}; known "
                        f"qualities are {sorted(QUALITIES)}")
    return QUALITIES[name]


def config_key(label: str, point: dict) -> str:
    """One configuration's name: its agent label, and its sweep point when there is one."""
    if not point:
        return label
    return label + " @ " + ", ".join(f"{k}={json.dumps(v)}" for k, v in sorted(point.items()))


@dataclass(frozen=True)
class ConfigResult:
    """The complete runs of one configuration, one row per seed.

    `curves` are block means of the quality (efficiency unless the store's world has another;
    seeds x blocks); `final` is each seed's mean over its last `last_blocks` blocks, the number
    a configuration is judged by.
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
    quality: Quality = EFFICIENCY

    def block_stats(self, rng: "np.random.Generator | int" = 0,
                    confidence: float = 0.95) -> list[BlockStats]:
        """Mean and IQM per block over seeds, with bootstrap intervals."""
        return block_statistics(self.curves, confidence, rng=rng, block=self.block)

    def final_interval(self, rng: "np.random.Generator | int" = 0,
                       confidence: float = 0.95) -> Interval:
        """IQM of the final quality over seeds, with its bootstrap interval."""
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


def group_results(store: RunStore, block: int = 50, last_blocks: int = 10,
                  quality: Quality = EFFICIENCY) -> list[ConfigResult]:
    """The store's complete runs by configuration, in sweep order, judged by `quality`; runs
    of one configuration with different trial counts cannot share one curve and are refused."""
    results = []
    for key, records in group_records(store).items():
        lengths = {len(r.trials) for r in records}
        if len(lengths) > 1:
            raise SpecError(f"configuration {key!r} has runs of {sorted(lengths)} trials; "
                            f"a store should hold one experiment")
        curves = np.array([block_means([quality.of(t) for t in r.trials], block)
                           for r in records], dtype=float)
        if not np.all(np.isfinite(curves)):
            raise SpecError(f"configuration {key!r} has trials without a finite {quality.name} "
                            f"(a world without a step oracle is judged by its own quality, "
                            f"e.g. {COST_REDUCTION.name!r}, not by efficiency)")
        config = records[0].config
        results.append(ConfigResult(
            key=key, label=config.get("label", key), point=config.get("point", {}),
            seeds=[r.header.get("seed") for r in records], curves=curves,
            final=curves[:, -last_blocks:].mean(axis=1),
            primitive_steps=np.array([sum(t["steps"] for t in r.trials) for r in records]),
            wall_seconds=np.array([sum(t.get("wall_seconds", 0.0) for t in r.trials)
                                   for r in records]),
            failures=np.array([sum(not t["success"] for t in r.trials) for r in records]),
            block=block, quality=quality))
    return results


def learning_cost(trials: Sequence[dict], block: int, threshold: float = EFFICIENCY.settled,
                  quality: Quality = EFFICIENCY) -> int | None:
    """Primitive steps before the first block from which every block mean of `quality` is
    at `threshold` or better (<= for efficiency); None when the last block is not (the run
    never settled). Why every later block: `hierarl.experiments.report`'s docstring."""
    means = block_means([quality.of(t) for t in trials], block)
    settled = len(means)
    while settled > 0 and quality.reached(means[settled - 1], threshold):
        settled -= 1
    if settled == len(means):
        return None
    return int(sum(t["steps"] for t in trials[:settled * block]))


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
    manifest's spec. A foreign file under one of the sweep's run ids counts as corrupt under
    the configuration the manifest names (its own header is not believed); a foreign file in
    a store without a manifest belongs to no configuration and is left to `store_problems`."""
    labels = _manifest_labels(store)
    has_manifest = store.read_manifest() is not None
    rows: dict[str, dict] = {}
    for rid, status in store.status().items():
        record = store.record(rid)
        believed = record is not None and record.config and status != "foreign"
        if status == "foreign":
            if not has_manifest:
                continue
            status = "corrupt"
        config = record.config if believed else None
        key = labels.get(rid) or (config_key(config.get("label", rid), config.get("point", {}))
                                  if config else rid)
        row = rows.setdefault(key, {"configuration": key, "complete": 0, "partial": 0,
                                    "failed": 0, "corrupt": 0, "pending": 0, "last_error": None})
        row[status] += 1
        if status in ("failed", "corrupt") and record is not None and record.problem:
            row["last_error"] = record.problem.strip().splitlines()[0]
    return list(rows.values())


_LISTED = 5  # file names a problem line names before "and N more"


def _files(entries: list[tuple[Path, str]] | list[Path] | list[str]) -> str:
    """A problem line's file names (with what is wrong with each, where known), at most
    `_LISTED` of them."""
    named = []
    for entry in entries[:_LISTED]:
        if isinstance(entry, tuple):
            path, why = entry
            named.append(f"{path.name} ({why})" if why else path.name)
        else:
            named.append(entry.name if isinstance(entry, Path) else str(entry))
    more = f"; and {len(entries) - _LISTED} more" if len(entries) > _LISTED else ""
    return "; ".join(named) + more


def store_problems(store: RunStore) -> list[str]:
    """One line per kind of trouble in `store` (missing, partial, foreign, damaged and
    unverified runs), each with its count and file names, empty for a store of complete,
    verified runs only: what `hierarl status` prints under its table and a report puts at
    its top, so results from an incomplete or tampered store never pass as whole."""
    audit = store.audit()
    where = store.directory
    lines = []
    if audit.missing:
        lines.append(f"{where}: {len(audit.missing)} run(s) of manifest.json missing (not "
                     f"started): {_files([f'{rid}.jsonl' for rid in audit.missing])}")
    for what, entries, note in (
            ("partial", audit.partial, "not counted"),
            ("foreign", audit.foreign, "not this store's runs, not counted"),
            ("damaged", audit.damaged, "not counted")):
        if entries:
            lines.append(f"{where}: {len(entries)} {what} run file(s), {note}: "
                         f"{_files(entries)}")
    saved = {rid: n for rid, n in saved_progress(where).items() if not store.complete(rid)}
    if saved:
        lines.append(f"{where}: {len(saved)} run(s) with saved progress, which --resume "
                     f"continues: " + ", ".join(f"{rid} ({n} trials)"
                                               for rid, n in saved.items()))
    if audit.unverified:
        lines.append(f"{where}: {len(audit.unverified)} complete run file(s) unverified "
                     f"(written before run footers carried a SHA-256 of their trials; "
                     f"counted): {_files(audit.unverified)}")
    drift = version_drift(store)
    if drift:
        differ = "; ".join(f"{name} {' or '.join(sorted(was))}, installed {now}"
                           for name, (was, now) in drift.items())
        pins = " ".join(f"{name}=={min(was)}" for name, (was, _) in drift.items()
                        if name not in ("python", "hierarl"))
        lines.append(f"{where}: written with other package versions than installed ({differ}). "
                     f"The learners' records do not depend on them (hierarl.approximators."
                     f"exact); bootstrap intervals (scipy), scikit-learn models and third-party "
                     f"baselines may." + (f" To rerun with the recorded ones: pip install {pins}"
                                           if pins else ""))
    return lines


def version_drift(store: RunStore) -> dict[str, tuple[set[str], str]]:
    """`{package: (versions its complete runs' headers record, installed version)}` for every
    package whose recorded versions are not just the installed one (`store.package_versions`
    lists which are recorded; a package not installed now shows as "none")."""
    from hierarl.experiments.store import package_versions

    installed = package_versions()
    recorded: dict[str, set[str]] = {}
    for rec in store.results():
        versions = (rec.header or {}).get("versions")
        if isinstance(versions, dict):
            for name, version in versions.items():
                recorded.setdefault(str(name), set()).add(str(version))
    return {name: (vs, installed.get(name, "none")) for name, vs in sorted(recorded.items())
            if vs != {installed.get(name)}}


def _manifest_labels(store: RunStore) -> dict[str, str]:
    """Run id -> configuration name, from the manifest's spec, whatever its procedure (empty
    when it has none or it no longer validates under this version of hierarl)."""
    from hierarl.experiments.procedures import cell_key, procedure_of, spec_of_store

    spec = spec_of_store(store.directory)
    if spec is None:
        return {}
    try:
        cells = procedure_of(spec).cells(spec)
    except (SpecError, ValueError):
        return {}
    return {c.run_id: cell_key(c) for c in cells}