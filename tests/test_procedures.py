"""Every procedure on the one engine, by the same tests: each published spec runs reduced, a
SIGKILL part-way then `--resume` gives the uninterrupted run's records, every backend gives the
same store, and adding or reordering an entry leaves the other entries' records unchanged.

A procedure joins these tests with one `Case`: its published spec, the `--set` overrides that
make it take seconds, and the dotted field of its entries (agents, curricula, methods, ...);
when the entries are a list, not a table, the entry to add as well.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner

from hierarl.cli import app
from hierarl.extras import missing
from hierarl.experiments.procedures import (PROCEDURES, load_experiment, procedure_of,
                                            run_experiment, write_summary)
from hierarl.experiments.store import RunStore

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


@dataclass(frozen=True)
class Case:
    spec: str  # a file in experiments/
    small: tuple[str, ...]  # --set overrides that make it take seconds
    entries: str  # the dotted field whose keys (or, a list, whose items) are the spec's entries
    added: object = None  # a list's entry to add (a table's is a renamed copy of its first)
    extra: str | None = None  # the extra its agents need (the case is skipped without it)


CASES = [
    Case("utgoff_cohen_1998.toml", ("trials=40", "seeds=2", "block=20", "max_steps=100",
                                     "milestone=20"), "agents"),
    # max_steps: the stepwise agent fails its trials, each costs the cap
    Case("utgoff_cohen_1998_stepwise.toml", ("trials=20", "seeds=2", "block=10",
                                              "max_steps=100"), "agents"),
    Case("goal_change.toml", ("trials=60", "change.at=40", "seeds=1", "block=10"), "agents"),
    Case("goal_change_fetch.toml", ("trials=60", "change.at=40", "seeds=1", "block=10"),
         "agents"),
    Case("learned_table.toml", ("trials=6", "seeds=2", "block=3", "evaluate.episodes=5"),
         "agents"),
    Case("plan_learned_gripper.toml", ("trials=20", "seeds=1", "block=10"), "agents"),
    Case("plan_learned_hierarchy.toml", ("trials=10", "seeds=1", "block=5", "max_steps=300",
                                          "milestone=5"),
         "agents"),
    Case("curriculum_arm.toml", ("budget=1500", "test_every=500", "test_episodes=3",
                                 "seeds=2", "max_steps=60"), "curricula"),
    Case("curriculum_push.toml", ("budget=600", "test_every=300", "test_episodes=2",
                                  "seeds=1", "max_steps=30"), "curricula"),
    Case("curriculum_reach_thesis.toml", ("budget=300", "test_every_episodes=3",
                                          "test_episodes=2", "seeds=1", "max_steps=20",
                                          "dqn.learning_starts=50", "dqn.buffer_size=200"),
         "curricula"),
    # its 17.9 M-configuration lattice kept: ~5 CPU s and ~1 GB per process that builds it
    Case("curriculum_reach_thesis_hard.toml", ("budget=300", "test_every_episodes=3",
                                               "test_episodes=2", "seeds=1", "max_steps=20",
                                               "dqn.learning_starts=50",
                                               "dqn.buffer_size=200"), "curricula"),
    Case("konidaris_barto_2006.toml", ("seeds=1", "evaluate_after=[1]", "test_episodes=2",
                                       "test_size=8", "train_size=5", "train_episodes=10",
                                       "test_max_steps=20000"), "uniform_values", added=250.0),
    Case("konidaris_barto_2006_regime.toml", ("seeds=1", "evaluate_after=[1]",
                                              "test_episodes=2", "test_size=8", "train_size=5",
                                              "train_episodes=10", "test_max_steps=20000",
                                              'forms=["quadratic"]', 'layouts=["triangle"]'),
         "uniform_values", added=250.0),
    Case("flow_control.toml", ("trials=2", "seeds=2", "block=1", "budgets=[1, 2]"),
         "learners"),
    Case("flow_control_ppo.toml", ("trials=2", "seeds=1", "block=1", "budgets=[1, 2]",
                                   "ppo.n_steps=64"), "learners", extra="baselines"),
    Case("flow_control_ppo_1m.toml", ("trials=2", "seeds=1", "block=1", "budgets=[1, 2]",
                                      "ppo.n_steps=32", "ppo.n_envs=2", "evaluation.every=1",
                                      "evaluation.episodes=1", "evaluation.test_episodes=2"),
         "learners", extra="baselines"),
    Case("flow_control_ppo_shaping.toml", ("trials=2", "seeds=1", "block=1", "budgets=[1, 2]",
                                           "ppo.n_steps=32", "ppo.n_envs=2",
                                           "evaluation.every=1", "evaluation.episodes=1",
                                           "evaluation.test_episodes=2"),
         "learners", extra="baselines"),
    *(Case(f"peterson_2001{variant}.toml", ("avoidance_steps=1000", "following_steps=1500",
                                            "block=500", "window=1", f"seeds={n}"), "methods")
      for variant, n in (("", 2), ("_sparse_walls", 1), ("_obstacle_field", 1),
                         ("_regime", 1))),
]
IDS = [c.spec.removesuffix(".toml") for c in CASES]
RUNNABLE = [pytest.param(c, id=i, marks=pytest.mark.skipif(
    c.extra is not None and missing(c.extra) is not None,
    reason=f"needs the {c.extra} extra")) for c, i in zip(CASES, IDS)]


def _load(case: Case, *more: str):
    return load_experiment(EXPERIMENTS / case.spec, [*case.small, *more])


def _records(out: Path) -> dict[str, list[dict]]:
    """Each complete run's records, wall-clock fields aside (`wall_seconds`, and timings
    such as a planner's `info.planning_seconds`)."""
    def plain(record: dict) -> dict:
        return {k: plain(v) if isinstance(v, dict) else v for k, v in record.items()
                if "wall" not in k and not k.endswith("_seconds")}

    return {r.run_id: [plain(t) for t in r.trials] for r in RunStore(out).results()}


