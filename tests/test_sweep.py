"""Sweeps: identical results on every backend, failures recorded without stopping the sweep,
resuming after SIGKILL without recomputing finished runs, and `hierarl run` / `hierarl status`."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hierarl.cli import app
from hierarl.errors import SpecError
from hierarl.experiments.results import group_results, results_table, store_status
from hierarl.experiments.spec import ExperimentSpec, expand, load_spec
from hierarl.experiments.store import RunStore, read_run
from hierarl.experiments.procedures import run_experiment

runner = CliRunner()

SMALL = """
name = "small"
trials = 30
block = 10
seeds = 2

[world]
kind = "gripper"
start_distance = [1, 6]
start_arm = [0, 4]

[agents.q]
kind = "hierarchy"
spec = { approximator = "LinearLMS" }

[agents.plan]
kind = "planner"
mode = "declared"

[sweep]
"agents.q.spec.alpha" = [0.1, 0.3]
"""


# A Q function that diverges by construction, whatever the seed or the floating-point path: the
# hierarchy's only activity must lift the block but can only lower the arm, so its goal never
# holds and its distance stays 20, so the positive linear cost reward is the constant
# r = 4116 - 20 = 4096. Every trial starts at distance 3 and aperture 6 (only the arm's height
# varies, 0 to 4), so every trial ends in the same state x0, arm down, where it spends the
# (at least 96, at most 100) steps left of its 100. With gamma 1 and alpha 1 the table's value
# at x0 grows by exactly r at each of them, and persists from trial to trial: after trial 1 it
# is at most 200 r, within q_limit = 250 r; trial 2 brings it past 288 r. So the run fails in
# trial 2, with 2 trials kept, on any seed. At gamma 0 every target is r, far inside the limit.
NEVER_LIFTS = """
from hierarl import Activity, Maximize


def never_lifts(world):
    return Activity("Lift", goal={"block_elevation": Maximize},
                    operators=[world.effector("arm-1")])
"""

DIVERGING = """
name = "diverging"
trials = 30
block = 10
seeds = 1
max_steps = 100

[world]
kind = "gripper"
start_distance = [3, 3]
start_aperture = [6, 6]
start_arm = [0, 4]

[agents.q]
kind = "hierarchy"
name = "BUILDER:never_lifts"
spec = { approximator = "Table", alpha = 1.0, q_limit = 1024000.0, reward = { kind = "cost", shape = "linear", sign = "positive", scale = 1.0, offset = 4116.0 } }

[agents.plan]
kind = "planner"
mode = "declared"

