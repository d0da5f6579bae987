"""The engine's own contracts that no procedure test reaches: local workers die with their
driver."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SLOW_SPEC = """
name = "slow"
trials = 100000
max_steps = 1000
seeds = 4
[world]
kind = "gripper"
[agents.q]
kind = "hierarchy"
name = "obtain"
"""


def _alive(pid: int) -> bool:
    """Whether `pid` is a running process (a zombie waiting to be reaped is not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state != "Z"


def _cpu_seconds(pid: int) -> float:
    """The user and system CPU time `pid` has used so far."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


@pytest.mark.skipif(not Path("/proc").is_dir() or sys.platform != "linux",
                    reason="reads process states from /proc")
def test_no_local_worker_outlives_a_killed_driver(tmp_path):
    spec = tmp_path / "slow.toml"
    spec.write_text(SLOW_SPEC)
    driver = subprocess.Popen([sys.executable, "-m", "hierarl.cli", "run", str(spec), "--out",
                               str(tmp_path / "out"), "-j", "2", "--quiet"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # the workers that are computing a run: past their imports (a few CPU-seconds; under
        # load that takes many wall-seconds, so wall time alone does not tell)
        deadline = time.monotonic() + 300
        workers: list[int] = []
        while time.monotonic() < deadline and len(workers) < 2:
            workers = [p for p in _children(driver.pid) if _alive(p) and _cpu_seconds(p) > 4]
            time.sleep(0.2)
        assert len(workers) >= 2, "the driver started no computing worker processes"
    finally:
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(map(_alive, workers)):
        time.sleep(0.2)
    left = [p for p in workers if _alive(p)]
    for pid in left:  # do not leave them computing after a failure either
        os.kill(pid, signal.SIGKILL)
    assert not left, f"workers {left} still ran 10 s after their driver was killed"


def test_the_costliest_cells_start_first_and_the_order_changes_no_record(tmp_path):
    """Cells are submitted by descending `cost` (a hierarchy's trials cost more than a
    planner's, more trials more than fewer), across batches; a store written in that order
    holds the records of each cell computed alone."""
    from hierarl.experiments.callbacks import Callback
    from hierarl.experiments.engine import Batch, execute, run_batches
    from hierarl.experiments.spec import ExperimentSpec, expand
    from hierarl.experiments.store import RunStore

    def spec(name, trials):
        return ExperimentSpec.model_validate({
            "name": name, "trials": trials, "seeds": 1, "max_steps": 200,
            "world": {"kind": "gripper"},
            "agents": {"planner": {"kind": "planner", "mode": "declared"},
                       "q": {"kind": "hierarchy", "spec": {"approximator": "LinearLMS"}}}})

    small, large = expand(spec("small", 3)), expand(spec("large", 6))
    assert [c.cost for c in small] == [3.0, 30.0] and [c.cost for c in large] == [6.0, 60.0]
    order: list[str] = []

    class _Order(Callback):
        def on_result(self, outcome):
            order.append(outcome.run_id)

    batches = [Batch(tmp_path / "small", "small", small, {}),
               Batch(tmp_path / "large", "large", large, {})]
    run_batches(batches, backend="sequential", callback=_Order())
    by_cost = sorted(small + large, key=lambda c: -c.cost)
    assert order == [c.run_id for c in by_cost]
    keys = ("trial", "start", "steps", "decisions", "efficiency", "success", "invocations")
    strip = lambda rs: [{k: r[k] for k in keys} for r in rs]  # noqa: E731 (no timings)
    for batch in batches:
        store = RunStore(batch.out)
        for cell in batch.cells:
            alone = execute(cell)
            assert strip(store.record(cell.run_id).trials) == strip(alone.records)


def test_a_cell_runs_with_fewer_full_collections_and_the_same_records():
    """While a cell runs the oldest generation is collected less often (`execute`), and the
    thresholds are the caller's again after it, also after a cell that fails; the records are
    those of the cell run under Python's default thresholds."""
    import gc

    from hierarl.experiments.engine import _FULL_COLLECTION_EVERY, execute
    from hierarl.experiments.spec import ExperimentSpec, expand
    from hierarl.experiments.store import _without_wall

    cell = expand(ExperimentSpec.model_validate({
        "name": "gc", "trials": 20, "seeds": 1, "max_steps": 200, "world": {"kind": "gripper"},
        "agents": {"planner": {"kind": "planner", "mode": "learned"}}}))[0]
    seen: list[tuple[int, int, int]] = []

    class _Watching:
        run_id, label, seed = "watching", "watching", 0

        def execute(self, records, keep):
            seen.append(gc.get_threshold())
            raise RuntimeError("fails inside")

    before = gc.get_threshold()
    assert execute(_Watching()).failed
    assert seen == [(before[0], before[1], max(before[2], _FULL_COLLECTION_EVERY))]
    assert gc.get_threshold() == before
    reference: list[dict] = []
    cell.execute(reference, False)
    assert _without_wall(execute(cell).records) == _without_wall(reference)
