"""Cells' progress files (`hierarl.experiments.progress`): a long cell killed mid-run resumes
from its saved state to the uninterrupted cell's records, and a progress file this user did
not sign, or that belongs to another run, is never unpickled."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import time

import pytest

from hierarl.errors import SpecError
from hierarl.experiments.engine import execute
from hierarl.experiments.procedures import run_experiment
from hierarl.experiments.procedures.flow_control import (FLOW_SHAPES, FlowControlSpec,
                                                         ShapeSpec)
from hierarl.experiments.progress import Progress, progress_path
from hierarl.experiments.results import store_problems
from hierarl.experiments.store import RunStore
from hierarl.experiments.trials import TrialRun

from _support import without_wall_times


def _spec(learner: ShapeSpec, trials: int = 6, **extra) -> FlowControlSpec:
    return FlowControlSpec(name="progress", world={"n_cells": 100, "episode_steps": 40},
                           trials=trials, block=2, budgets=[trials], seeds=1, controller=False,
                           learners={"learner": learner},
                           evaluation={"every": 2, "episodes": 2, "test_episodes": 3}, **extra)


def _interrupted(cell, path, after: int, monkeypatch) -> None:
    """Run `cell` with its progress saved at every trial and stop it, as a kill would (an
    exception no cell catches), after `after` trials."""
    step, calls = TrialRun.step, []

    def stopping(run):
        if len(calls) == after:
            raise KeyboardInterrupt("killed")
        calls.append(1)
        return step(run)

    monkeypatch.setattr(TrialRun, "step", stopping)
    with pytest.raises(KeyboardInterrupt):
        execute(cell, progress=Progress(path, cell.run_id, seconds=0))
    monkeypatch.setattr(TrialRun, "step", step)


def _counting_steps(monkeypatch) -> list:
    step, calls = TrialRun.step, []

    def counted(run):
        calls.append(1)
        return step(run)

    monkeypatch.setattr(TrialRun, "step", counted)
    return calls


@pytest.mark.parametrize("learner, channels", [(ShapeSpec(), None),
                                               (ShapeSpec(algorithm="PPO"), None),
                                               (ShapeSpec(algorithm="PPO"), 2)],
                         ids=["q", "ppo", "ppo-vector"])
def test_a_killed_cell_resumes_from_its_progress_to_the_uninterrupted_records(
        learner, channels, tmp_path, monkeypatch):
    if learner.algorithm == "PPO":
        pytest.importorskip("stable_baselines3")
    spec = _spec(learner, ppo={"algorithm": "PPO", "n_steps": 64, "n_envs": channels})
    (cell,) = FLOW_SHAPES.cells(spec)
    whole = execute(cell)
    path = progress_path(tmp_path, cell.run_id)
    _interrupted(cell, path, 4, monkeypatch)
    assert json.loads(path.read_bytes().partition(b"\n")[0])["trials"] == 4
    steps = _counting_steps(monkeypatch)
    resumed = execute(cell, progress=Progress(path, cell.run_id, seconds=0))
    assert len(steps) == 2  # the two trials left, not six from zero
    assert without_wall_times(resumed.records) == without_wall_times(whole.records)
    assert resumed.summary["best_model"] == whole.summary["best_model"]


def _signed(tmp_path, run_id: str, state, trials: int = 3):
    progress = Progress(progress_path(tmp_path, run_id), run_id, seconds=0)
    assert progress.save(state, trials)
    return progress


class _Planted:
    """What a stranger could plant: unpickling it writes a file."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.makedirs, (str(self.marker),))


def test_a_progress_file_not_signed_by_this_user_is_never_unpickled(tmp_path, monkeypatch):
    marker = tmp_path / "ran"
    progress = _signed(tmp_path, "r1", ("a state",))
    assert progress.load(tuple) == ("a state",)
    header, tag, payload = progress.path.read_bytes().split(b"\n", 2)
    progress.path.write_bytes(header + b"\n" + tag + b"\n" + pickle.dumps(_Planted(marker)))
    assert progress.load(object, allow=["os"]) is None  # the tag no longer verifies
    assert not marker.exists()
    # signed with another user's key: the same
    monkeypatch.setenv("HIERARL_STATE_DIR", str(tmp_path / "someone-else"))
    theirs = _signed(tmp_path / "theirs", "r1", ("theirs",))
    monkeypatch.undo()
    mine = Progress(theirs.path, "r1")
    assert theirs.load(tuple) == ("theirs",) and mine.load(tuple) is None


def test_a_progress_file_of_another_run_or_version_is_ignored(tmp_path, monkeypatch):
    saved = _signed(tmp_path, "r1", ("state of r1",))
    assert Progress(saved.path, "r2").load(tuple) is None
    monkeypatch.setattr("hierarl.__version__", "0.0.0-other")
    assert Progress(saved.path, "r1").load(tuple) is None