[sweep]
"agents.q.spec.gamma" = [0.0, 1.0]
"""


def _diverging_spec(tmp_path: Path) -> Path:
    """A sweep whose gamma-1 point diverges by construction in trial 2 (see DIVERGING)."""
    builder = tmp_path / "never_lifts.py"
    builder.write_text(NEVER_LIFTS)
    return _spec(tmp_path, DIVERGING.replace("BUILDER", str(builder)), name="diverging.toml")


def _spec(tmp_path: Path, text: str = SMALL, name: str = "spec.toml", **overrides) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _timeless(obj):
    """`obj` without wall-clock fields (`*_seconds`, at any depth): they differ between runs."""
    if isinstance(obj, dict):
        return {k: _timeless(v) for k, v in obj.items() if not k.endswith("_seconds")}
    if isinstance(obj, list):
        return [_timeless(v) for v in obj]
    return obj


def _trials_without_wall(store: Path) -> dict[str, list[dict]]:
    return {r.run_id: _timeless(r.trials) for r in RunStore(store).results()}


def test_sequential_and_loky_give_identical_stores(tmp_path):
    spec = load_spec(_spec(tmp_path))
    seq = run_experiment(spec, tmp_path / "seq", backend="sequential")
    par = run_experiment(spec, tmp_path / "loky", backend="loky", n_jobs=2)
    assert len(seq.computed) == len(par.computed) == 8 and seq.ok and par.ok
    assert RunStore(tmp_path / "seq").digest() == RunStore(tmp_path / "loky").digest()
    assert _trials_without_wall(tmp_path / "seq") == _trials_without_wall(tmp_path / "loky")


def test_a_dask_local_cluster_gives_the_same_store_as_sequential(tmp_path):
    pytest.importorskip("distributed", reason="the dask extra is not installed")
    spec = load_spec(_spec(tmp_path), ["sweep={}"])
    run_experiment(spec, tmp_path / "seq", backend="sequential")
    dask = run_experiment(spec, tmp_path / "dask", backend="dask", n_jobs=2)
    assert dask.ok and len(dask.computed) == 4
    assert RunStore(tmp_path / "dask").digest() == RunStore(tmp_path / "seq").digest()


@pytest.mark.ray
def test_ray_gives_the_same_store_as_sequential(tmp_path):
    pytest.importorskip("ray", reason="the ray extra is not installed")
    spec = load_spec(_spec(tmp_path), ["sweep={}", "seeds=1"])
    run_experiment(spec, tmp_path / "seq", backend="sequential")
    ray = run_experiment(spec, tmp_path / "ray", backend="ray", n_jobs=2)
    assert ray.ok and RunStore(tmp_path / "ray").digest() == RunStore(tmp_path / "seq").digest()


def test_a_runs_numbers_depend_on_its_config_not_its_place_in_the_sweep(tmp_path):
    alone = load_spec(_spec(tmp_path), ["sweep={}",
                                           'agents={q={kind="hierarchy", spec={approximator="LinearLMS"}}}'])
    beside = load_spec(_spec(tmp_path), ["sweep={}"])
    run_experiment(alone, tmp_path / "alone", backend="sequential")
    run_experiment(beside, tmp_path / "beside", backend="sequential")
    a, b = _trials_without_wall(tmp_path / "alone"), _trials_without_wall(tmp_path / "beside")
    # the q runs (same config, same seeds) sit at other indices in the two sweeps
    q_ids = [c.run_id for c in expand(alone)]
    assert set(q_ids) <= set(b) and all(a[r] == b[r] for r in q_ids)


def test_every_agent_sees_the_same_start_states_at_a_seed(tmp_path):
    spec = load_spec(_spec(tmp_path), ["sweep={}", "seeds=1"])
    run_experiment(spec, tmp_path / "s", backend="sequential")
    starts = [[t["start"] for t in r.trials] for r in RunStore(tmp_path / "s").results()]
    assert len(starts) == 2 and starts[0] == starts[1]


def test_a_diverging_run_is_recorded_as_failed_and_the_sweep_goes_on(tmp_path):
    spec = load_spec(_diverging_spec(tmp_path))
    result = run_experiment(spec, tmp_path / "s", backend="sequential")
    assert len(result.computed) == 4 and len(result.failed) == 1
    (rid, error), = result.failed.items()
    assert error.startswith("DivergenceError") and "'Lift'" in error and "trial 2" in error
    assert "1.0281e+06" in error  # 251 r: the first target past 250 r, as constructed
    failed = RunStore(tmp_path / "s").record(rid)
    assert failed.status == "failed" and failed.config["point"] == {"agents.q.spec.gamma": 1.0}
    assert len(failed.trials) == 2  # the trials before the divergence are kept
    rows = {r["configuration"]: r for r in store_status(RunStore(tmp_path / "s"))}
    diverged = rows['q @ agents.q.spec.gamma=1.0']
    assert diverged["failed"] == 1 and diverged["last_error"].startswith("DivergenceError")
    assert sum(r["complete"] for r in rows.values()) == 3


def test_a_store_with_finished_runs_is_refused_without_resume(tmp_path):
    spec = load_spec(_spec(tmp_path), ["sweep={}", "seeds=1"])
    run_experiment(spec, tmp_path / "s", backend="sequential")
    with pytest.raises(SpecError, match="--resume"):
        run_experiment(spec, tmp_path / "s", backend="sequential")
    again = run_experiment(spec, tmp_path / "s", backend="sequential", resume=True)
    assert again.computed == [] and len(again.skipped) == 2


def test_another_sweep_is_refused_in_the_same_store(tmp_path):
    run_experiment(load_spec(_spec(tmp_path), ["sweep={}", "seeds=1"]), tmp_path / "s",
                   backend="sequential")
    with pytest.raises(SpecError, match="another sweep"):
        run_experiment(load_spec(_spec(tmp_path), ["sweep={}", "seeds=2", "name=other"]),
                       tmp_path / "s", backend="sequential", resume=True)


def test_raising_seeds_on_resume_computes_only_the_new_seeds(tmp_path):
    one = run_experiment(load_spec(_spec(tmp_path), ["sweep={}", "seeds=1"]), tmp_path / "s",
                         backend="sequential")
    before = {p.name: p.read_bytes() for p in (tmp_path / "s").glob("*.jsonl")}
    two = run_experiment(load_spec(_spec(tmp_path), ["sweep={}", "seeds=2"]), tmp_path / "s",
                         backend="sequential", resume=True)
    assert sorted(two.skipped) == sorted(one.computed) and len(two.computed) == len(one.computed)
    assert {p.name: p.read_bytes() for p in (tmp_path / "s").glob("*.jsonl")
            if p.name in before} == before
    assert RunStore(tmp_path / "s").read_manifest()["runs"] == [c.run_id for c in two.runs]


def test_bad_backend_and_jobs_are_refused(tmp_path):
    spec = load_spec(_spec(tmp_path))
    with pytest.raises(SpecError, match="valid backends are"):
        run_experiment(spec, tmp_path / "s", backend="spark")
    with pytest.raises(SpecError, match="n_jobs"):
        run_experiment(spec, tmp_path / "s", n_jobs=0)
    with pytest.raises(SpecError, match="--address is for the dask and ray"):
        run_experiment(spec, tmp_path / "s", backend="loky", address="tcp://x:1")


def test_results_table_numbers_are_the_run_files_numbers(tmp_path):
    spec = load_spec(_spec(tmp_path), ["seeds=3"])
    run_experiment(spec, tmp_path / "s", backend="sequential")
    results = group_results(RunStore(tmp_path / "s"), block=10, last_blocks=2)
    assert len(results) == 4 and all(len(r.seeds) == 3 for r in results)
    rows = {r["configuration"]: r for r in results_table(results)}
    row = rows["q @ agents.q.spec.alpha=0.3"]
    # recompute from the files: the mean over seeds of each seed's last two blocks of ten
    finals = []
    for path in sorted((tmp_path / "s").glob("*.jsonl")):
        record = read_run(path)
        if record.config["label"] == "q" and record.config["point"]["agents.q.spec.alpha"] == 0.3:
            eff = [t["efficiency"] for t in record.trials]
            finals.append(np.mean([np.mean(eff[10:20]), np.mean(eff[20:30])]))
    assert len(finals) == 3 and row["final_mean"] == pytest.approx(np.mean(finals))
    assert row["final_low"] <= row["final_iqm"] <= row["final_high"]


def test_hierarl_run_and_status_from_the_command_line(tmp_path):
    spec = _spec(tmp_path)
    out = tmp_path / "store"
    result = runner.invoke(app, ["run", str(spec), "--out", str(out), "--backend", "sequential",
                                 "--seeds", "1", "--set", "trials=20", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["computed"] == 4 and report["failed"] == {}
    assert {r["configuration"] for r in report["results"]} == {
        "q @ agents.q.spec.alpha=0.1", "q @ agents.q.spec.alpha=0.3",
        "plan @ agents.q.spec.alpha=0.1", "plan @ agents.q.spec.alpha=0.3"}
    status = runner.invoke(app, ["status", str(out), "--json"])
    assert status.exit_code == 0, status.output
    rows = json.loads(status.stdout.strip().splitlines()[-1])
    assert sum(r["complete"] for r in rows) == 4 and sum(r["pending"] for r in rows) == 0


def test_hierarl_run_exits_1_when_a_run_failed(tmp_path):
    spec = _diverging_spec(tmp_path)
    result = runner.invoke(app, ["run", str(spec), "--out", str(tmp_path / "s"), "--backend",
                                 "sequential", "--set", "sweep={}",
                                 "--set", "agents.q.spec.gamma=1.0"])
    assert result.exit_code == 1, result.output
    assert "DivergenceError" in result.output


def test_hierarl_run_reports_every_problem_of_a_bad_spec_with_exit_2(tmp_path):
    bad = SMALL.replace('kind = "gripper"', 'kind = "gripper"\nblok_width = 3').replace(
        'mode = "declared"', 'mode = "declard"')
    result = runner.invoke(app, ["run", str(_spec(tmp_path, bad)), "--out", str(tmp_path / "s"),
                                 "--set", "trials=-1"])
    assert result.exit_code == 2
    for words in ("3 problem(s)", "world.blok_width", "did you mean 'block_width'",
                  "agents.plan.mode", "'declard'", "trials"):
        assert words in result.output
    assert not (tmp_path / "s").exists()  # nothing written for a spec that does not validate


def test_status_refuses_a_directory_that_is_not_a_store(tmp_path):
    result = runner.invoke(app, ["status", str(tmp_path / "nowhere")])
    assert result.exit_code == 2 and "not a directory" in result.output


def _complete_files(store: Path) -> dict[str, tuple[int, int]]:
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in store.glob("*.jsonl")
            if not p.name.endswith(".failed.jsonl")}


def test_a_sweep_killed_with_sigkill_resumes_to_identical_results(tmp_path):
    spec = _spec(tmp_path, SMALL.replace("trials = 30", "trials = 150"))
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "hierarl.cli", "run", str(spec), "--out", str(out), "-j", "2",
           "--set", "seeds=3"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    while len(_complete_files(out)) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its loky workers, mid-sweep
    proc.wait()
    kept = _complete_files(out)
    assert 2 <= len(kept) < 12, "the sweep should have been killed part-way"
    status = {s for s in RunStore(out).status().values()}
    assert status <= {"complete", "partial", "pending"} and "complete" in status

    resumed = runner.invoke(app, ["run", str(spec), "--out", str(out), "-j", "2",
                                  "--set", "seeds=3", "--resume", "--json"])
    assert resumed.exit_code == 0, resumed.output
    report = json.loads(resumed.stdout.strip().splitlines()[-1])
    assert report["skipped"] == len(kept) and report["computed"] == 12 - len(kept)
    after = _complete_files(out)
    assert all(after[name] == stamp for name, stamp in kept.items())  # not computed again

    fresh = tmp_path / "fresh"
    run_experiment(load_spec(spec, ["seeds=3"]), fresh, backend="sequential")
    assert RunStore(out).digest() == RunStore(fresh).digest()
    assert not list(out.glob("*.part"))


def test_a_change_retargets_every_agent_and_tags_the_phase(tmp_path):
    from hierarl.experiments.engine import execute

    spec = ExperimentSpec.model_validate({
        "name": "change", "trials": 12, "world": {"kind": "gripper", "start_distance": [1, 6]},
        "agents": {"q": {"kind": "hierarchy"}, "plan": {"kind": "planner", "mode": "declared"},
                   "flat": {"kind": "flat"}},
        "change": {"name": "lift only to 3", "at": 8,
                   "goal": {"gripping": 1, "block_elevation": 3}}})
    for config in expand(spec):
        outcome = execute(config)
        assert outcome.error is None, outcome.error
        assert [r["phase"] for r in outcome.records] == ["before"] * 8 + ["after"] * 4
        # the oracle measures the new goal after the change: lift to 3, not to the top
        for r in outcome.records:
            s = r["start"]
            lift = 20 if r["phase"] == "before" else 3
            assert r["min_steps"] == s["distance"] + abs(s["aperture"] - 4) + s["arm_height"] + lift
        kept = outcome.summary["config"]["retargeted"][0]["kept"]
        if config.label == "q":
            assert {"Obtain", "Reach", "Grasp", "Arm"} <= set(kept)
        else:
            assert kept == ["everything"]
        if config.label == "plan":
            assert all(r["efficiency"] == 1.0 for r in outcome.records)


def test_a_change_at_or_after_the_last_trial_is_refused(tmp_path):
    with pytest.raises(ValueError, match="change.at = 5 must be below trials = 5"):
        ExperimentSpec.model_validate({"name": "x", "trials": 5,
                                       "agents": {"q": {"kind": "hierarchy"}},
                                       "change": {"name": "late", "at": 5}})


def test_a_check_across_fields_names_them_without_echoing_the_spec(tmp_path):
    """A model's own check (here milestone against block and trials) is one line naming its
    fields, not the whole spec table pydantic hands it as its input."""
    path = _spec(tmp_path)
    with pytest.raises(SpecError) as info:
        load_spec(path, ["trials=50", "block=50", "milestone=50"])
    (line,) = str(info.value).splitlines()[1:]
    assert "milestone = 50 must end a block" in line and "given" not in line and "{" not in line


def test_a_learned_planner_survives_a_world_change_that_refutes_what_it_learned():
    from hierarl.experiments.engine import execute

    # at width 3 the grip happens at aperture 3, not 4: the learned grip effect loses every
    # pre-state that supported it, and must be dropped and relearned, not crash the run
    spec = ExperimentSpec.model_validate({
        "name": "narrower", "trials": 60, "world": {"kind": "gripper", "start_distance": [1, 4],
                                                    "start_arm": [0, 2]},
        "agents": {"plan": {"kind": "planner", "mode": "learned"}},
        "change": {"name": "width 3", "kind": "world", "at": 30,
                   "world": {"kind": "gripper", "block_width": 3, "start_distance": [1, 4],
                             "start_arm": [0, 2]}}})
    (config,) = expand(spec)
    outcome = execute(config)
    assert outcome.error is None, outcome.error
    after = [r for r in outcome.records if r["phase"] == "after"]
    assert all(r["success"] for r in after[-10:])
    assert [r["efficiency"] for r in after[-5:]] == [1.0] * 5


def test_hierarl_run_judges_a_world_by_its_own_quality(tmp_path):
    """Advection has no goal and no oracle of steps: `hierarl run` tabulates the fraction of
    the oracle's cost reduction (the world's `quality`), equal to the run files' measures."""
    spec = tmp_path / "advection.toml"
    spec.write_text('name = "adv"\ntrials = 6\nblock = 2\nmax_steps = 100\nseeds = 2\n'
                    '[world]\nkind = "advection"\nn_cells = 100\n'
                    '[agents.controller]\nkind = "cancelling-controller"\n')
    out = tmp_path / "store"
    result = runner.invoke(app, ["run", str(spec), "--out", str(out), "--backend", "sequential",
                                 "--json"])
    assert result.exit_code == 0, result.output
    assert "cost reduction over the last 10 blocks" in result.output
    (row,) = json.loads(result.stdout.strip().splitlines()[-1])["results"]
    finals = [np.mean([t["measure"]["cost_reduction"] for t in read_run(p).trials])
              for p in sorted(out.glob("*.jsonl"))]
    assert len(finals) == 2 and row["final_mean"] == pytest.approx(np.mean(finals))
