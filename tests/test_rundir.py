"""Run directories are safe to open and to write: a planted pickle never runs (checkpoints,
policies, the paths comparison.json names), a planted link is never written through, a kill
between a policy and its run's commit loses nothing, and one process writes a directory."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from _support import Grid
from hierarl.cli import app
from hierarl.errors import SpecError
from hierarl.activities import HierarchicalQ
from hierarl.examples import obtain
from hierarl.experiments.compare import ComparisonSpec, run_comparison
from hierarl.experiments.report import read_comparison, write_report
from hierarl.experiments.rundir import LOCK_FILE, load_pickle, writer_lock
from hierarl.experiments.spec import expand, load_spec
from hierarl.experiments.store import RunStore
from hierarl.experiments.trials import TrialRun
from hierarl.worlds import GripperBlock
from test_compare import TINY, _toml
from test_sweep import SMALL

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]


# -------------------------------------------------------------------------------- payloads

class _System:
    """Unpickles as os.system("touch <marker>")."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


class _Getattr:
    """Unpickles as getattr(TrialRun, "save"): a hierarl function reached through a class."""

    def __reduce__(self):
        return getattr, (TrialRun, "save")

    def __call__(self, *args):  # the pickler wants the callable of a reduce to be callable
        raise AssertionError


class _SaveThrough:
    """Unpickles as TrialRun.save([], marker): writes the marker through hierarl's own code."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return _Getattr(), ([], str(self.marker))


def _global(module: str, name: str, arg: str) -> bytes:
    """A protocol-4 pickle calling `module`.`name`(arg), spelt by hand: what no Python object
    pickles to (a dotted name reaching `os` through a hierarl module)."""
    def text(s: str) -> bytes:
        return b"\x8c" + bytes([len(s.encode())]) + s.encode()
    return b"\x80\x04" + text(module) + text(name) + b"\x93" + text(arg) + b"\x85R."


def _payloads(tmp: Path) -> dict[str, tuple[bytes, Path]]:
    """Each malicious pickle with the marker file it would create if anything ran."""
    markers = {k: tmp / f"marker-{k}" for k in ("system", "dotted", "builder", "getattr")}
    evil = tmp / "evil.py"
    evil.write_text(f"open({str(markers['builder'])!r}, 'w').close()\ndef fn(world): pass\n")
    return {
        "system": (pickle.dumps(_System(markers["system"])), markers["system"]),
        "dotted": (_global("hierarl.experiments.store", "os.system",
                           f"touch {markers['dotted']}"), markers["dotted"]),
        # a hierarl function that imports a file: hierarl's module, but not a class
        "builder": (_global("hierarl.experiments.agents", "_load", f"{evil}:fn"),
                    markers["builder"]),
        "getattr": (pickle.dumps(_SaveThrough(markers["getattr"])), markers["getattr"]),
    }


PAYLOADS = ["system", "dotted", "builder", "getattr"]


def _one_error(result) -> None:
    """Refused as the CLI refuses a user error: exit 2, one error, no traceback."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and result.output.count("error:") == 1
    assert "refuses to load" in result.output


@pytest.fixture(scope="module")
def comparison(tmp_path_factory) -> Path:
    """A real comparison directory (`hierarl compare` of test_compare's tiny spec)."""
    root = tmp_path_factory.mktemp("cmp") / "tiny_runs"
    run_comparison(ComparisonSpec.model_validate(TINY), root, backend="sequential")
    return root


def _copy(comparison: Path, tmp: Path) -> Path:
    target = tmp / "tiny_runs"
    shutil.copytree(comparison, target)
    return target


# -------------------------------------------------------------------- nothing read runs code

@pytest.mark.parametrize("payload", PAYLOADS)
def test_a_planted_checkpoint_never_runs_under_trials_resume(tmp_path, payload):
    data, marker = _payloads(tmp_path)[payload]
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "checkpoint.pkl").write_bytes(data)
    result = runner.invoke(app, ["trials", "gripper", "--trials", "5", "--out",
                                 str(tmp_path / "r"), "--resume"])
    _one_error(result)
    assert "checkpoint.pkl" in result.output
    assert not marker.exists()


