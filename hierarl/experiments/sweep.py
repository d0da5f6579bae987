"""Sweeps: every run of an experiment spec, in parallel, into a run store that loses nothing.

`run_sweep` expands a spec into its runs (`spec.expand`), writes the store's manifest before the
first run starts, and hands the runs that are not yet complete to joblib:
`Parallel(return_as="generator_unordered")` under `parallel_config(backend=...)`, so the same
code runs serially, on local processes (loky), on a Dask cluster or on Ray. Each worker computes
one whole run and returns its records; the driver writes each run to the store the moment it
arrives. Workers never touch the store, so a remote worker needs no shared filesystem, and one
process owns every file.

Why results do not depend on the backend: a run's numbers depend only on its `RunConfig`, whose
seed words are `[spec seed, seed index]` (see `ExperimentSpec`), never on which worker ran it or
in what order it finished.

Why a killed sweep loses no finished run: a run is committed by the store's rename once its
footer is on disk; `resume=True` skips every committed run and reruns the rest (partial, failed,
pending). A run that raises is recorded as failed, with its error and the trials it finished,
and the sweep goes on.
"""

from __future__ import annotations

import contextlib
import pickle
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Literal, Mapping, Sequence

from hierarl.activities import Maximize, Minimize
from hierarl.errors import SpecError
from hierarl.extras import require
from hierarl.experiments.rundir import writer_lock
from hierarl.experiments.spec import ExperimentSpec, RunConfig, expand
from hierarl.experiments.store import RunStore, RunWriter
from hierarl.experiments.trials import TrialRun

__all__ = ["BACKENDS", "Backend", "RunOutcome", "SweepResult", "execute_run", "run_sweep",
           "run_sweeps"]

Backend = Literal["loky", "sequential", "dask", "ray"]
BACKENDS: tuple[str, ...] = ("loky", "sequential", "dask", "ray")

# Ray's joblib backend cannot yield results as they come (joblib accepts only
# return_as="list" for it), so Ray runs go in waves of one run per worker, each wave written
# when it ends: the same results, a finished run waits at most for its wave before it is saved.
_WAVES = {"ray"}


@dataclass(frozen=True)
class RunOutcome:
    """What a worker sends back for one run: its records, and its summary or its error."""

    run_id: str
    label: str
    records: list[dict]
    summary: dict | None
    error: str | None = None
    wall_seconds: float = 0.0
    trained: bytes | None = field(default=None, repr=False)
    seed: Any = None  # the config's seed, for a progress line that names the run

    @property
    def failed(self) -> bool:
        return self.error is not None


@dataclass
class SweepResult:
    """What a sweep did: which runs it computed, skipped (already complete) and saw fail."""

    out: Path
    runs: list[RunConfig]
    computed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    wall_seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.failed


def execute_run(config: RunConfig, keep: bool = False) -> RunOutcome:
    """Run one config to the end (in a worker); any exception becomes a failed outcome that
    keeps the trials finished before it, so one bad run never stops a sweep. With `keep`, the
    trained run comes back too (pickled), for what only a trained agent can show (its
    policy, its tree)."""
    t0 = time.perf_counter()
    run = None
    try:
        world, agent, kwargs = config.build()
        run = TrialRun(world, agent, **kwargs)
        change = config.change
        while not run.done:
            if change is not None and len(run.records) == change.at:
                _apply_change(run, config)
            record = run.step()
            if change is not None:
                record["phase"] = "before" if record["trial"] < change.at else "after"
        summary = run.result().summary(config.block)
        return RunOutcome(config.run_id, config.label, run.records, summary,
                          wall_seconds=time.perf_counter() - t0, seed=config.seed,
                          trained=pickle.dumps(run, pickle.HIGHEST_PROTOCOL) if keep else None)
    except Exception as exc:  # noqa: BLE001 -- recorded with its traceback, never swallowed
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        error = f"{type(exc).__name__}: {exc}\n" + "".join(tb[-3:])
        return RunOutcome(config.run_id, config.label, run.records if run else [], None,
                          error=error, wall_seconds=time.perf_counter() - t0, seed=config.seed)


def _apply_change(run: TrialRun, config: RunConfig) -> None:
    """Retarget `run` to the config's changed task (see `ChangeSpec`)."""
    change = config.change
    world = change.world.build() if change.world is not None else run.world
    goal = None
    if change.goal is not None:
        goal = {k: {"max": Maximize, "min": Minimize}.get(v, v) for k, v in change.goal.items()}
    run.retarget(world, goal)


def _write(store: RunStore, config: RunConfig, outcome: RunOutcome) -> None:
    """Commit one outcome to the store (complete or failed)."""
    with RunWriter(store.directory, config.run_id, config.stored_config(),
                   config.seed) as writer:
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
        if address:
            raise SpecError("--address is for the dask and ray backends; loky runs on this "
                            "machine")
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


