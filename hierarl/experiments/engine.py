"""The experiment engine: an experiment's cells, in parallel, into run stores that lose nothing.

The engine knows no kind of experiment. A *procedure* (`hierarl.experiments.procedures`)
expands a spec into *cells* -- one config and seed each, the unit that is computed, stored and
resumed -- and the engine does the rest, the same way for every procedure: it writes each
store's manifest before the first cell starts, skips the cells already complete, hands the
others to joblib (`Parallel(return_as="generator_unordered")` under `parallel_config`, so the
same code runs serially, on local processes (loky), on a Dask cluster or on Ray), and writes
each cell to its store the moment it arrives. Workers never touch a store, so a remote worker
needs no shared filesystem and one process owns every file.

Why results do not depend on the backend: a cell's numbers depend only on its config and seed,
from which it derives every random stream (`seeds`), never on which worker ran it or in what
order it finished.

Why a killed run loses no finished cell: a cell is committed by the store's rename once its
footer is on disk; `resume=True` skips every committed cell and reruns the rest (partial,
failed, pending). A cell that raises is recorded as failed, with its error and the records it
made before, and the others go on. A long cell can do better than rerun: one that declares
`resumable = True` is given a `Progress` on the local backends, saves its state to the store's
`progress/` as it runs, and a resumed experiment continues it from there
(`hierarl.experiments.progress`).
"""

from __future__ import annotations

import contextlib
import gc
import os
import socket
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Literal, Protocol, Sequence, runtime_checkable

from hierarl.errors import SpecError
from hierarl.extras import require
from hierarl.experiments.callbacks import Callback
from hierarl.experiments.progress import Progress, check_seconds, progress_path
from hierarl.experiments.rundir import writer_lock
from hierarl.experiments.store import RunStore, RunWriter

__all__ = ["BACKENDS", "Backend", "Cell", "Batch", "RunOutcome", "SweepResult", "execute",
           "check_backend", "run_batches"]

Backend = Literal["loky", "sequential", "dask", "ray"]
BACKENDS: tuple[str, ...] = ("loky", "sequential", "dask", "ray")

# Ray's joblib backend cannot yield results as they come (joblib accepts only
# return_as="list" for it), so Ray runs go in waves of one cell per worker, each wave written
# when it ends: the same results, a finished cell waits at most for its wave before it is saved.
_WAVES = {"ray"}

# the backends whose workers share the driver's filesystem: only they save cells' progress
_LOCAL = {"sequential", "loky"}


@runtime_checkable
class Cell(Protocol):
    """One unit of an experiment: a config and a seed, computed in a worker, stored as one run.

    `run_id` must be the store's hash of `stored_config()` and `seed` (`store.run_id`), so a
    reader can check that a run file is the cell it claims to be. `execute` appends each record
    to `records` as it is made -- what a failed cell keeps -- and returns the run's summary and,
    when `keep` is true, the trained run pickled (for what only a trained agent can show).
    A cell with `resumable = True` also accepts `progress=` (a `Progress`): it saves its state
    there as it goes and, started again, continues from what it loads.

    A cell may also have a `cost`: a rough relative estimate of its compute (e.g. trials times
    a per-trial cost of its agent). The engine submits the costliest cells first, so that on a
    pool the long ones do not start last and leave the other workers idle at the end
    (longest-processing-time-first scheduling); a cell without one counts as 0. It decides
    only the order cells start in, never a number.
    """

    label: str
    seed: Any

    @property
    def run_id(self) -> str: ...

    def stored_config(self) -> dict: ...

    def execute(self, records: list[dict], keep: bool) -> tuple[dict, bytes | None]: ...


@dataclass(frozen=True)
class Batch:
    """The cells of one store: `out`, the experiment's `name`, its cells and its spec as plain
    data (the manifest records it)."""

    out: Path
    name: str
    cells: Sequence[Cell]
    spec: dict


@dataclass(frozen=True)
class RunOutcome:
    """What a worker sends back for one cell: its records, and its summary or its error."""

    run_id: str
    label: str
    records: list[dict]
    summary: dict | None
    error: str | None = None
    wall_seconds: float = 0.0
    cpu_seconds: float = 0.0  # the worker's CPU time for this cell, whatever the machine's load
    trained: bytes | None = field(default=None, repr=False)
    seed: Any = None  # the cell's seed index, for a progress line that names the run

    @property
    def failed(self) -> bool:
        return self.error is not None