@pytest.mark.parametrize("payload", PAYLOADS)
def test_a_planted_policy_never_runs_under_report(comparison, tmp_path, payload):
    data, marker = _payloads(tmp_path)[payload]
    runs = _copy(comparison, tmp_path)
    (runs / "policies" / "q.pkl").write_bytes(data)
    result = runner.invoke(app, ["report", str(runs)])
    _one_error(result)
    assert "q.pkl" in result.output
    assert not marker.exists()


@pytest.mark.parametrize("payload", PAYLOADS)
def test_a_planted_policy_never_runs_under_compare_resume(comparison, tmp_path, payload):
    data, marker = _payloads(tmp_path)[payload]
    runs = _copy(comparison, tmp_path)
    (runs / "policies" / "q.pkl").write_bytes(data)
    spec = tmp_path / "tiny.toml"
    spec.write_text(_toml(TINY))
    result = runner.invoke(app, ["compare", str(spec), "--out", str(runs), "--backend",
                                 "sequential", "--resume"])
    _one_error(result)
    assert not marker.exists()


@pytest.mark.parametrize("payload", PAYLOADS)
def test_the_python_loaders_refuse_a_payload_naming_the_file_and_the_global(
        comparison, tmp_path, payload):
    data, marker = _payloads(tmp_path)[payload]
    (tmp_path / "x.pkl").write_bytes(data)
    with pytest.raises(SpecError, match=r"x\.pkl refuses to load .*hierarl's own objects"):
        TrialRun.load(tmp_path / "x.pkl")
    runs = _copy(comparison, tmp_path)
    (runs / "policies" / "q.pkl").write_bytes(data)
    with pytest.raises(SpecError, match="q.pkl refuses to load"):
        write_report(runs)
    assert not marker.exists()


@pytest.mark.parametrize("module, name", [
    ("hierarl.experiments.store", "os.system"),  # a module no run holds an object of
    ("hierarl.experiments.agents", "importlib.import_module"),  # dotted, through an allowed one
    ("hierarl.experiments.agents", "Path"),  # a class re-exported, not defined there
    ("builtins", "eval"), ("numpy", "load"),
])
def test_the_refusal_names_the_global_it_refused(tmp_path, module, name):
    (tmp_path / "x.pkl").write_bytes(_global(module, name, "1"))
    with pytest.raises(SpecError, match=f"refuses to load {module}.{name}".replace(".", r"\.")):
        TrialRun.load(tmp_path / "x.pkl")


@pytest.mark.parametrize("contents", [b"", b"garbage", pickle.dumps([1, 2])[:-3]])
def test_a_damaged_or_empty_checkpoint_is_a_spec_error(tmp_path, contents):
    (tmp_path / "x.pkl").write_bytes(contents)
    with pytest.raises(SpecError, match="x.pkl is not a readable trial-run checkpoint"):
        TrialRun.load(tmp_path / "x.pkl")


def test_a_real_checkpoint_and_policy_load_and_a_foreign_class_needs_allow(comparison, tmp_path):
    world = GripperBlock()
    run = TrialRun(world, HierarchicalQ(obtain(world)), 3, 0, max_steps=100)
    run.step()
    run.save(tmp_path / "c.pkl")
    assert TrialRun.load(tmp_path / "c.pkl").records == run.records
    assert isinstance(TrialRun.load(comparison / "policies" / "q.pkl"), TrialRun)
    from hierarl.activities import FlatQ

    grid = TrialRun(Grid(), FlatQ(), 3, 0)
    grid.save(tmp_path / "g.pkl")
    with pytest.raises(SpecError, match=r"refuses to load _support\.Grid"):
        TrialRun.load(tmp_path / "g.pkl")
    assert isinstance(TrialRun.load(tmp_path / "g.pkl", allow=["_support"]).world, Grid)
    with pytest.raises(SpecError, match="not a hierarl trial-run checkpoint"):
        (tmp_path / "l.pkl").write_bytes(pickle.dumps([1]))
        load_pickle(tmp_path / "l.pkl", "trial-run checkpoint", TrialRun)