def test_every_published_spec_has_a_case_and_names_a_registered_procedure():
    published = {p.name for p in EXPERIMENTS.glob("*.toml") if not p.name.startswith("compare_")}
    assert {c.spec for c in CASES} == published
    assert {_load(c).procedure for c in CASES} == set(PROCEDURES)


@pytest.mark.parametrize("case", RUNNABLE)
def test_a_reduced_published_spec_runs_and_summarises(case, tmp_path):
    spec = _load(case)
    result = run_experiment(spec, tmp_path, backend="sequential")
    assert result.ok and len(result.computed) == len(procedure_of(spec).cells(spec))
    summary = write_summary(spec, tmp_path)
    assert summary.data and (tmp_path / "summary.md").read_text().strip()
    assert "<table>" in (tmp_path / "summary.html").read_text()
    stored = json.loads((tmp_path / "summary.json").read_text())  # renders as it printed
    assert procedure_of(spec).document(spec, stored).markdown() == summary.document.markdown()
    assert not RunStore(tmp_path).audit().incomplete
    (tmp_path / "summary.md").unlink()
    cli = CliRunner()
    rebuilt = cli.invoke(app, ["report", str(tmp_path)])
    assert rebuilt.exit_code == 0, rebuilt.output
    assert (tmp_path / "summary.md").read_text().strip()
    status = cli.invoke(app, ["status", str(tmp_path), "--json"])
    assert status.exit_code == 0, status.output
    rows = json.loads(status.stdout)
    assert sum(r["complete"] for r in rows) == len(result.computed)
    assert not any(r["pending"] or r["failed"] for r in rows)


@pytest.mark.parametrize("case", RUNNABLE)
def test_backends_give_identical_records(case, tmp_path):
    spec = _load(case)
    run_experiment(spec, tmp_path / "seq", backend="sequential")
    run_experiment(spec, tmp_path / "loky", backend="loky", n_jobs=2)
    assert _records(tmp_path / "seq") == _records(tmp_path / "loky")