@dataclass
class SweepResult:
    """What the engine did with one store: which cells it computed, skipped (already complete)
    and saw fail."""

    out: Path
    runs: list[Cell]
    computed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    wall_seconds: float = 0.0
    cpu_seconds: float = 0.0  # summed over the computed runs (not the kept ones)

    @property
    def ok(self) -> bool:
        return not self.failed


def execute(cell: Cell, keep: bool = False, progress: Progress | None = None) -> RunOutcome:
    """Run one cell to the end (in a worker); any exception becomes a failed outcome that keeps
    the records made before it, so one bad cell never stops an experiment. A resumable cell
    given a `progress` saves its state there and continues from what it holds."""
    t0, c0 = time.perf_counter(), time.process_time()
    records: list[dict] = []
    options = {"progress": progress} if progress is not None else {}
    try:
        with _fewer_full_collections():
            summary, trained = cell.execute(records, keep, **options)
        return RunOutcome(cell.run_id, cell.label, records, summary,
                          wall_seconds=time.perf_counter() - t0, seed=_seed_index(cell),
                          trained=trained, cpu_seconds=time.process_time() - c0)
    except Exception as exc:  # noqa: BLE001 -- recorded with its traceback, never swallowed
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        error = f"{type(exc).__name__}: {exc}\n" + "".join(tb[-3:])
        return RunOutcome(cell.run_id, cell.label, records, None, error=error,
                          wall_seconds=time.perf_counter() - t0, seed=_seed_index(cell),
                          cpu_seconds=time.process_time() - c0)


_FULL_COLLECTION_EVERY = 100
"""While a cell runs, the garbage collector's oldest generation is collected after this many
collections of the middle one (Python's default: 10)."""


@contextlib.contextmanager
def _fewer_full_collections() -> Iterator[None]:
    """A tenth of Python's full garbage collections while a cell runs, the thresholds as they
    were after it. A full collection walks every object in the process, and a worker holds
    millions (numpy, scikit-learn, numba, torch, the planners' memos): on a plan-learned run
    of the fetch world its few full collections were ~0.6 of ~9 CPU-s. What a cell computes
    does not depend on when garbage is collected; only cyclic garbage waits longer (the young
    generations are collected as before)."""
    before = gc.get_threshold()
    gc.set_threshold(before[0], before[1], max(before[2], _FULL_COLLECTION_EVERY))
    try:
        yield
    finally:
        gc.set_threshold(*before)


def _seed_index(cell: Cell) -> Any:
    """The seed a progress line names: a procedure cell's seed index (its `seed` is the
    spec's, the same for every cell), a trials cell's seed (its index already)."""
    return getattr(cell, "index", cell.seed)


def _write(store: RunStore, cell: Cell, outcome: RunOutcome) -> None:
    """Commit one outcome to the store (complete or failed)."""
    with RunWriter(store.directory, cell.run_id, cell.stored_config(), cell.seed) as writer:
        writer.write_trials(outcome.records)
        if outcome.failed:
            writer.fail(outcome.error)
        else:
            writer.finish(outcome.summary)


@contextlib.contextmanager
def _backend(backend: str, n_jobs: int, address: str | None) -> Iterator[dict]:
    """Set up the named joblib backend (and its cluster, for Dask and Ray) for the block; yield
    the `parallel_config` arguments."""
    if backend == "sequential":
        yield {"backend": "sequential", "n_jobs": 1}
    elif backend == "loky":
        yield {"backend": "loky", "n_jobs": n_jobs}
    elif backend == "dask":
        require("dask", "backend 'dask'")
        from dask.distributed import Client, LocalCluster
        with contextlib.ExitStack() as stack:
            if address:
                stack.enter_context(Client(address))
            else:  # a local cluster of single-threaded worker processes, like loky's
                cluster = stack.enter_context(LocalCluster(
                    n_workers=n_jobs, threads_per_worker=1, processes=True,
                    dashboard_address=None))
                stack.enter_context(Client(cluster))
            yield {"backend": "dask", "n_jobs": -1}  # joblib finds the current client
    elif backend == "ray":
        require("ray", "backend 'ray'")
        import ray
        from ray.util.joblib import register_ray
        register_ray()
        started = not ray.is_initialized()
        if started:
            ray.init(address=address, num_cpus=None if address else n_jobs,
                     include_dashboard=False, log_to_driver=False)
        try:
            yield {"backend": "ray", "n_jobs": n_jobs}
        finally:
            if started:
                ray.shutdown()
    else:
        raise SpecError(f"backend {backend!r} is unknown; valid backends are {list(BACKENDS)}")