@pytest.mark.parametrize("field, value", [
    ("policies", {"q": "../outside.pkl"}), ("policies", {"q": "ABSOLUTE"}),
    ("main", "../elsewhere"), ("policies", {"q": "policies/../../outside.pkl"}),
])
def test_paths_in_comparison_json_never_leave_the_directory(comparison, tmp_path, field, value):
    data, marker = _payloads(tmp_path)["system"]
    runs = _copy(comparison, tmp_path)
    (tmp_path / "outside.pkl").write_bytes(data)
    shutil.copytree(runs / "main", tmp_path / "elsewhere")
    if value == {"q": "ABSOLUTE"}:
        value = {"q": str(tmp_path / "outside.pkl")}
    meta = json.loads((runs / "comparison.json").read_text())
    meta[field] = value
    (runs / "comparison.json").write_text(json.dumps(meta))
    with pytest.raises(SpecError, match="leads outside"):
        read_comparison(runs)
    result = runner.invoke(app, ["report", str(runs)])
    assert result.exit_code == 2 and "leads outside" in result.output
    assert not marker.exists()


def test_a_policy_that_is_a_link_out_of_the_directory_is_refused(comparison, tmp_path):
    runs = _copy(comparison, tmp_path)
    (tmp_path / "outside.pkl").write_bytes((runs / "policies" / "q.pkl").read_bytes())
    (runs / "policies" / "q.pkl").unlink()
    (runs / "policies" / "q.pkl").symlink_to(tmp_path / "outside.pkl")
    with pytest.raises(SpecError, match="leads outside"):
        read_comparison(runs)


# ------------------------------------------------------------- nothing written through a link

def _plant(link: Path, target: Path) -> None:
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(target)


def test_planted_links_in_a_store_are_never_written_through(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SMALL)
    out = tmp_path / "store"
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    experiment = load_spec(spec)
    names = [f"{c.run_id}.jsonl.part" for c in expand(experiment)] + ["manifest.json.part"]
    for name in names:
        _plant(out / name, target)
    result = runner.invoke(app, ["run", str(spec), "--out", str(out), "--backend",
                                 "sequential"])
    assert result.exit_code == 0, result.output
    assert target.read_text() == "keep me"
    assert set(RunStore(out).status().values()) == {"complete"}
    assert not any(p.is_symlink() for p in out.iterdir())


