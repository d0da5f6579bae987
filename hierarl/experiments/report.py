"""The comparison report: a self-contained HTML page and a Markdown summary, rebuilt at any time
from a comparison directory (what `hierarl compare` writes) without rerunning anything.

Every number comes from the run files (`main/`, `sensitivity/`, one store per adaptation) and
the trained policies (`policies/*.pkl`); the directory's `comparison.json` says which is which.
Figures are matplotlib SVG inlined in the page, with no CSS, script or font from anywhere else,
so the page opens offline and can be mailed as one file.

The metrics, and why they are defined as they are:

* **final efficiency**: each seed's mean efficiency over its last 10 blocks (`group_results`);
  per agent the mean, and the IQM with its 95% bootstrap CI over seeds.
* **learning cost**: the primitive steps a run spent before the first block from which every
  later block mean is <= 1.5 -- the cost of learning until efficiency *stays* near optimal.
  "First block below 1.5" would reward one lucky block followed by a relapse; requiring every
  later block keeps the number about learning that holds. A run whose last block is above 1.5
  never settled ("never"). Per agent: the median over seeds, a never-settled seed counting as
  infinitely costly, so the median is "never" when at least half never settled.
* **compute time**, **goals**, **probability of improvement** and **divergence**: where they
  are computed (`compute_time`, `_different_tasks`, `stats.probability_of_improvement`,
  `diverged`).
* **adaptation** (the trials before and after a change of goal or world, one run per seed):
  the *level before* is the mean efficiency of the last `block` trials before the change; the
  *steps lost* are the steps used after the change beyond what the agent would have used at its
  level before, sum over after-trials of (efficiency - level before) x minimum steps, so a
  planner that was optimal and stays optimal loses 0 and an agent already wasting 20 % is not
  charged for it again; *trials to recover* is the first trial k after the change (0 = the
  change itself) from which the mean efficiency of k .. k+w-1 (w = block/5) is within 10 % of
  the level before, "not within N" when no such window starts in the N trials observed.
* **divergence**: a sensitivity run that failed with a `DivergenceError` (its Q function left
  `QSpec.q_limit`, or stayed past `QSpec.q_bound` for `q_bound_trials` trials), counted per
  configuration beside the other failures.

On a world without a step oracle the comparison's quality is the world's own
(`comparison.json`'s `quality`, `results.Quality`): for `Advection` the fraction of the
oracle's cost reduction, higher is better. Curves, the final table, the sensitivity figure
and the probability of improvement are then of that quality, labelled as such; learning cost
is the primitive steps before the first block from which every block mean is >= 0.95 (near
the oracle) for good; there are no adaptation cases (steps lost need minimum steps) and no
policy maps (an explained plan needs a difference table).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Sequence

import numpy as np

from hierarl.activities.flat import FlatQ
from hierarl.errors import HierarlError, SpecError
from hierarl.experiments import report_figures as figures
from hierarl.experiments.document import (Block, Bullets, Contents, Document, Figure, Row,
                                          Table, TableCell, Text, anchor_of)
from hierarl.experiments.results import (EFFICIENCY, QUALITIES, ConfigResult, Quality,
                                         group_records, group_results, learning_cost,
                                         store_problems)
from hierarl.experiments.rundir import inside
from hierarl.experiments.stats import (Interval, block_statistics, median_text,
                                       probability_of_improvement)
from hierarl.experiments.store import RunRecord, RunStore
from hierarl.experiments.trials import TrialRun

__all__ = ["Adaptation", "Comparison", "AdaptationResult", "read_comparison", "learning_cost",
           "ComputeTime", "compute_time", "root_goals", "adaptation_metrics", "write_report",
           "comparison_problems", "MainRow", "main_rows", "main_results", "main_table", "SensitivityRow",
           "sensitivity_rows", "adaptation_results", "adaptation_table", "diverged", "Finding",
           "findings", "SETTLED", "RNG_SEED"]

SETTLED = EFFICIENCY.settled
"""Efficiency a learner must stay at or under for its learning cost to end (issue #5)."""
RNG_SEED = 20250101
"""Seed of every bootstrap in the report, so the same runs give the same page."""
_RECOVERED = 0.10  # trials to recover: back within 10 % of the level before the change
_WRITER = ("`hierarl compare` writes comparison.json, main/ (a run store), sensitivity/, one "
           "store per adaptation and policies/*.pkl")


# ------------------------------------------------------------------------ the directory

@dataclass(frozen=True)
class Adaptation:
    """One adaptation experiment: its store and the trial at which the change happened."""

    name: str
    store: RunStore
    at: int
    description: str


@dataclass(frozen=True)
class Comparison:
    """What `comparison.json` says, with every path resolved and checked."""

    directory: Path
    name: str
    world: str
    block: int
    main: RunStore
    sensitivity: RunStore | None
    adaptations: list[Adaptation]
    policies: dict[str, Path]
    plan_start: dict[str, float]
    wall_seconds: float | None
    baselines: RunStore | None = None  # agents run for fewer trials (the SB3 baselines)
    left_out: dict[str, str] = field(default_factory=dict)  # label: what would install it
    description: str = ""  # the spec's own words, e.g. that its oracle is approximate
    quality: Quality = EFFICIENCY  # what trials are judged by (the world's own, if not steps)


def _store(directory: Path, sub: Any, what: str) -> RunStore:
    path = inside(directory, sub, directory / "comparison.json")
    if not path.is_dir():
        raise SpecError(f"{directory} is not a complete comparison: {what} store {sub!r} (from "
                        f"comparison.json) is not a directory there; {_WRITER}")
    return RunStore(path, read_once=True)  # a report reads each run many times


def read_comparison(directory: "str | Path") -> Comparison:
    """Read and check `directory/comparison.json`; `SpecError` names the missing file or field
    and what `hierarl compare` writes."""
    directory = Path(directory)
    path = directory / "comparison.json"
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError:
        raise SpecError(f"{directory} is not a comparison directory: it has no comparison.json; "
                        f"{_WRITER} (run `hierarl compare --out ...` first)") from None
    except ValueError as e:
        raise SpecError(f"{path} is not JSON: {e}") from None
    if not isinstance(meta, dict) or meta.get("schema") != 1:
        raise SpecError(f"{path}: schema {meta.get('schema') if isinstance(meta, dict) else None!r}"
                        f" is not supported (this hierarl reads comparison schema 1)")
    missing = [k for k in ("name", "world", "block", "main", "adaptations", "policies",
                           "plan_start") if k not in meta]
    if missing:
        raise SpecError(f"{path} lacks field(s) {missing}; {_WRITER}")
    main = _store(directory, meta["main"], "main")
    adaptations = []
    for i, a in enumerate(meta["adaptations"]):
        lacking = [k for k in ("name", "dir", "at") if k not in a]
        if lacking:
            raise SpecError(f"{path}: adaptations[{i}] lacks field(s) {lacking}")
        adaptations.append(Adaptation(a["name"], _store(directory, a["dir"], "adaptation"),
                                      int(a["at"]), a.get("description", "")))
    policies = {label: inside(directory, p, path) for label, p in meta["policies"].items()}
    for label, p in policies.items():
        if not p.is_file():
            raise SpecError(f"{path}: the policy of {label!r} is {p}, which does not exist; "
                            f"{_WRITER}")
    sensitivity, baselines = meta.get("sensitivity"), meta.get("baselines")
    quality = meta.get("quality", EFFICIENCY.name)
    if quality not in QUALITIES:
        raise SpecError(f"{path}: quality {quality!r} is unknown; known qualities are "
                        f"{sorted(QUALITIES)}")
    return Comparison(directory, meta["name"], meta["world"], int(meta["block"]),
                      main,
                      _store(directory, sensitivity, "sensitivity") if sensitivity else None,
                      adaptations, policies, dict(meta["plan_start"] or {}),
                      (meta.get("timing") or {}).get("wall_seconds"),
                      _store(directory, baselines, "baselines") if baselines else None,
                      dict(meta.get("left_out") or {}), str(meta.get("description") or ""),
                      QUALITIES[quality])


# ------------------------------------------------------------------------------ metrics

class ComputeTime(NamedTuple):
    """Seconds per decision and per trial over all trials of some runs (see `compute_time`)."""

    per_decision: float
    per_trial_mean: float
    per_trial_median: float


def compute_time(records: Sequence[RunRecord]) -> ComputeTime:
    """Seconds per decision, and the mean and median seconds per trial, over all trials of
    `records`. The mean is what the runs cost (it times the trial count to the total); the
    median is what a typical trial costs, which a one-off cost (the planner's model table,
    built on its first prediction) does not move."""
    trials = [t for r in records for t in r.trials]
    walls = [t.get("wall_seconds", 0.0) for t in trials]
    wall = sum(walls)
    decisions = sum(t["decisions"] for t in trials)
    return ComputeTime(wall / decisions if decisions else math.nan,
                       wall / len(trials) if trials else math.nan,
                       float(np.median(walls)) if walls else math.nan)


@dataclass(frozen=True)
class AdaptationResult:
    """One run's adaptation to a change (definitions in the module docstring)."""

    before: float
    after_first: float
    steps_lost: float
    recovery: int | None
    after_trials: int


def _split(trials: Sequence[dict], at: int) -> tuple[list[dict], list[dict]]:
    """The trials before and after the change at trial `at`."""
    return [t for t in trials if t["trial"] < at], [t for t in trials if t["trial"] >= at]


def adaptation_metrics(trials: Sequence[dict], at: int, window: int,
                       tolerance: float = _RECOVERED) -> AdaptationResult:
    """Level before, steps lost and trials to recover of one run around the change at `at`,
    the level measured over the last `window` trials before it and recovery in windows of
    `max(1, window // 5)` trials."""
    before, after = _split(trials, at)
    if not before or not after:
        raise SpecError(f"an adaptation run needs trials before and after the change at trial "
                        f"{at}; it has {len(before)} before and {len(after)} after")
    level = float(np.mean([t["efficiency"] for t in before[-window:]]))
    eff = np.array([t["efficiency"] for t in after], dtype=float)
    lost = float(sum((t["efficiency"] - level) * t["min_steps"] for t in after))
    w = max(1, window // 5)
    rolling = np.convolve(eff, np.ones(w) / w, mode="valid") if len(eff) >= w else np.array([])
    back = np.flatnonzero(rolling <= level * (1 + tolerance))
    return AdaptationResult(level, float(eff[:window].mean()), lost,
                            int(back[0]) if back.size else None, len(after))


# ------------------------------------------------------------- the main table, as data

@dataclass(frozen=True)
class MainRow:
    """One agent's row of the report's main table, as numbers (the page renders them; so does
    the verdict `hierarl compare` prints, which must never disagree with the page).

    `final` is the IQM of the seeds' final quality with its 95 % bootstrap interval (seeded by
    `RNG_SEED`); `costs` the learning cost of each seed (None: it never settled), of which the
    table shows the median (`learning_cost`, None when at least half never settled)."""

    key: str
    seeds: int
    final_mean: float
    final: Any  # stats.Interval
    first_block_mean: float
    failures: int
    costs: tuple
    timing: ComputeTime
    worst_block: float = math.nan  # the worst block mean of any seed (for "optimal throughout")

    @property
    def learning_cost(self) -> float | None:
        """Median learning cost over seeds, a never-settled seed counting as infinite; None
        when the median is infinite."""
        finite = [math.inf if v is None else v for v in self.costs]
        med = float(np.median(finite)) if finite else math.inf
        return None if math.isinf(med) else med

    @property
    def never(self) -> int:
        """Seeds that never settled."""
        return sum(v is None for v in self.costs)

    @property
    def final_text(self) -> str:
        """The final IQM and its interval as the table prints it, e.g. "1.070 [1.050, 1.090]"."""
        return _ci(self.final)

    @property
    def learning_cost_text(self) -> str:
        """The learning cost as the table prints it, e.g. "45,751" or "never (2 of 3 ...)"."""
        return median_text(list(self.costs), "never")

    def to_json(self) -> dict:
        """The row as plain JSON data (`from_json` reads it back): what a documented table is
        stored as, so it can be rendered again without the runs."""
        return {"key": self.key, "seeds": self.seeds, "final_mean": self.final_mean,
                "final": dataclasses.asdict(self.final),
                "first_block_mean": self.first_block_mean, "failures": self.failures,
                "costs": list(self.costs), "timing": self.timing._asdict(),
                "worst_block": self.worst_block}

    @classmethod
    def from_json(cls, data: dict) -> "MainRow":
        """The row `to_json` wrote."""
        return cls(data["key"], data["seeds"], data["final_mean"], Interval(**data["final"]),
                   data["first_block_mean"], data["failures"], tuple(data["costs"]),
                   ComputeTime(**data["timing"]), data["worst_block"])


def main_rows(c: Comparison, main: Sequence[ConfigResult] | None = None,
              records: dict[str, list[RunRecord]] | None = None) -> list[MainRow]:
    """The main table's rows, one per agent of `main` (default: the main and baseline stores'
    complete runs), in the page's order."""
    if main is None:
        main = main_results(c)
    records = _records(c) if records is None else records
    q = c.quality
    rows = []
    for r in main:
        runs = records[r.key]
        rows.append(MainRow(
            r.key, len(r.seeds), float(r.final.mean()), r.final_interval(rng=_rng()),
            float(r.curves[:, 0].mean()), int(r.failures.sum()),
            tuple(learning_cost(rec.trials, c.block, q.settled, q) for rec in runs),
            compute_time(runs), float(q.oriented(r.curves).max())))
    return rows


def _records(c: Comparison) -> dict[str, list[RunRecord]]:
    """The complete runs of the main table's agents: the main store's and the baselines'."""
    return {**group_records(c.main), **(group_records(c.baselines) if c.baselines else {})}


def main_results(c: Comparison) -> list[ConfigResult]:
    """The agents of the main table: the main store's configurations, then the baselines'."""
    return group_results(c.main, c.block, quality=c.quality) + (
        group_results(c.baselines, c.block, quality=c.quality) if c.baselines else [])


def main_table(rows: Sequence[MainRow], q: Quality,
               tasks: dict[str, tuple[str, float]] | None = None) -> Table:
    """The report's main table of `rows` judged by `q`; `tasks` (agent -> its root goal's
    text and its oracle's mean minimum steps) adds two columns where agents pursue different
    goals. A function of the rows alone, so a table stored as rows (`MainRow.to_json`)
    renders exactly as the page does."""
    table = Table(f"Final {q.noun}, learning cost and compute time (main runs)",
                  ["agent", *(["root goal", "oracle: mean min steps"] if tasks else []),
                   "seeds", "final mean", "final IQM [95% CI]", "first block mean",
                   "failed trials", f"learning cost (steps until {q.bound} for good)",
                   "time per decision (µs)", "time per trial, mean (ms)",
                   "time per trial, median (ms)"])
    for row in rows:
        table.rows.append([
            row.key, *([TableCell(tasks[row.key][0], f"goal:{row.key}"),
                        _f(tasks[row.key][1], 1)] if tasks else []),
            str(row.seeds), TableCell(_f(row.final_mean), f"final_mean:{row.key}"),
            TableCell(row.final_text, f"final_iqm:{row.key}"),
            _f(row.first_block_mean),
            str(row.failures) if q is EFFICIENCY else "—",  # no goal to fail: episodes
            TableCell(row.learning_cost_text, f"learning_cost:{row.key}"),
            _f(row.timing.per_decision * 1e6, 1),
            TableCell(_f(row.timing.per_trial_mean * 1e3, 2), f"time_mean:{row.key}"),
            TableCell(_f(row.timing.per_trial_median * 1e3, 2), f"time_median:{row.key}")])
    return table


def diverged(problem: str | None) -> bool:
    """Whether a failed run's recorded error is a divergence (its Q function left
    `QSpec.q_limit` or stayed past `QSpec.q_bound`): an expected outcome of a specification,
    not a fault of the run."""
    return (problem or "").startswith("DivergenceError")


@dataclass(frozen=True)
class SensitivityRow:
    """One sweep point of the sensitivity store: its complete seeds' final interval (None when
    every seed failed) and its failed runs (`diverged` of them by divergence)."""

    key: str
    name: str
    complete: int
    final: Any  # stats.Interval | None
    failed: tuple
    diverged: int

    @property
    def total(self) -> int:
        return self.complete + len(self.failed)


def sensitivity_rows(c: Comparison) -> list[SensitivityRow]:
    """The sensitivity table's rows (empty without a sensitivity store), complete points first,
    then the points where every seed failed."""
    if c.sensitivity is None:
        return []
    done = {r.key: r for r in group_results(c.sensitivity, c.block, quality=c.quality)}
    failed = group_records(c.sensitivity, "failed")
    rows = []
    for key in list(done) + [k for k in failed if k not in done]:
        bad = failed.get(key, [])
        config = done.get(key)
        point = config.point if config else bad[0].config.get("point", {})
        label = config.label if config else bad[0].config.get("label", key)
        rows.append(SensitivityRow(
            key, _short(label, point), len(config.seeds) if config else 0,
            config.final_interval(rng=_rng()) if config else None, tuple(bad),
            sum(diverged(r.problem) for r in bad)))
    return rows


def adaptation_results(c: Comparison, a: Adaptation) -> dict[str, list[AdaptationResult]]:
    """Each agent's adaptation metrics in case `a`, one per complete seed."""
    return {key: [adaptation_metrics(r.trials, _change_at(runs, a), c.block) for r in runs]
            for key, runs in group_records(a.store).items()}


@dataclass(frozen=True)
class Finding:
    """One sentence of the verdict, and the report section (its anchor) that shows it."""

    text: str
    section: str


def findings(c: Comparison, rows: Sequence[MainRow] | None = None,
             limit: int = 6) -> list[Finding]:
    """At most `limit` sentences that answer the comparison's question, each stated from the
    measured numbers: every agent's final quality and learning cost (best first), what the
    first adaptation case cost each agent, and which sensitivity variants diverged or failed.
    Generated, never written by hand, so they cannot drift from the tables they summarise."""
    q = c.quality
    rows = list(main_rows(c) if rows is None else rows)
    tail: list[Finding] = []
    if c.adaptations:
        a = c.adaptations[0]
        lost = adaptation_results(c, a)
        if lost:
            parts = sorted(((float(np.mean([m.steps_lost for m in ms])), key)
                            for key, ms in lost.items()))
            tail.append(Finding(
                f"after the change '{a.name}' at trial {a.at}, steps lost (mean over seeds): "
                + ", ".join(f"{key} {v:,.0f}" for v, key in parts)
                + (" (negative: better than before the change)" if parts[0][0] < 0 else ""),
                "adaptation"))
    sens = sensitivity_rows(c)
    if sens:
        bad = [s for s in sens if s.failed]
        if bad:
            tail.append(Finding("; ".join(
                f"{s.name}: diverged in {s.diverged} of {s.total} seeds" if s.diverged ==
                len(s.failed) else f"{s.name}: failed in {len(s.failed)} of {s.total} seeds"
                + (f" ({s.diverged} diverged)" if s.diverged else "") for s in bad),
                "sensitivity"))
        else:
            best = min((s for s in sens if s.final is not None),
                       key=lambda s: q.oriented(np.array([s.final.estimate]))[0])
            tail.append(Finding(
                f"every sensitivity variant completed; the best is {best.name} (final "
                f"{_ci(best.final)})", "sensitivity"))
    ranked = sorted(rows, key=lambda r: q.oriented(np.array([r.final.estimate]))[0])
    room = max(limit - len(tail), min(3, len(ranked)))
    return ([Finding(_agent_finding(r, q), "curves") for r in ranked[:room]]
            + tail[:max(0, limit - room)])


def _agent_finding(r: MainRow, q: Quality) -> str:
    """One agent's sentence: optimal from its first block, or where it ends and what its
    learning cost."""
    if q is EFFICIENCY and abs(r.worst_block - 1.0) < 1e-9:  # every block of every seed
        return f"{r.key} is optimal from trial 1 (final {r.final_text})"
    if r.learning_cost is None:
        return (f"{r.key} ends at {r.final_text} and never stays at {q.bound} "
                f"({r.never} of {r.seeds} seeds never settled)")
    if r.learning_cost == 0:
        return f"{r.key} is at {q.bound} from its first block on (final {r.final_text})"
    return (f"{r.key} ends at {r.final_text} after {r.learning_cost:,.0f} primitive steps "
            f"of learning")


def _f(x: float | None, digits: int = 3) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def _ci(interval: Any) -> str:
    """An interval (`stats.Interval`) as "1.070 [1.050, 1.090]"; "—" for None."""
    return "—" if interval is None else (
        f"{_f(interval.estimate)} [{_f(interval.low)}, {_f(interval.high)}]")


def _rng() -> np.random.Generator:
    return np.random.default_rng(RNG_SEED)


# ---------------------------------------------------------------------------- sections

def _how_to_read(q: Quality) -> str:
    return (
        f"{q.meaning} Each "
        "agent ran on the same start states with the same seeds; curves show the interquartile "
        "mean (IQM, the mean of the middle half of the seeds) per block of trials with a shaded "
        "95 % bootstrap confidence band over seeds, so a band that excludes another curve is a "
        f"difference the seeds support. Final {q.noun} is each seed's mean over its last 10 "
        f"blocks. Learning cost is the primitive steps spent before {q.noun} stayed at or "
        f"{'below' if q.lower_is_better else 'above'} {q.settled:g} for good. Every number on "
        "this page is computed from the run files in the "
        "comparison directory; `hierarl report DIR` rebuilds the page without rerunning anything.")


def _plural(noun: str) -> str:
    return noun[:-1] + "ies" if noun.endswith("y") else noun + "s"


def _main_section(c: Comparison, main: list[ConfigResult],
                  styles: dict[str, tuple[str, str]]) -> list[Block]:
    records, q = _records(c), c.quality
    curves = []
    for r in main:
        stats = r.block_stats(rng=_rng())
        curves.append(figures.Curve(r.key, np.array([s.trials.stop for s in stats]),
                                    *(np.array([getattr(s, f) for s in stats])
                                      for f in ("iqm", "iqm_low", "iqm_high")), *styles[r.key]))
    blocks: list[Block] = [
        Text("h2", f"{q.noun.capitalize()} curves ({_budget(c.main)}, blocks of {c.block})",
             anchor="curves"),
        Figure("efficiency", figures.efficiency_figure(
            curves, "efficiency", f"{c.name}: IQM {q.noun} per block of {c.block} trials",
            f"trial (end of each block of {c.block})", ylabel=q.axis, reference=q.reference,
            log=None if q.lower_is_better else False),
            f"IQM of the block-mean {q.noun} over seeds, one point per block of {c.block} "
            "trials, with its 95 % bootstrap band; the dashed line is optimal.")]
    goals = {r.key: root_goals(records[r.key]) for r in main}
    differ = len({json.dumps(g) for g in goals.values()}) > 1
    tasks = {r.key: (_goal_text(goals[r.key]), _mean_min_steps(records[r.key]))
             for r in main} if differ else None
    table = main_table(main_rows(c, main, records), q, tasks)
    blocks.append(table)
    blocks.append(Text("p", "Time per trial: the mean is the runs' wall time over their "
                             "trials, what they cost; the median is the typical trial, which a "
                             "one-off cost (a planner's model table, built on its first "
                             "prediction) does not move."))
    blocks.extend(_baselines_note(c))
    if len(main) > 1:
        pairs = Table(f"Probability of improvement: P(A ends {q.comparative} than B), over "
                       f"seeds' final {_plural(q.noun)} (0.5 = no difference)",
                       ["A", "B", "P(A better than B) [95% CI]"])
        for a, b in itertools.combinations(main, 2):
            p = probability_of_improvement(q.oriented(a.final), q.oriented(b.final), rng=_rng())
            pairs.rows.append([a.key, b.key, _ci(p)])
        blocks.append(pairs)
        if differ:
            blocks.append(Text("p", _different_tasks(main, goals)))
    return blocks


def root_goals(runs: Sequence[RunRecord]) -> list[dict]:
    """The distinct root goals the trials of `runs` were measured against, in order of first
    appearance (empty for run files written before trials recorded their goal)."""
    seen: dict[str, dict] = {}
    for r in runs:
        for t in r.trials:
            if "goal" in t:
                seen.setdefault(json.dumps(t["goal"], sort_keys=True), t["goal"])
    return list(seen.values())


def _goal_text(goals: Sequence[dict]) -> str:
    """A root goal as "q0=3, q1=-5" (one of several: how many, and the first)."""
    if not goals:
        return "not recorded"
    first = figures.assignments(goals[0])
    return first if len(goals) == 1 else f"{len(goals)} goals, first {first}"


def _mean_min_steps(runs: Sequence[RunRecord]) -> float:
    """Mean over trials of the oracle's minimum steps to the trial's own goal."""
    steps = [t["min_steps"] for r in runs for t in r.trials if t.get("min_steps") is not None]
    return float(np.mean(steps)) if steps else math.nan


def _different_tasks(main: Sequence[ConfigResult], goals: dict[str, list[dict]]) -> str:
    """The sentence under the probability of improvement where root goals differ (the arm: a
    hierarchy's target configuration, the flat learner's and the planners' target point)."""
    pairs = [f"{a.key} with {b.key}" for a, b in itertools.combinations(main, 2)
             if goals[a.key] != goals[b.key]]
    return (f"These agents do not all pursue one root goal (the final table names each, and "
            f"the mean of its oracle's minimum steps); each agent's {main[0].quality.noun} is "
            f"measured against its own goal. Pairs with different goals compare different tasks: "
            f"{'; '.join(pairs)}. For them P(A better than B) says which agent came closer to "
            f"the optimum of its own task, not which is better at one task.")


def _baselines_note(c: Comparison) -> list[Block]:
    """Which agents ran fewer trials (the baselines part) and which were left out."""
    notes = []
    if c.baselines is not None:
        ran = group_records(c.baselines)
        main_trials = max((len(r.trials) for runs in group_records(c.main).values()
                           for r in runs), default=0)
        ran_for = "; ".join(f"{label} ran {len(runs[0].trials)} trials x {len(runs)} seeds"
                            for label, runs in ran.items() if runs)
        if any(len(r.trials) < main_trials for runs in ran.values() for r in runs):
            notes.append(f"Fewer trials, same start states and seeds: {ran_for}, so their "
                         f"final {c.quality.noun} is an earlier point of learning than the "
                         "other agents'.")
        else:  # as many trials, fewer seeds: the same point of learning, a wider interval
            notes.append(f"Fewer seeds, the same start states: {ran_for}.")
    if c.left_out:
        notes.append("Left out (not installed here): " + "; ".join(
            f"{label} (`{hint}`)" for label, hint in c.left_out.items()) + ".")
    return [Text("p", " ".join(notes))] if notes else []


def _adaptation_section(c: Comparison, styles: dict[str, tuple[str, str]]) -> list[Block]:
    if not c.adaptations:
        return []
    w = max(1, c.block // 5)
    blocks: list[Block] = [Text("h2", "Adaptation: the goal or the world changes ("
                                + _budget(*(a.store for a in c.adaptations)) + " per case)",
                                anchor="adaptation"), Text(
        "p", f"Each agent was trained, then the change was made at the trial shown, and it went "
        f"on. Level before: mean efficiency of the last {c.block} trials before the change. "
        f"Steps lost: steps used after the change beyond the agent's own level before, summed "
        f"over every trial after it (Σ (efficiency − level before) × minimum steps). Trials to "
        f"recover: the first trial after the change from which a {w}-trial mean of efficiency "
        f"is within {_RECOVERED:.0%} of the level before (0 = never lost anything). "
        f"Per agent: means over seeds of level and loss, median of recovery. A negative loss "
        f"means the agent did better after the change than before it (it was still learning, "
        f"or the new task suits what it learned). Every figure of this section has the same "
        f"y axis, so that they read side by side.")]
    cases = []
    for a in c.adaptations:
        curves = [_around_change(key, runs, _change_at(runs, a), c.block, styles[key])
                  for key, runs in group_records(a.store).items()]
        cases.append((a, adaptation_table(c, a), curves))
    values = [v for *_, curves in cases for k in curves for v in (*k.low, *k.high) if v > 0]
    log = figures.needs_log(values + [1.0])
    pad = 1.08 if log else 0.03 * (max(values) - min(values))  # one y range for every case
    ylim = (min(values) / pad, max(values) * pad) if log else (min(values) - pad,
                                                                max(values) + pad)
    for a, table, curves in cases:
        tag = f"adapt-{a.store.directory.name}"
        blocks += [Text("h3", f"{a.name} (change at trial {a.at}; {_budget(a.store)})"), table,
                   Figure(tag, figures.efficiency_figure(
                       curves, tag, f"{a.name}: efficiency around the change ({w}-trial "
                       "trailing mean)", "trial", change_at=a.at,
                       band="95% bootstrap CI of the mean", log=log, ylim=ylim),
                       f"Mean over seeds of a {w}-trial trailing mean of efficiency (computed "
                       f"within each phase, so no window mixes trials before and after the "
                       f"change); black dash-dot line: the change.")]
    return blocks


def adaptation_table(c: Comparison, a: Adaptation) -> Table:
    """One adaptation case's table: per agent, the level before the change, the first block
    after it, the steps lost, the trials to recover and the failed runs."""
    w = max(1, c.block // 5)
    groups, failed = group_records(a.store), group_records(a.store, "failed")
    table = Table(f"{a.name}: {a.description}".rstrip(": "),
                  ["agent", "seeds", "level before", f"first {c.block} after (mean)",
                   "steps lost (mean [min, max] over seeds)", "trials to recover",
                   "failed runs (first error)"])
    for key in [k for k in failed if k not in groups]:  # every seed failed
        table.rows.append([key, "0", "—", "—", "—", "—", _failures(failed[key])])
    for key, metrics in adaptation_results(c, a).items():
        lost = [m.steps_lost for m in metrics]
        table.rows.append([
            key, str(len(metrics)), _f(float(np.mean([m.before for m in metrics]))),
            _f(float(np.mean([m.after_first for m in metrics]))),
            TableCell(f"{np.mean(lost):,.0f} [{min(lost):,.0f}, {max(lost):,.0f}]",
                      f"steps_lost:{a.name}:{key}"),
            median_text([m.recovery for m in metrics],
                        f"not within {metrics[0].after_trials - w + 1}"),
            _failures(failed.get(key, []))])
    return table


def _change_at(runs: Sequence[RunRecord], a: Adaptation) -> int:
    """The trial of the change as the runs recorded it (else as comparison.json says)."""
    return (runs[0].config.get("change") or {}).get("at", a.at)


def _budget(*stores: RunStore | None) -> str:
    """What the complete runs of `stores` ran, as a heading states it: "1,500 trials × 5
    seeds" (several counts joined by "/")."""
    groups = [g for s in stores if s is not None for g in group_records(s).values()]
    trials = sorted({len(r.trials) for runs in groups for r in runs})
    seeds = sorted({len(runs) for runs in groups})
    return (f"{'/'.join(f'{t:,}' for t in trials)} trials × {'/'.join(map(str, seeds))} "
            f"seed{'s' if seeds != [1] else ''}")


def _first_error(runs: Sequence[RunRecord]) -> str:
    """The first line of the first failed run's error, whole (a cell cut mid-word misleads)."""
    return (runs[0].problem or "").splitlines()[0] if runs else ""


def _failures(runs: Sequence[RunRecord]) -> str:
    """How many runs failed, and the first line of the first one's error (a diverged learner
    is a result: it must show, not vanish from the seed count)."""
    if not runs:
        return "0"
    return f"{len(runs)} ({_first_error(runs)}; after {len(runs[0].trials)} trials)"


def _around_change(label: str, runs: Sequence[RunRecord], at: int, block: int,
                   style: tuple[str, str]) -> figures.Curve:
    """The seeds' smoothed efficiency from 3 blocks before the change to the end."""
    w = max(1, block // 5)
    smoothed, xs = [], None
    for r in runs:
        before, after = _split(r.trials, at)
        before = before[-3 * block:]
        xs = np.array([t["trial"] for t in before + after])
        smoothed.append(np.concatenate([_trailing(before, w), _trailing(after, w)]))
    stats = block_statistics(np.array(smoothed), rng=_rng(), block=1)
    return figures.Curve(label, xs, np.array([s.mean for s in stats]),
                         np.array([s.mean_low for s in stats]),
                         np.array([s.mean_high for s in stats]), *style)


def _trailing(trials: Sequence[dict], w: int) -> np.ndarray:
    """Trailing mean of efficiency over up to `w` trials (fewer at the start)."""
    eff = np.cumsum([0.0] + [t["efficiency"] for t in trials])
    n = np.arange(1, len(trials) + 1)
    lo = np.maximum(n - w, 0)
    return (eff[n] - eff[lo]) / (n - lo)


def _sensitivity_section(c: Comparison) -> list[Block]:
    if c.sensitivity is None:
        return []
    q, rows = c.quality, sensitivity_rows(c)
    table = Table(f"Specification sensitivity: final {q.noun} per sweep point",
                  ["configuration", "complete seeds", "final IQM [95% CI]", "failed runs",
                   "diverged (DivergenceError)", "first error"])
    for row in rows:
        table.rows.append([row.name, str(row.complete),
                           TableCell(_ci(row.final), f"sensitivity:{row.key}"),
                           str(len(row.failed)),
                           TableCell(str(row.diverged), f"diverged:{row.key}"),
                           _first_error(row.failed)])
    return [Text("h2", f"Specification sensitivity (tinkering): {_budget(c.sensitivity)} per "
                       "variant", anchor="sensitivity"), Text(
        "p", "Every sweep point of the sensitivity store: which specification choices "
        "(α, γ, ε, patience, approximator) learn well, and which diverge — a run that fails "
        "with DivergenceError stopped because a Q value left QSpec.q_limit or stayed past "
        "QSpec.q_bound."), table,
        Figure("sensitivity-finals", figures.interval_figure(
            [r.name for r in rows], [r.final for r in rows],
            [f"{r.diverged} of {r.total} runs diverged" if r.diverged else "" for r in rows],
            "sensitivity-finals", f"final {q.noun} per sweep point (no point: every run failed)",
            xlabel="final " + q.axis, reference=q.reference),
            f"IQM of final {q.noun} over the complete seeds with its 95 % bootstrap CI; "
            "a red label names the points where runs diverged.")]


def _short(label: str, point: dict) -> str:
    """A configuration as a reader names it: `q: alpha=0.1, gamma=0.9`, each sweep field by
    its last dotted part (the whole field where two parts would read alike)."""
    last = [k.rsplit(".", 1)[-1] for k in point]
    names = last if len(set(last)) == len(last) else list(point)
    values = [f"{v:g}" if isinstance(v, float) else json.dumps(v) for v in point.values()]
    return label + (": " + ", ".join(f"{n}={v}" for n, v in zip(names, values)) if point else "")


def _policy_section(c: Comparison) -> list[Block]:
    """Each trained policy (a hierarchy's, a flat tabular learner's, a plan-learned agent's)
    with an explained plan; a plan already printed for a policy above is pointed to, not
    printed again."""
    from hierarl.planner.plan_learned import PlanLearnedAgent

    if c.quality is not EFFICIENCY:  # no step oracle: no difference table to explain a plan
        return []
    blocks: list[Block] = []
    plans: dict[str, tuple[str, str]] = {}  # plan text: (label, anchor) of where it is shown
    for label, path in c.policies.items():
        run = TrialRun.load(path)
        hierarchy = getattr(run.agent, "hierarchy", None)
        if isinstance(run.agent, PlanLearnedAgent):
            blocks += _plan_learned_policy(c, label, run, plans)
        elif hierarchy is not None or isinstance(getattr(run.agent, "spec", None), FlatQ):
            blocks += _policy(c, label, run, hierarchy, plans)
    return blocks


def _plan_start(c: Comparison, run: TrialRun) -> tuple[dict[str, float], tuple]:
    """The start state of a policy's maps and explained plan: the comparison's `plan_start`,
    or where it gives none the policy run's first start state (the rod's one start pose)."""
    space = run.world.space
    given = c.plan_start or {n: float(v) for n, v in run.records[0]["start"].items()}
    lacking = [n for n in space.names if n not in given]
    if lacking:
        raise SpecError(f"comparison.json: plan_start lacks state variable(s) {lacking} of "
                        f"{run.world.name}; it needs every one of {space.names}")
    return given, tuple(float(given[n]) for n in space.names)


def _slug_of(label: str) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in label)


def _policy(c: Comparison, label: str, run: TrialRun, hierarchy: Any,
            plans: dict[str, tuple[str, str]]) -> list[Block]:
    """A hierarchy's tree and each activity's greedy map, or a flat learner's greedy effector
    map, the first map beside the explained plan. A map of one colour says nothing a sentence
    cannot: it is one line ("the same operator everywhere: arm+1"), not a figure."""
    executor, slug = run.agent, _slug_of(label)
    plan_start, start = _plan_start(c, run)
    heading = Text("h2", f"The policy of {label}: " + (
        "its activity tree and what it learned" if hierarchy else "its greedy effector")
        + f" (its seed-0 run of the main part, {len(run.records):,} trials)", f"policy-{slug}")
    blocks: list[Block] = [heading]
    fixed = (f"the others fixed at the start state {figures.assignments(plan_start)} (★)")
    if hierarchy is not None:
        blocks += [Figure(f"tree-{slug}", figures.tree_figure(
            hierarchy, f"tree-{slug}", f"activity tree of {label}"),
            "Each arrow is an operator of the activity above it; an activity "
            "persists until its goal holds or it stops making progress."),
            Text("h3", "ϕ-machine view beside an explained plan"), Text(
            "p", f"Left: for each activity, the operator its learned Q function chooses "
            f"greedily (no exploration) over two state variables, {fixed}; one colour per "
            f"operator in every map; white: the activity's goal already holds there."
            + (f" A plan-learned activity's map is of its induced policy instead: the "
               f"operator it decides where it is confident; {_PLANS_COLOUR}: not confident, "
               f"there it plans." if any(_planned(n) for n in executor.nodes.values()) else ""))]
        colors = figures.agent_colors([op.name for node in executor.nodes.values()
                                       for op in node.ops], palette="tab20")
        learned = [(n, b) for n, b in _invocations(hierarchy)
                   if executor.nodes[n].learner is not None or _planned(executor.nodes[n])]
        maps = [figures.greedy_map(executor, name, start, binding) for name, binding in learned]
        blocks += _induced_policies(executor)
        what = "operator"
    else:
        maps = [figures.flat_greedy_map(executor, label, start)]
        blocks.append(Text(
            "p", f"Left: the effector its Q table chooses greedily (no exploration) over "
            f"{maps[0].x_var} × {maps[0].y_var}, {fixed}; white: its goal already holds there; "
            f"beige: no step was ever taken from that state, so its Q row is still the initial "
            f"value and shows nothing learned; grey: several effectors share the highest Q "
            f"(untried ones at their optimistic initial value, or equally short ways on; the "
            f"learner breaks the tie at random)."))
        colors = _map_colors(maps[0])
        what = "effector"
    panels, same = [], []
    for k, m in enumerate(maps):
        name = m.activity + (f" ({figures.assignments(m.binding)})" if m.binding else "")
        if m.uniform is not None:
            holds = (" (elsewhere its goal already holds)"
                     if np.any(m.ops == figures.GOAL_HOLDS) else "")
            same.append(f"{name}: the same {what} everywhere over {m.x_var} × {m.y_var}: "
                        f"{m.uniform}{holds}")
            continue
        tag = f"phi-{slug}-{k}" if hierarchy is not None else f"greedy-{slug}"
        chose = f"greedy {what}" if m.chooser == "greedy" else f"induced policy's {what}"
        panels.append(Figure(tag, figures.greedy_figure(m, plan_start, tag, colors),
                             f"{name}: {chose} over {m.x_var} × {m.y_var}"))
    beside = _beside(_explained_plan(executor, run.world, start), plans, label, heading)
    blocks.append(Text("p", "Beside the first map: the means-ends plan from the same start "
                            "state to the same goal, with the difference each step reduces."
                       + (" Maps of a single colour are said in one line each." if same else "")))
    return blocks + [Row(panels[:1] + [beside]), *panels[1:],
                     *([Bullets(same)] if same else [])]


_PLANS_COLOUR = "dark grey"  # how the page names figures.PLANS's colour


def _planned(node: Any) -> bool:
    """Whether an executor's compiled activity is plan-learned (`Plans`): its control is a
    `PlannedActivity`, whose induced policy is mapped in place of a Q function."""
    from hierarl.planner.planned_activity import PlannedActivity

    return isinstance(node.control, PlannedActivity)


def _map_colors(m: figures.GreedyMap) -> dict[str, str]:
    """One colour per effector of a map of a world's effectors, those the map shows first, so
    that they get the palette's most distinct colours."""
    return figures.agent_colors([m.operators[k] for k in sorted(set(
        m.ops[m.ops >= 0].tolist()))] + m.operators, palette="tab20")


def _beside(plan: str, plans: dict[str, tuple[str, str]], label: str, heading: Text) -> Block:
    """An explained plan as the block beside a policy's first map, or, where the same plan
    (the same start, goal and table) is shown with a policy above, a link to it; a plan shown
    here is entered in `plans` under `label` and its section's `heading`."""
    if plan in plans:
        return Bullets([(f"The explained plan from this start state to this goal is the one "
                         f"shown with the policy of {plans[plan][0]}.", plans[plan][1])])
    if not plan.startswith("no explained plan"):
        plans[plan] = (label, anchor_of(heading))
    return Text("pre", plan)


def _plan_learned_policy(c: Comparison, label: str, run: TrialRun,
                         plans: dict[str, tuple[str, str]]) -> list[Block]:
    """A plan-learned agent's induced policy beside the plans it came from: the map of what
    it decides where it is confident (where not, it plans), next to the plan its own table
    makes from the same start state; then the policy as rules, and how many of its trials'
    plans, and steps of them, it was induced from. Its trials' plans themselves are not kept
    (their steps are the examples, counted per mapped state), so the plan shown is the one its
    table makes now."""
    agent, slug = run.agent, _slug_of(label)
    plan_start, start = _plan_start(c, run)
    heading = Text("h2", f"The policy of {label}: what it induced from its plans, beside them "
                         f"(its seed-0 run of the main part, {len(run.records):,} trials)",
                   f"policy-{slug}")
    mapped, policy = agent.policy(agent.goal)
    beside = _beside(_explained(agent.planner, run.world, start, dict(agent.goal),
                                f"its {agent.mode} table"), plans, label, heading)
    if not policy.fitted:
        return [heading, Text("p", f"Its policy for the goal "
                                   f"{figures.assignments(agent.goal)} was never fitted: no "
                                   f"plan of its {len(run.records):,} trials reached the goal, "
                                   f"so it planned or explored at every step. The plan its own "
                                   f"table makes from {figures.assignments(plan_start)}:"),
                beside]
    m = figures.induced_map(agent, label, start)
    over = ("a decision tree over the goal-relative mapped state" if mapped.goal_index else
            "a decision tree over the state variables as they are: its goal is on a derived "
            "quantity, so it keeps one policy per target, this one for the run's")
    fixed = f"the others fixed at the start state {figures.assignments(plan_start)} (★)"
    blocks: list[Block] = [heading, Text(
        "p", f"Left: over {m.x_var} × {m.y_var}, {fixed}, the effector its induced policy "
        f"({over}) decides where it is confident "
        f"(a leaf of examples of weight ≥ {agent.support:g}, a fraction ≥ {agent.purity:g} of "
        f"them naming its effector); {_PLANS_COLOUR}: not confident, there it plans; white: "
        f"its goal already holds. Even a confident step is taken only where its table predicts "
        f"it brings the goal closer, else it plans (the map shows the policy alone). Beside "
        f"it: the means-ends plan its own {agent.mode} table makes from the same start state, "
        f"with the difference each step reduces."),
        Text("p", _induced_from(run.records, policy))]
    if m.uniform is not None:
        figure: Block = Bullets([f"The same everywhere over {m.x_var} × {m.y_var}: "
                                 f"{m.uniform}."])
    else:
        tag = f"induced-{slug}"
        figure = Figure(tag, figures.greedy_figure(m, plan_start, tag, _map_colors(m)),
                        f"{label}: induced policy's effector over {m.x_var} × {m.y_var}")
    return blocks + [Row([figure, beside]),
                     Text("p", "Its induced policy, as rules: each leaf with its examples' "
                               "weight per effector (the effectors its plans used, in name "
                               "order) and the effector it names:"),
                     *_rules(agent.policies)]


def _induced_from(records: Sequence[dict], policy: Any) -> str:
    """How many plans, and steps of them, a plan-learned agent's policy was induced from, and
    how its run's steps were chosen: read off its trials (a trial whose plan reached the goal
    added that plan's steps as examples; at most one per trial, the plan that ended it)."""
    induced = [r["trial"] for r in records if r.get("info", {}).get("examples_added")]
    steps = {k: sum(r.get("info", {}).get(k, 0) for r in records)
             for k in ("policy_steps", "planned_steps", "exploration_steps")}
    total = sum(steps.values()) or 1
    shown = ", ".join(map(str, induced[:8])) + (", …" if len(induced) > 8 else "")
    states = len({x for x, _ in policy.examples})
    return (f"Induced from the plans that reached the goal in {len(induced):,} of its "
            f"{len(records):,} trials" + (f" (trials {shown})" if induced else "")
            + f": {sum(policy.examples.values()):,} plan steps as examples, in {states:,} "
            f"distinct mapped states. Of all its steps, {steps['policy_steps'] / total:.0%} "
            f"came from the policy, {steps['planned_steps'] / total:.0%} from plans and "
            f"{steps['exploration_steps'] / total:.0%} from exploring.")


def _induced_policies(executor: Any) -> list[Block]:
    """Each plan-learned activity's induced policy as readable rules (it has no Q function to
    map): the decision tree over its mapped state, per goal variables it was asked for."""
    from hierarl.planner.planned_activity import PlannedActivity

    blocks: list[Block] = []
    for name, node in executor.nodes.items():
        if not isinstance(node.control, PlannedActivity):
            continue
        fitted = [policy for _, policy in node.control.agent.policies.values() if policy.fitted]
        blocks.append(Text("p", f"{name} is plan-learned: it plans over its operators with the "
                                f"table it learns, and acts from the policy induced from its "
                                f"plans' steps where that is confident. "
                           + ("Its induced policy, as rules:" if fitted
                              else "No policy was induced yet.")))
        blocks += _rules(node.control.agent.policies)
    return blocks


_RULE_LINES = 80
"""The most lines of an induced policy's rules a page prints: a tree grown fully over the
arm's 27 effectors and thousands of plan steps prints ~1,800 lines of 27 weights each, which
no reader reads; the first lines and the count of rules say what it is."""


def _rules(policies: dict) -> list[Block]:
    """Each fitted policy of a plan-learned agent (`PlanLearnedAgent.policies`) as readable
    rules, headed by its goal (the goal's variables, or for a goal on a derived quantity, one
    policy per target, its values) and how many rules it has, of which how many confident;
    cut after `_RULE_LINES` lines."""
    blocks: list[Block] = []
    for goal, (_, policy) in policies.items():
        if not policy.fitted:
            continue
        rules = policy.rules()
        lines = policy.text().splitlines()
        more = len(lines) - _RULE_LINES
        blocks.append(Text("pre", "\n".join([
            (f"goal on {', '.join(goal)}" if all(isinstance(g, str) for g in goal) else
             f"goal {figures.assignments(dict(goal))}")
            + f": {len(rules):,} rules, {sum(r.confident for r in rules):,} of them confident",
            *lines[:_RULE_LINES],
            *([f"… {more:,} more lines (InducedPolicy.text() of the pickled run has them all)"]
              if more > 0 else [])])))
    return blocks


def _invocations(hierarchy: Any) -> list[tuple[str, dict]]:
    """Every activity with each binding its parents invoke it with (the root with none);
    a binding to a parent's own parameter is left out, as it has no value on its own."""
    from hierarl.activities.activity import Param

    seen: list[tuple[str, dict]] = []
    for name in hierarchy.activities:
        bindings = [dict(d["binding"]) for _, _, d in hierarchy.graph.in_edges(
            ("activity", name), data=True) if d.get("binding") is not None]
        for b in [b for b in bindings if not any(isinstance(v, Param) for v in b.values())] or [{}]:
            if (name, b) not in seen:
                seen.append((name, b))
    return seen


def _explained_plan(executor: Any, world: Any, start: tuple) -> str:
    """The declared-table plan from `start` to the policy's root goal there (a hierarchy's or
    a flat learner's), explained (a sentence saying why not, where the world declares no
    table)."""
    from hierarl.domains import declared_table, declared_tables
    from hierarl.planner import MeansEnds

    if world.name not in declared_tables():
        return (f"no explained plan: the {world.name} world declares no difference table to "
                f"explain one with (its planners search the world's model or learn a table)")
    try:
        planner = MeansEnds(declared_table(world))
    except HierarlError as e:
        return f"no explained plan: {e}"
    return _explained(planner, world, start, executor.root_goal(start), "the declared table")


def _explained(planner: Any, world: Any, start: tuple, goal: dict, table: str) -> str:
    """The plan `planner` (a `MeansEnds` over some table, named `table` in a sentence saying
    why not, where it finds none) makes from `start` to `goal`, explained after the oracle's
    minimum steps. A goal on a derived quantity (the arm's target point) is planned to the
    states where it holds (`World.goal_states`, a `GoalRegion`), as the planner agent does."""
    from hierarl.planner import GoalRegion

    try:
        space = planner.table.space
        states = None if all(n in space for n in goal) else world.goal_states(goal)
        region = None if states is None else GoalRegion(space, goal, states)
        plan = planner.plan(start, goal, region=region)
    except HierarlError as e:
        return f"no explained plan with {table}: {e}"
    return (f"minimum steps {world.min_steps(start, goal)}; the plan takes {len(plan)}\n\n"
            + plan.explain())


def comparison_problems(c: "Comparison | str | Path") -> list[str]:
    """`store_problems` of every store of the comparison `c` (or of the comparison in that
    directory): what `hierarl report` prints and the page says at its top."""
    c = c if isinstance(c, Comparison) else read_comparison(c)
    stores = [c.main, c.sensitivity, c.baselines, *(a.store for a in c.adaptations)]
    return [line for store in stores if store is not None for line in store_problems(store)]


def _store_warnings(c: Comparison) -> list[Block]:
    """What the report's stores lack or hold that is not theirs, first thing on the page: a
    page built from missing, partial, foreign or damaged runs must not read as the whole
    comparison."""
    lines = comparison_problems(c)
    if not lines:
        return []
    return [Text("p", "Warning: this report is built from stores that are incomplete or hold "
                       "files that are not their runs; the numbers below count only the "
                       "complete runs of each store's manifest."),
            *(Text("p", line) for line in lines)]


def _runs_from(directory: Path, page: Path) -> str:
    """Where the runs are, said from the page: relative (the page moves with its directory;
    a machine's absolute path means nothing to whoever the page is sent to)."""
    where = os.path.relpath(directory.resolve(), page.parent.resolve())
    return "this directory" if where == "." else where


def write_report(directory: "Comparison | str | Path",
                 out_html: "str | Path | None" = None) -> tuple[Path, Path]:
    """Write the comparison report of `directory` (or of the comparison read from it, whose
    stores then read each run once for this and whatever else asks them) as `out_html`
    (default `directory/report.html`; its suffix is .html) and its Markdown summary beside it
    (same name, `.md`, with the figures as SVG files in `<name>_figures/`); returns (HTML
    path, Markdown path)."""
    c = directory if isinstance(directory, Comparison) else read_comparison(directory)
    main = main_results(c)
    if not main:
        raise SpecError(f"{c.main.directory} holds no complete run; {_WRITER}")
    styles = figures.agent_styles([r.key for r in main] + [
        k for a in c.adaptations for k in group_records(a.store)])
    html_path = Path(out_html) if out_html is not None else c.directory / "report.html"
    timing = f"; computing it took {c.wall_seconds:,.0f} s" if c.wall_seconds else ""
    blocks: list[Block] = [
        Text("h1", f"Planning versus policy learning: {c.name}"), *_store_warnings(c),
        Text("p", f"World: {c.world}. Blocks of {c.block} trials{timing}. Built from the runs "
                   f"in {_runs_from(c.directory, html_path)}."),
        *([Text("p", c.description)] if c.description else []),
        Text("h2", "Findings", anchor="findings"),
        Bullets([(f.text, f.section) for f in findings(c)]), Contents(),
        Text("h2", "How to read this report"), Text("p", _how_to_read(c.quality)),
        *_main_section(c, main, styles), *_adaptation_section(c, styles),
        *_sensitivity_section(c),
        *_policy_section(c)]
    md, page = Document(f"hierarl report: {c.name}", blocks).write(html_path.with_suffix(""))
    return page, md