def check_backend(backend: str, n_jobs: int, address: str | None) -> None:
    """Refuse a bad backend, job count or address before anything is written; a cluster
    address is probed (a TCP connection, 3 s at most), so that a typo or a stopped scheduler
    is one line now, not a 30 s hang and a traceback after the manifests are written."""
    if backend not in BACKENDS:
        raise SpecError(f"backend {backend!r} is unknown; valid backends are {list(BACKENDS)}")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise SpecError(f"n_jobs must be an integer >= 1, got {n_jobs!r}")
    if not address:
        return
    if backend not in ("dask", "ray"):
        raise SpecError(f"--address is for the dask and ray backends; {backend} runs on this "
                        f"machine")
    scheme, _, rest = address.partition("://")
    host, _, port = (rest if rest else scheme).rpartition(":")
    if not host or not port.isdigit():
        raise SpecError(f"--address {address!r} is not scheme://host:port (e.g. "
                        f"tcp://scheduler:8786 for dask, ray://head:10001 for ray)")
    try:
        socket.create_connection((host, int(port)), timeout=3).close()
    except OSError as exc:
        raise SpecError(f"--address {address!r}: nothing answers at {host}:{port} "
                        f"({exc.strerror or type(exc).__name__}); start the scheduler or "
                        f"check the address") from None


def run_batches(batches: Sequence[Batch], *, backend: str = "loky", n_jobs: int = 2,
                address: str | None = None, resume: bool = False, keep: Any = None,
                callback: Callback | None = None, command: str = "hierarl run",
                checkpoint_seconds: float | None = 60.0) -> dict[Path, SweepResult]:
    """Compute every cell of `batches`, each batch into its own store, on one pool of workers
    (so no worker idles at the end of one batch while the next waits).

    Parameters
    ----------
    backend : "loky", "sequential", "dask" or "ray"
        Where cells execute; results are identical on each.
    n_jobs : int
        Worker processes (loky; a local Dask cluster; a local Ray instance).
    address : str, optional
        A running Dask scheduler (`tcp://host:8786`) or Ray cluster (`ray://host:10001`).
    resume : bool
        Continue in stores that already hold cells: complete ones are kept and skipped, every
        other cell (partial, failed, never started) is computed. Without it a store that holds
        finished cells of the batch is refused, so nothing finished is overwritten by accident.
    keep : callable, optional
        Cells for which `keep(cell)` is true come back with their trained run
        (`RunOutcome.trained`).
    callback : Callback, optional
        Told when the cells are counted, before and after each cell is committed.
    checkpoint_seconds : float >= 0, optional
        How often a resumable cell saves its progress (sequential and loky only); None: never.
        With `resume` a cell continues from its saved progress; without it, from zero.

    Each store is held with `writer_lock` for the whole run: a second writer is refused.
    """
    check_backend(backend, n_jobs, address)
    if checkpoint_seconds is not None:
        check_seconds(checkpoint_seconds)  # refused now, not in every worker
    callback = callback or Callback()
    with contextlib.ExitStack() as locks:
        for batch in batches:
            locks.enter_context(writer_lock(batch.out, command))
        return _run_batches(batches, backend, n_jobs, address, resume, keep, callback,
                            checkpoint_seconds)