def test_saves_come_at_most_every_seconds_and_bad_values_are_refused(tmp_path):
    now = [0.0]
    progress = Progress(tmp_path / "p.pkl", "r", seconds=30, clock=lambda: now[0])
    assert not progress.save(("early",), 1)
    now[0] = 31.0
    assert progress.save(("due",), 2) and not progress.save(("again",), 3)
    assert progress.load(tuple) == ("due",)
    progress.path.unlink()
    assert not progress.path.exists() and progress.load(tuple) is None
    for bad in (-1, float("nan"), "10", True):
        with pytest.raises(SpecError, match="checkpoint seconds must be a number >= 0"):
            Progress(tmp_path / "p.pkl", "r", seconds=bad)
    with pytest.raises(SpecError, match="checkpoint seconds"):
        run_experiment(_spec(ShapeSpec()), tmp_path / "x", backend="sequential",
                       checkpoint_seconds=-5)


def test_without_resume_a_cell_starts_from_zero_and_a_committed_cell_leaves_no_progress(
        tmp_path, monkeypatch):
    spec = _spec(ShapeSpec())
    (cell,) = FLOW_SHAPES.cells(spec)
    path = progress_path(tmp_path / "out", cell.run_id)
    _interrupted(cell, path, 3, monkeypatch)
    steps = _counting_steps(monkeypatch)
    assert run_experiment(spec, tmp_path / "out", backend="sequential").ok
    assert len(steps) == 6 and not path.exists()


def test_hierarl_run_killed_mid_cell_resumes_it_with_the_same_records(tmp_path):
    """The whole path: `hierarl run` SIGKILLed once a cell has saved progress, then
    `--resume`; the records equal an uninterrupted run's."""
    spec = tmp_path / "flow.toml"
    spec.write_text('procedure = "flow-shapes"\nname = "killed"\ntrials = 200\nblock = 10\n'
                    'budgets = [200]\nseeds = 1\ncontroller = false\n[world]\nn_cells = 100\n'
                    'episode_steps = 40\n[learners.q]\nshape = "gaussian"\n')
    command = [sys.executable, "-m", "hierarl.cli", "run", str(spec), "--backend", "sequential",
               "--checkpoint-seconds", "0", "-q"]
    killed = subprocess.Popen(command + ["--out", str(tmp_path / "a")],
                              start_new_session=True)
    deadline = time.monotonic() + 120
    while not list((tmp_path / "a" / "progress").glob("*.pkl")):
        assert killed.poll() is None and time.monotonic() < deadline, "no progress saved"
        time.sleep(0.01)
    os.killpg(killed.pid, signal.SIGKILL)
    killed.wait()
    (saved,) = (tmp_path / "a" / "progress").glob("*.pkl")
    done = json.loads(saved.read_bytes().partition(b"\n")[0])["trials"]
    assert 0 < done < 200
    (line,) = [x for x in store_problems(RunStore(tmp_path / "a")) if "saved progress" in x]
    assert f"1 run(s) with saved progress, which --resume continues: {saved.stem} " \
           f"({done} trials)" in line
    subprocess.run(command + ["--out", str(tmp_path / "a"), "--resume"], check=True)
    subprocess.run(command + ["--out", str(tmp_path / "b")], check=True)
    (a,), (b,) = RunStore(tmp_path / "a").results(), RunStore(tmp_path / "b").results()
    assert len(a.trials) == 200
    assert without_wall_times(a.trials) == without_wall_times(b.trials)
    assert not list((tmp_path / "a" / "progress").glob("*"))


def test_a_failed_cell_keeps_its_progress_and_resume_continues_it(tmp_path, monkeypatch):
    """A cell that fails after saving (here: an error at its fifth trial) keeps its progress
    file, and `--resume`, which runs failed cells again, continues from it to the records of a
    cell that never failed."""
    spec = _spec(ShapeSpec())
    whole = execute(FLOW_SHAPES.cells(spec)[0])
    step, calls = TrialRun.step, []

    def failing(run):
        if len(calls) == 4:
            raise RuntimeError("a bug, fixed before the resume")
        calls.append(1)
        return step(run)

    monkeypatch.setattr(TrialRun, "step", failing)
    out = tmp_path / "out"
    first = run_experiment(spec, out, backend="sequential", checkpoint_seconds=0)
    assert not first.ok and "a bug" in next(iter(first.failed.values()))
    (run_id,) = first.failed
    assert progress_path(out, run_id).exists()
    monkeypatch.setattr(TrialRun, "step", step)
    steps = _counting_steps(monkeypatch)
    assert run_experiment(spec, out, backend="sequential", resume=True,
                          checkpoint_seconds=0).ok
    assert len(steps) == 2 and not progress_path(out, run_id).exists()
    (record,) = RunStore(out).results()
    assert without_wall_times(record.trials) == without_wall_times(whole.records)