def test_planted_links_in_a_trials_directory_are_never_written_through(tmp_path):
    out = tmp_path / "r"
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    for name in ("checkpoint.pkl.part", "trials.jsonl.part", "summary.json.part",
                 "efficiency.svg.part", "trials.jsonl"):  # a link at the final name too
        _plant(out / name, target)
    result = runner.invoke(app, ["trials", "gripper", "--trials", "30", "--block", "10",
                                 "--checkpoint-every", "10", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert target.read_text() == "keep me"
    assert not (out / "trials.jsonl").is_symlink()
    assert len((out / "trials.jsonl").read_text().splitlines()) == 30


def test_a_planted_link_at_a_policy_temp_file_is_never_written_through(tmp_path):
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    _plant(tmp_path / "c" / "policies" / "q.pkl.part", target)
    _plant(tmp_path / "c" / "comparison.json.part", target)
    description = run_comparison(ComparisonSpec.model_validate(TINY), tmp_path / "c",
                                 backend="sequential")
    assert target.read_text() == "keep me"
    assert isinstance(TrialRun.load(tmp_path / "c" / description["policies"]["q"]), TrialRun)


def test_a_kill_right_after_a_policy_run_is_committed_keeps_its_policy(tmp_path, monkeypatch):
    """The policy is written before its run is committed: killed just after the commit, a
    resumed comparison still has the policy (written after it, the policy was lost)."""
    from hierarl.experiments import engine

    spec = ComparisonSpec.model_validate(TINY)
    write = engine._write

    def killed_after_commit(store, config, outcome):
        write(store, config, outcome)
        if outcome.trained is not None:
            raise KeyboardInterrupt  # as SIGKILL would, before anything else runs

    monkeypatch.setattr(engine, "_write", killed_after_commit)
    with pytest.raises(KeyboardInterrupt):
        run_comparison(spec, tmp_path / "c", backend="sequential")
    monkeypatch.setattr(engine, "_write", write)
    description = run_comparison(spec, tmp_path / "c", backend="sequential", resume=True)
    assert set(description["policies"]) == {"q"}
    policy = TrialRun.load(tmp_path / "c" / description["policies"]["q"])
    main_q = next(r for r in RunStore(tmp_path / "c" / "main").results()
                  if r.config["label"] == "q")
    assert [t["steps"] for t in policy.records] == [t["steps"] for t in main_q.trials]


# ----------------------------------------------------------------------- one writer per store

def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def _wait_for_lock(directory: Path, pid: int, proc: subprocess.Popen, seconds: float = 90) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if json.loads((directory / LOCK_FILE).read_text()).get("pid") == pid:
                return
        except (OSError, ValueError):
            pass
        time.sleep(0.05)
    raise AssertionError(f"process {pid} never took the lock of {directory}")


def test_a_second_hierarl_trials_is_refused_at_once_and_a_killed_ones_lock_is_taken_over(
        tmp_path):
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "hierarl.cli", "trials", "gripper", "--out", str(out)]
    first = subprocess.Popen(cmd + ["--trials", "100000"], env=_env(),
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for_lock(out, first.pid, first)
        t0 = time.monotonic()
        second = subprocess.run(cmd + ["--trials", "5"], env=_env(), capture_output=True,
                                text=True, timeout=120)
        assert second.returncode == 2, second.stderr
        assert f"pid {first.pid}" in second.stderr and "Traceback" not in second.stderr
        assert "one writer at a time" in second.stderr
        assert time.monotonic() - t0 < 60  # refused, not queued behind 100,000 trials
        assert first.poll() is None
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    # the dead writer's lock file still names it; its flock died with it
    assert json.loads((out / LOCK_FILE).read_text())["pid"] == first.pid
    third = runner.invoke(app, ["trials", "gripper", "--trials", "5", "--block", "5",
                                "--out", str(out)])
    assert third.exit_code == 0, third.output
    assert (out / "trials.jsonl").exists()


@pytest.mark.parametrize("command", ["run", "compare", "trials"])
def test_every_writing_command_is_refused_while_another_process_holds_the_lock(tmp_path,
                                                                               command):
    spec = tmp_path / "spec.toml"
    spec.write_text(SMALL if command == "run" else _toml(TINY))
    out = tmp_path / "d"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from hierarl.experiments.rundir import "
         "writer_lock\nwith writer_lock(sys.argv[1], 'test holder'):\n    time.sleep(120)",
         str(out)], env=_env())
    try:
        _wait_for_lock(out, holder.pid, holder)
        args = {"run": ["run", str(spec), "--out", str(out), "--backend", "sequential"],
                "compare": ["compare", str(spec), "--out", str(out), "--backend", "sequential"],
                "trials": ["trials", "gripper", "--trials", "5", "--out", str(out)]}[command]
        result = runner.invoke(app, args)
    finally:
        holder.kill()
        holder.wait()
    assert result.exit_code == 2, result.output
    assert f"pid {holder.pid} (test holder" in result.output
    assert "Traceback" not in result.output
    assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE]  # nothing else written


def test_a_lock_file_of_a_dead_process_is_taken_over_and_nesting_is_fine(tmp_path):
    (tmp_path / LOCK_FILE).write_text(json.dumps({"pid": 2 ** 22 + 12345, "started": "x"}))
    with writer_lock(tmp_path, "outer"):
        with writer_lock(tmp_path, "inner"):  # one process, one writer: no self-refusal
            assert json.loads((tmp_path / LOCK_FILE).read_text())["pid"] == os.getpid()
        with writer_lock(tmp_path, "again"):
            pass