def run_sweep(spec: ExperimentSpec, out: "str | Path", *, backend: str = "loky",
              n_jobs: int = 2, address: str | None = None, resume: bool = False,
              on_start: Callable[[int, int], None] | None = None,
              on_result: Callable[[RunOutcome], None] | None = None) -> SweepResult:
    """Run every run of `spec` into the store at `out`.

    Parameters
    ----------
    backend : "loky", "sequential", "dask" or "ray"
        Where runs execute; results are identical on each.
    n_jobs : int
        Worker processes (loky; a local Dask cluster; a local Ray instance).
    address : str, optional
        A running Dask scheduler (`tcp://host:8786`) or Ray cluster (`ray://host:10001`).
    resume : bool
        Continue a sweep already in `out`: complete runs are kept and skipped, every other run
        (partial, failed, never started) is computed. Without it a store that holds finished
        runs is refused, so nothing finished is overwritten by accident.
    on_start, on_result : callables, optional
        `on_start(total, already_complete)` once before running; `on_result(outcome)` as each
        run arrives (after it is committed): progress bars.
    """
    return run_sweeps({Path(out): spec}, backend=backend, n_jobs=n_jobs, address=address,
                      resume=resume, on_start=on_start, on_result=on_result)[Path(out)]


def run_sweeps(sweeps: "Mapping[Path, ExperimentSpec]", *, backend: str = "loky",
               n_jobs: int = 2, address: str | None = None, resume: bool = False,
               keep: Callable[[RunConfig], bool] | None = None,
               on_start: Callable[[int, int], None] | None = None,
               on_result: Callable[[RunOutcome], None] | None = None,
               before_commit: Callable[[RunOutcome], None] | None = None
               ) -> dict[Path, SweepResult]:
    """`run_sweep` for several specs, each into its own store, on one pool of workers (so no
    worker idles at the end of one sweep while the next waits). Runs for which `keep(config)`
    is true come back with their trained agent (`RunOutcome.trained`, a pickled `TrialRun`).

    `before_commit(outcome)` is called before a run is committed to its store: whatever it
    writes from the outcome (a comparison's policy file) exists once the run counts as
    complete, so a kill in between leaves the run to be recomputed, not the file missing.
    Each store is held with `writer_lock` for the whole sweep: a second writer is refused.
    """
    if backend not in BACKENDS:
        raise SpecError(f"backend {backend!r} is unknown; valid backends are {list(BACKENDS)}")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise SpecError(f"n_jobs must be an integer >= 1, got {n_jobs!r}")
    with contextlib.ExitStack() as locks:
        for out in sweeps:
            locks.enter_context(writer_lock(out, "hierarl run"))
        return _run_sweeps(sweeps, backend, n_jobs, address, resume, keep, on_start,
                           on_result, before_commit)


def _run_sweeps(sweeps, backend, n_jobs, address, resume, keep, on_start, on_result,
                before_commit) -> dict[Path, SweepResult]:
    """`run_sweeps` once its arguments are checked and its stores locked."""
    from joblib import parallel_config

    t0 = time.perf_counter()
    results: dict[Path, SweepResult] = {}
    todo: list[tuple[RunStore, RunConfig]] = []
    for out, spec in sweeps.items():
        runs = expand(spec)
        _check_unique(runs)
        store = RunStore(out)
        done = {c.run_id for c in runs if store.complete(c.run_id)}
        if done and not resume:
            raise SpecError(f"{store.directory} already holds {len(done)} finished run(s) of "
                            f"this sweep; pass --resume to keep them and run the rest, or "
                            f"choose another --out")
        results[Path(out)] = SweepResult(Path(out), runs,
                                         skipped=[c.run_id for c in runs if c.run_id in done])
        todo += [(store, c) for c in runs if c.run_id not in done]
    for out, spec in sweeps.items():  # every manifest before the first run starts
        RunStore(out).write_manifest(spec.name, [c.run_id for c in results[Path(out)].runs],
                                     spec.model_dump(mode="json"))
    if on_start is not None:
        on_start(sum(len(r.runs) for r in results.values()),
                 sum(len(r.skipped) for r in results.values()))
    if todo:
        jobs = [(c, keep is not None and keep(c)) for _, c in todo]
        with _backend(backend, n_jobs, address) as config:
            with parallel_config(**config):
                for i, outcome in _outcomes(jobs, backend, n_jobs):
                    store, run = todo[i]
                    if before_commit is not None:
                        before_commit(outcome)
                    _write(store, run, outcome)
                    result = results[store.directory]
                    result.computed.append(outcome.run_id)
                    if outcome.failed:
                        result.failed[outcome.run_id] = outcome.error
                    if on_result is not None:
                        on_result(outcome)
    for result in results.values():
        result.wall_seconds = time.perf_counter() - t0
    return results


def _task(i: int, config: RunConfig, keep: bool) -> tuple[int, RunOutcome]:
    return i, execute_run(config, keep)


def _outcomes(jobs: list[tuple[RunConfig, bool]], backend: str,
              n_jobs: int) -> Iterator[tuple[int, RunOutcome]]:
    """(index into `jobs`, outcome) in completion order under the current `parallel_config`."""
    from joblib import Parallel, delayed

    tasks = [delayed(_task)(i, c, k) for i, (c, k) in enumerate(jobs)]
    if backend not in _WAVES:
        yield from Parallel(return_as="generator_unordered")(tasks)
        return
    for i in range(0, len(tasks), n_jobs):
        yield from Parallel(return_as="list")(tasks[i:i + n_jobs])


def _check_unique(runs: Sequence[RunConfig]) -> None:
    """Two runs with one id would share one file: refuse (two agents with one label cannot
    happen; two sweep values that validate to the same config can)."""
    seen: dict[str, RunConfig] = {}
    for c in runs:
        if c.run_id in seen:
            raise SpecError(f"runs {seen[c.run_id].label!r} at {seen[c.run_id].point} and "
                            f"{c.label!r} at {c.point} are the same run (seed {c.seed}); make "
                            f"their sweep values differ")
        seen[c.run_id] = c