def _run_batches(batches, backend, n_jobs, address, resume, keep, callback: Callback,
                 checkpoint_seconds: float | None) -> dict[Path, SweepResult]:
    """`run_batches` once its arguments are checked and its stores locked."""
    from joblib import parallel_config

    t0 = time.perf_counter()
    results: dict[Path, SweepResult] = {}
    todo: list[tuple[RunStore, Cell]] = []
    for batch in batches:
        cells = list(batch.cells)
        _check_unique(cells)
        store = RunStore(batch.out)
        done = {c.run_id for c in cells if store.complete(c.run_id)}
        if done and not resume:
            raise SpecError(f"{store.directory} already holds {len(done)} finished run(s) of "
                            f"this experiment; pass --resume to keep them and run the rest, "
                            f"or choose another --out")
        results[Path(batch.out)] = SweepResult(Path(batch.out), cells,
                                               skipped=[c.run_id for c in cells
                                                        if c.run_id in done])
        todo += [(store, c) for c in cells if c.run_id not in done]
        if not resume:  # a fresh start: no cell continues an earlier attempt's progress
            for c in cells:
                progress_path(store.directory, c.run_id).unlink(missing_ok=True)
    todo.sort(key=lambda job: -_cost(job[1]))  # stable: equal costs keep their order
    for batch in batches:  # every manifest before the first cell starts
        RunStore(batch.out).write_manifest(
            batch.name, [c.run_id for c in results[Path(batch.out)].runs], batch.spec,
            edit=resume)
    callback.on_start(sum(len(r.runs) for r in results.values()),
                      sum(len(r.skipped) for r in results.values()))
    if todo:
        saves = checkpoint_seconds is not None and backend in _LOCAL
        jobs = [(c, keep is not None and bool(keep(c)),
                 Progress(progress_path(s.directory, c.run_id), c.run_id,
                          seconds=checkpoint_seconds)
                 if saves and getattr(c, "resumable", False) else None) for s, c in todo]
        with _backend(backend, n_jobs, address) as config:
            with parallel_config(**config):
                for i, outcome in _outcomes(jobs, backend, n_jobs):
                    store, cell = todo[i]
                    callback.before_commit(outcome)
                    _write(store, cell, outcome)
                    if not outcome.failed:  # a failed cell is run again by --resume: from
                        # its saved progress, which a failure (a bug since fixed, a full
                        # disk) must not take with it
                        progress_path(store.directory, cell.run_id).unlink(missing_ok=True)
                    result = results[store.directory]
                    result.computed.append(outcome.run_id)
                    result.cpu_seconds += outcome.cpu_seconds
                    if outcome.failed:
                        result.failed[outcome.run_id] = outcome.error
                    callback.on_result(outcome)
    for result in results.values():
        result.wall_seconds = time.perf_counter() - t0
    return results


def _cost(cell: Cell) -> float:
    """The cell's `cost` (0 without one), refused unless it is a number >= 0."""
    cost = getattr(cell, "cost", 0.0)
    if isinstance(cost, bool) or not isinstance(cost, (int, float)) or not cost >= 0:
        raise SpecError(f"cell {cell.label!r}: cost must be a number >= 0 (a relative "
                        f"estimate of its compute), got {cost!r}")
    return float(cost)


def _task(i: int, cell: Cell, keep: bool, progress: Progress | None,
          driver: int | None) -> tuple[int, RunOutcome]:
    if driver is not None:
        _watch(driver)
    return i, execute(cell, keep, progress)


_WATCHED: int | None = None


def _watch(driver: int) -> None:
    """In a local worker process: exit as soon as the driver is gone. A driver killed with
    SIGKILL cannot tell its loky workers to stop, and they would compute (and hold memory and
    cores) for minutes for a run nobody will commit; one daemon thread per worker polls the
    driver's pid every second. Never in the driver itself (the sequential backend)."""
    global _WATCHED
    if _WATCHED == driver or os.getpid() == driver:
        return
    _WATCHED = driver

    def poll() -> None:
        while True:
            time.sleep(1.0)
            try:
                os.kill(driver, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # the pid is another user's process now: gone too
                os._exit(1)

    threading.Thread(target=poll, daemon=True, name="hierarl-driver-watch").start()


def _outcomes(jobs: list[tuple[Cell, bool, Progress | None]], backend: str,
              n_jobs: int) -> Iterator[tuple[int, RunOutcome]]:
    """(index into `jobs`, outcome) in completion order under the current `parallel_config`."""
    from joblib import Parallel, delayed

    # only local workers watch the driver: a Dask or Ray worker may be on another machine,
    # where the driver's pid means nothing
    driver = os.getpid() if backend == "loky" else None
    tasks = [delayed(_task)(i, c, k, p, driver) for i, (c, k, p) in enumerate(jobs)]
    if backend not in _WAVES:
        yield from Parallel(return_as="generator_unordered")(tasks)
        return
    for i in range(0, len(tasks), n_jobs):
        yield from Parallel(return_as="list")(tasks[i:i + n_jobs])


def _check_unique(cells: Sequence[Cell]) -> None:
    """Two cells with one id would share one file: refuse (two sweep values that validate to
    the same config can)."""
    seen: dict[str, Cell] = {}
    for c in cells:
        if c.run_id in seen:
            first = seen[c.run_id]
            raise SpecError(f"runs {first.label!r} at {getattr(first, 'point', {})} and "
                            f"{c.label!r} at {getattr(c, 'point', {})} are the same run (seed "
                            f"{c.seed}); make their sweep values differ")
        seen[c.run_id] = c