@pytest.mark.parametrize("case", RUNNABLE)
def test_adding_or_reordering_an_entry_leaves_the_others_unchanged(case, tmp_path):
    spec = _load(case)
    entries = getattr(spec, case.entries)
    if isinstance(entries, dict):
        grown = {"zz_added": entries[next(iter(entries))], **dict(reversed(entries.items()))}
    else:
        grown = [case.added, *reversed(entries)]
    other = spec.model_copy(update={case.entries: grown})
    run_experiment(spec, tmp_path / "a", backend="sequential")
    run_experiment(other, tmp_path / "b", backend="sequential")
    a, b = _records(tmp_path / "a"), _records(tmp_path / "b")
    assert a and all(b[rid] == records for rid, records in a.items())


@pytest.mark.parametrize("case", RUNNABLE)
def test_a_killed_run_resumes_to_the_uninterrupted_records(case, tmp_path):
    """SIGKILL once the first cell is committed, then `--resume`: the same records as a run
    never interrupted, and no committed cell recomputed."""
    command = [sys.executable, "-m", "hierarl.cli", "run", str(EXPERIMENTS / case.spec),
               "--backend", "sequential", "--quiet", "--out", str(tmp_path / "killed"),
               *(f"--set={s}" for s in case.small)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               start_new_session=True)
    deadline = time.monotonic() + 120
    while not list((tmp_path / "killed").glob("*[0-9a-f].jsonl")):
        assert process.poll() is None, process.stderr.read().decode()
        assert time.monotonic() < deadline, "no cell was committed within 120 s"
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    committed = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "killed").glob("*.jsonl")
                 if not p.name.endswith(".failed.jsonl")}
    resumed = subprocess.run([*command, "--resume"], capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    run_experiment(_load(case), tmp_path / "whole", backend="sequential")
    assert _records(tmp_path / "killed") == _records(tmp_path / "whole")
    assert all((tmp_path / "killed" / name).stat().st_mtime_ns == mtime
               for name, mtime in committed.items())


def test_a_trials_summary_renders_from_its_data_alone_and_its_milestone_counts_the_runs(tmp_path):
    """`summary.json` is enough to print the summary again (what a documented table is stored
    as), and the milestone table's numbers are the runs' own: the failures after the
    milestone, each seed's learning cost, the IQM of the block ending there."""
    from hierarl.experiments.procedures.trials import summary_document
    from hierarl.experiments.results import group_records, learning_cost
    from hierarl.experiments.stats import iqm
    from hierarl.experiments.trials import block_means

    spec = load_experiment(EXPERIMENTS / "utgoff_cohen_1998.toml",
                           ["trials=60", "seeds=3", "block=10", "max_steps=200", "milestone=30",
                            'agents={a={kind="hierarchy", name="obtain", preset="fast"}, '
                            'b={kind="flat"}}'])
    run_experiment(spec, tmp_path, backend="sequential")
    data = write_summary(spec, tmp_path).data
    stored = json.loads((tmp_path / "summary.json").read_text())
    assert summary_document(stored).markdown() == (tmp_path / "summary.md").read_text()
    records = group_records(RunStore(tmp_path))
    rows = {r["configuration"]: r for r in data["milestone"]["results"]}
    assert set(rows) == {"a", "b"} and data["milestone"]["trial"] == 30
    for key, runs in records.items():
        row = rows[key]
        assert row["failures_after"] == sum(not t["success"] for r in runs for t in r.trials[30:])
        assert row["trials_after"] == 3 * 30
        assert row["learning_costs"] == [learning_cost(r.trials, 10) for r in runs]
        column = [block_means([t["efficiency"] for t in r.trials], 10)[2] for r in runs]
        assert row["block_iqm"] == pytest.approx(iqm(column))
        assert row["block_low"] <= row["block_iqm"] <= row["block_high"]
    assert "block ending at trial 30" in (tmp_path / "summary.md").read_text()


def test_a_milestone_must_end_a_block_before_the_last_trial():
    from hierarl.errors import SpecError

    for bad in ("milestone=25", "milestone=60"):
        with pytest.raises(SpecError, match="milestone"):
            load_experiment(EXPERIMENTS / "utgoff_cohen_1998.toml",
                            ["trials=60", "block=10", bad])
