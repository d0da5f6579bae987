"""The `hierarl` command line: run trials, show hierarchies.

User-facing output (progress, tables, errors) goes to stderr through rich; `--json` puts the
machine-readable summary on stdout. Every error a user can cause (an unknown world, agent, spec
or flag, a malformed hierarchy) is one line naming what is wrong and what would be valid, with
exit code 2 and no traceback.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Callable, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table as RichTable

from hierarl.errors import HierarlError, SpecError

if TYPE_CHECKING:
    from hierarl.experiments.callbacks import Checkpoint
    from hierarl.experiments.results import Quality
    from hierarl.experiments.trials import TrialRun

__all__ = ["app", "main"]

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Hierarchical activity learning and planning (after Utgoff & Cohen 1998).")
# on a terminal, its width; in a log or a pipe, wide enough that tables do not fold. Markup is
# off by default: what is printed holds paths, labels and messages users wrote ("[/]" is text);
# the two styled prints (an error, a failed run) turn it on and escape what they quote
_err = Console(stderr=True, width=None if sys.stderr.isatty() else 160, markup=False)

# help texts name examples, not the registries' contents: listing them would import every
# domain (and scikit-learn) before `--help` could print; an unknown name lists the valid ones
_WORLD_HELP = ("A registered world: gripper, navigation, rod, arm, advection, ... or a "
               "third-party domain's (an unknown name lists them all).")


_QUIET_HELP = ("No progress (a bar on a terminal, otherwise a line per finished run or 10 % of "
               "trials); errors still print.")


class BackendName(str, Enum):
    loky = "loky"
    sequential = "sequential"
    dask = "dask"
    ray = "ray"


# the options of every command that runs an experiment, declared once so that each means the
# same and has the same default wherever it appears
_Backend = Annotated[BackendName, typer.Option(help="Where runs execute: loky (local processes), "
                                               "sequential, dask or ray.")]
_Address = Annotated[Optional[str], typer.Option(help="A running Dask scheduler or Ray cluster; "
                                                 "without it dask and ray start a local one.")]
_Jobs = Annotated[int, typer.Option("--jobs", "-j", min=1, help="Worker processes.")]
_Seeds = Annotated[Optional[int], typer.Option(min=1, help="Seeds per configuration (overrides "
                                               "the spec's `seeds`).")]
_Resume = Annotated[bool, typer.Option(help="Keep the finished runs in OUT and run the rest.")]
_Set = Annotated[list[str], typer.Option("--set", help="Override a spec field: --set "
                                         "agents.q.spec.alpha=0.1 (repeatable).")]
_Quiet = Annotated[bool, typer.Option("--quiet", "-q", help=_QUIET_HELP)]


def _overrides(set_: list[str], seeds: int | None) -> list[str]:
    """The `--set` overrides with `--seeds` as one more."""
    return list(set_) + ([f"seeds={seeds}"] if seeds is not None else [])


class ExecutorName(str, Enum):
    persistent = "persistent"
    stepwise = "stepwise"


def _fail(message: str) -> None:
    """The one line of a refusal, exit 2; the message is text (a label, a path, an install
    hint such as hierarl[ray]), never markup."""
    _err.print(f"[bold red]error:[/] {escape(message)}", markup=True, highlight=False,
               soft_wrap=True)  # one line however long: a log reader greps it whole
    raise typer.Exit(2)


@app.command()
def trials(
    world: str = typer.Argument(..., help=f"The world to run on. {_WORLD_HELP}"),
    agent: str = typer.Option("obtain", help="A registered hierarchy (obtain, fetch, reach, "
                              "...), planner:declared|model|learned, flat, sarsa, sb3:DQN|PPO, "
                              "... (an unknown name lists them all), or your hierarchy: "
                              "'package.module:function' or 'file.py:function' (called with "
                              "the world, returning the root Activity). Any kind a spec file "
                              "names runs here; one that does not support the world is "
                              "refused before the first trial."),
    trials: int = typer.Option(2000, min=1, help="Number of learning trials."),
    seed: int = typer.Option(0, min=0, help="The one seed every random choice derives from."),
    out: Path = typer.Option(Path("runs/obtain"), help="Output directory."),
    spec: str = typer.Option("default", help="A hierarchy's named QSpec: default (the best "
                             "measured) or utgoff-cohen-1998 (the paper's), ... (an unknown "
                             "name lists them all)."),
    executor: ExecutorName = typer.Option("persistent", help="A hierarchy's control: "
                                          "persistent, the paper's final; stepwise, its first."),
    block: int = typer.Option(50, min=1, help="Trials per block of the efficiency curve."),
    max_steps: int = typer.Option(1000, min=1, help="Primitive-step cap per trial."),
    resume: bool = typer.Option(False, help="Continue an interrupted run in OUT from its last "
                                "checkpoint instead of starting afresh."),
    checkpoint_every: int = typer.Option(100, min=1, help="Trials between checkpoints."),
    checkpoint_seconds: float = typer.Option(30.0, min=0, help="Also checkpoint whenever "
                                             "this many seconds have passed since the last "
                                             "checkpoint (0: by trial count only)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    quiet: _Quiet = False,
) -> None:
    """Run learning trials and write trials.jsonl, summary.json and the efficiency curve.
    Progress: a bar on a terminal; in a log, one line every 10 % of the trials."""
    from hierarl.activities import PRESETS
    from hierarl.domains import make_world
    from hierarl.domains.registry import did_you_mean
    from hierarl.experiments.rundir import writer_lock
    from hierarl.experiments.spec import agent_spec
    from hierarl.experiments.callbacks import Checkpoint
    from hierarl.experiments.trials import TrialRun

    held = contextlib.ExitStack()  # the directory's writer lock, released on every exit
    try:
        checkpoint = out / "checkpoint.pkl"
        if resume and checkpoint.exists():
            held.enter_context(writer_lock(out, "hierarl trials"))  # before the read
            run = TrialRun.load(checkpoint)
            _same_run(run, checkpoint, world=world, trials=trials, seed=seed,
                      max_steps=max_steps,
                      label=f"{agent} ({spec})" if "spec_name" in run.config else agent)
            _err.print(f"resuming {out} at trial {len(run.records)} of {run.trials}")
        else:
            if resume and (out / "summary.json").exists() and (out / "trials.jsonl").exists():
                _err.print(f"{out} holds a finished run (trials.jsonl, summary.json) and no "
                           f"checkpoint: nothing to resume; drop --resume to run it again")
                return
            if resume:
                _err.print(f"no checkpoint in {out}; starting afresh")
            if spec not in PRESETS:
                raise SpecError(f"--spec {spec!r} is unknown; valid specs are "
                                f"{sorted(PRESETS)}{did_you_mean(spec, PRESETS)}")
            w = make_world(world)
            entry = agent_spec(agent, preset=spec, executor=executor.value)
            if entry.kind == "hierarchy":
                config = {"spec_name": spec, "label": f"{agent} ({spec})"}
            elif spec != "default" or executor.value != "persistent":
                raise SpecError(f"--spec and --executor configure a hierarchy; agent "
                                f"{agent!r} is a {entry.kind} with settings of its own")
            else:
                config = {"label": agent}
            # built (and refused, for a world the agent does not support) before anything
            # is written to OUT
            run = TrialRun(w, entry.factory(), trials, seed, max_steps=max_steps, config=config)
            held.enter_context(writer_lock(out, "hierarl trials"))
        _run_with_progress(run, out, Checkpoint(checkpoint, checkpoint_every,
                                                 seconds=checkpoint_seconds or None), quiet)
        result = run.result()
        result.write(out, block=block)
        checkpoint.unlink(missing_ok=True)
    except HierarlError as exc:
        _fail(str(exc))
    finally:
        held.close()
    from hierarl.experiments.results import quality_of

    summary = result.summary(block)
    _print_blocks(summary, result.records, quality_of(run.world))
    _err.print(f"wrote {out}/trials.jsonl, summary.json, efficiency.svg, efficiency.png")
    if as_json:
        typer.echo(json.dumps(summary, sort_keys=True))


def _same_run(run: TrialRun, checkpoint: Path, **flags: object) -> None:
    """Refuse to resume a checkpoint with flags that describe another run: resuming it would
    silently ignore them (`--trials 300` on a run of 2000)."""
    recorded = {"world": run.world.name, "trials": run.trials, "seed": run.seed,
                "max_steps": run.agent.max_steps, "label": run.config.get("label")}
    differ = [f"{name} {flags[name]!r} (the checkpoint's: {recorded[name]!r})"
              for name in flags if recorded[name] != flags[name]]
    if differ:
        raise SpecError(f"{checkpoint} is a run with other settings: " + "; ".join(differ)
                        + "; repeat the command that started it with --resume, or drop "
                          "--resume to start afresh")


def _run_with_progress(run: TrialRun, out: Path, checkpoint: "Checkpoint",
                       quiet: bool = False) -> None:
    """Run `run` to its end with `checkpoint` and the trials' progress (`_Progress`: every
    10 % of them off a terminal) with the mean efficiency of the last 50."""
    from hierarl.experiments.callbacks import Callback, CallbackList

    class _Lines(Callback):
        window: list[float] = []

        def on_run_start(self, run: TrialRun) -> None:
            progress.start(run.trials, len(run.records), status="eff -")

        def on_trial(self, run: TrialRun, record: dict) -> None:
            if record["efficiency"] is not None:  # None: a world without a step oracle
                self.window = (self.window + [record["efficiency"]])[-50:]
            eff = (f"eff {sum(self.window) / len(self.window):.2f}" if self.window
                   else "eff -")
            progress.advance(eff, status=eff)

    out.mkdir(parents=True, exist_ok=True)
    with _Progress("trials", quiet, fraction=0.1) as progress:
        run.run(CallbackList([_Lines(), checkpoint]))


def _duration(seconds: float) -> str:
    """A duration as a log reader reads it: 45s, 1m12s, 2h05m."""
    seconds = max(0, int(round(seconds)))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


class _Progress:
    """The progress of a long command, whatever stderr is.

    On a terminal, a rich bar (done/total, a status text, time left). Off a terminal -- a log,
    CI, a pipe, where a bar prints nothing until the end -- one plain line per finished item,
    or, with `fraction`, one each time another `fraction` of the total is done (and at the end),
    so a log shows the command is alive and when it will finish: count done/total, what
    finished, elapsed time and an ETA (from this session's rate, so resumed items do not make
    it optimistic). With `quiet`, nothing; `note(..., problem=True)` still prints (errors)."""

    def __init__(self, noun: str, quiet: bool = False, fraction: float | None = None):
        self.noun, self.quiet, self.fraction = noun, quiet, fraction
        self.total: int | None = None
        self.done = self.first = 0
        self._t0 = time.monotonic()
        self._bar: Progress | None = None
        self._task = None

    def __enter__(self) -> "_Progress":
        if not self.quiet and _err.is_terminal:
            self._bar = Progress(TextColumn(escape(self.noun)), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[status]}"), TimeRemainingColumn(),
                                 console=_err)
            self._bar.__enter__()
            self._task = self._bar.add_task(self.noun, total=None, status="")
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)

    def start(self, total: int, done: int = 0, status: str = "") -> None:
        """`total` items, `done` of them already finished (a resumed run)."""
        self.total, self.done, self.first = total, done, done
        self._t0 = time.monotonic()
        if self._bar is not None:
            self._bar.update(self._task, total=total, completed=done, status=escape(status))

    def advance(self, detail: str = "", verb: str = "done", status: str | None = None) -> None:
        """One more item finished: `detail` names it in the plain line (printed literally),
        `verb` says how it ended, `status` replaces the bar's status text."""
        self.done += 1
        if self._bar is not None:
            self._bar.update(self._task, advance=1,
                             **({"status": escape(status)} if status is not None else {}))
        elif not self.quiet and self._due():
            _err.print(self.line(detail, verb), markup=False, highlight=False, soft_wrap=True)

    def _due(self) -> bool:
        if self.fraction is None or not self.total or self.done >= self.total:
            return True
        step = max(1, math.ceil(self.total * self.fraction))
        return self.done % step == 0

    def line(self, detail: str = "", verb: str = "done") -> str:
        """The plain progress line, e.g. "run 7/42 done (q, seed 3) 1m12s elapsed, ETA 6m30s"."""
        elapsed = time.monotonic() - self._t0
        ran = self.done - self.first
        total = self.total if self.total is not None else self.done
        eta = _duration(elapsed / ran * (total - self.done)) if ran else "unknown"
        what = f" ({detail})" if detail else ""
        return (f"{self.noun} {self.done}/{total} {verb}{what} {_duration(elapsed)} elapsed, "
                f"ETA {eta}")

    def note(self, text: str, problem: bool = False) -> None:
        """A line of its own (rich markup allowed; escape what a user wrote): above the bar on a
        terminal, suppressed by --quiet unless it is a `problem`."""
        if self.quiet and not problem:
            return
        (self._bar.console if self._bar is not None else _err).print(
            text, markup=True, highlight=False, soft_wrap=True)


def _print_blocks(summary: dict, records: list[dict], quality: "Quality") -> None:
    """The block means of the world's quality (efficiency, or its trial measure)."""
    from hierarl.experiments.trials import block_means

    b = summary["block"]
    blocks = block_means([quality.of(r) for r in records], b)
    table = RichTable(title=f"mean {quality.noun} per block of {b}")
    table.add_column("trials", justify="right")
    table.add_column(quality.noun, justify="right")
    for i, mean in enumerate(blocks):
        table.add_row(f"{i * b + 1}-{min((i + 1) * b, summary['trials'])}", f"{mean:.3f}")
    _err.print(table)
    tail = blocks[-summary["last_blocks"]:] if summary["last_blocks"] else blocks[-10:]
    _err.print(f"last {len(tail)} blocks: {sum(tail) / len(tail):.3f}   "
               f"successes: {summary['successes']}/{summary['trials']}   "
               f"{summary['primitive_steps']:,} steps in {summary['wall_seconds']:.1f} s "
               f"({summary['steps_per_second']:,.0f}/s)")


@app.command()
def show(
    name: str = typer.Argument(..., help="A named hierarchy (obtain), or yours: "
                               "'package.module:function' or 'file.py:function'."),
    world: str = typer.Option("gripper", help=f"The world it is declared over. {_WORLD_HELP}"),
) -> None:
    """Print an activity hierarchy as a tree with each activity's goal."""
    from hierarl.activities import HierarchicalQ, Hierarchy
    from hierarl.domains import make_world
    from hierarl.experiments.agents import hierarchy_builder
    from hierarl.experiments.spec import agent_spec

    try:
        w = make_world(world)
        if agent_spec(name).kind != "hierarchy":
            _fail(f"{name!r} is not an activity hierarchy; `hierarl plan` explains a planner")
        hierarchy = Hierarchy(HierarchicalQ(hierarchy_builder(name)).build_root(w), w)
    except HierarlError as exc:
        _fail(str(exc))
    typer.echo(hierarchy.render_text())


class TableSource(str, Enum):
    declared = "declared"
    model = "model"


def _parse_goal(items: list[str]) -> dict[str, float]:
    goal = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            goal[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not name.strip():
            raise typer.BadParameter(f"{item!r} is not VARIABLE=NUMBER (e.g. block_elevation=10)",
                                     param_hint="--goal")
    return goal


@app.command()
def plan(
    world: str = typer.Argument(..., help=f"The world to plan in. {_WORLD_HELP}"),
    seed: int = typer.Option(0, min=0, help="Draws the start state from the world's start "
                             "distribution."),
    goal: list[str] = typer.Option([], help="VARIABLE=NUMBER, repeatable; overrides the "
                                   "world's default goal."),
    table: TableSource = typer.Option("declared", help="Where the difference table comes from."),
    as_json: bool = typer.Option(False, "--json", help="Print the plan as JSON on stdout."),
) -> None:
    """Print an explained means-ends plan: which difference each step reduces, and why."""
    import numpy as np

    from hierarl.domains import declared_table, make_world
    from hierarl.planner import DifferenceTable, MeansEnds

    try:
        w = make_world(world)
        start = w.reset(np.random.default_rng(seed))
        target = {**(w.default_goal or {}), **_parse_goal(goal)}
        source = declared_table(w) if table is TableSource.declared else DifferenceTable.from_model(w)
        result = MeansEnds(source).plan(start, target)
    except HierarlError as exc:
        _fail(str(exc))
    _err.print(f"start {w.space.as_dict(start)}\ngoal {target}\n"
               f"{len(result)} steps; minimum {w.min_steps(start, target)}", highlight=False)
    typer.echo(json.dumps(result.to_dict()) if as_json else result.explain())


EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
"""The published specs (the repository's experiments/ folder: their one copy, beside the
README that reports what they measure)."""


def _published(name: str) -> Path:
    """The published spec NAME names (`experiments/NAME.toml`, `-` read as `_`); `SpecError`
    with the published names, or naming the file when the folder is absent (an installed
    package without the repository)."""
    from hierarl.domains.registry import did_you_mean

    path = EXPERIMENTS / f"{name.replace('-', '_')}.toml"
    if path.is_file():
        return path
    if not EXPERIMENTS.is_dir():
        raise SpecError(f"reproduce {name}: {path} is not here (the published specs are in "
                        f"the repository's experiments/ folder); run one with `hierarl run "
                        f"FILE.toml`")
    names = {p.stem.replace("_", "-"): p for p in EXPERIMENTS.glob("*.toml")
             if not p.name.startswith("compare_")}
    raise SpecError(f"reproduce {name!r}: no published spec {path.name}; published are "
                    f"{sorted(names)}{did_you_mean(name, names)}")


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def reproduce(
    ctx: typer.Context,
    name: str = typer.Argument(..., help="A published spec: utgoff-cohen-1998, goal-change, "
                               "peterson-2001, ... (experiments/NAME.toml, - for _)."),
) -> None:
    """`hierarl run experiments/NAME.toml`: measure a published result; every option of
    `hierarl run` applies (--seeds, --jobs, --out, --resume, --set, --json, ...)."""
    try:
        path = _published(name)
    except HierarlError as exc:
        _fail(str(exc))
    typer.main.get_command(app).main(["run", str(path), *ctx.args], prog_name="hierarl")


def _table(title: str, columns: tuple[str, ...]) -> RichTable:
    table = RichTable(title=title)
    for i, col in enumerate(columns):
        table.add_column(col, justify="left" if i == 0 else "right")
    return table


@app.command()
def run(
    spec: Path = typer.Argument(..., help="An experiment spec (TOML); `hierarl schema` "
                                "prints its fields."),
    seeds: _Seeds = None,
    backend: _Backend = BackendName.loky,
    address: _Address = None,
    jobs: _Jobs = 2,
    resume: _Resume = False,
    out: Optional[Path] = typer.Option(None, help="The run store (default runs/<spec name>)."),
    set_: _Set = [],
    block: Optional[int] = typer.Option(None, min=1, help="Trials per block in the table "
                                        "(default: the spec's `block`)."),
    checkpoint_seconds: float = typer.Option(
        60.0, min=0.0, help="How often a long run (a flow-control learner) saves its progress "
        "to OUT/progress, so that --resume continues it from there instead of from zero "
        "(local backends)."),
    as_json: bool = typer.Option(False, "--json", help="Print the results table as JSON on "
                                 "stdout."),
    quiet: _Quiet = False,
) -> None:
    """Run every cell of an experiment spec (any procedure: trials, curricula, transfer, ...)
    into a resumable run store, then print its summary and write it beside the runs
    (summary.md, summary.html, summary.json). Exits 1 if any run failed."""
    from hierarl.experiments.procedures import load_experiment, run_experiment, write_summary

    try:
        experiment = load_experiment(spec, _overrides(set_, seeds))
        if block is not None and experiment.procedure != "trials":
            raise SpecError(f"--block re-blocks the curves of a trials experiment; "
                            f"{spec} is a {experiment.procedure!r} experiment")
        out = out or Path("runs") / _slug(experiment.name)
        with _run_progress(quiet) as callback:
            result = run_experiment(experiment, out, backend=backend.value, n_jobs=jobs,
                                    address=address, resume=resume, callback=callback,
                                    checkpoint_seconds=checkpoint_seconds)
        summary = write_summary(experiment, out,
                                **({"block": block} if block is not None else {}))
    except HierarlError as exc:
        _fail(str(exc))
    summary.document.print(_err)
    _err.print(f"{len(result.computed)} run(s) computed, {len(result.skipped)} kept, "
               f"{len(result.failed)} failed, in {result.wall_seconds:.1f} s "
               f"({backend.value}, {jobs} job(s)); summary in {out}", highlight=False)
    if as_json:
        typer.echo(json.dumps({"out": str(out), "computed": len(result.computed),
                               "skipped": len(result.skipped), "failed": result.failed,
                               "wall_seconds": result.wall_seconds, **summary.data},
                              default=str))
    if not result.ok:
        raise typer.Exit(1)


@contextlib.contextmanager
def _run_progress(quiet: bool = False, expected: Callable[[str], bool] | None = None):
    """The progress of an experiment's runs (`_Progress`, one line per finished run off a
    terminal), as the engine's `Callback`. A failed run prints its error (even with --quiet)
    unless `expected(error)` says the failure is a result of the run's specification (a
    diverging variant), which the caller reports among the results."""
    from hierarl.experiments.callbacks import Callback

    class _Lines(Callback):
        failed = 0

        def on_start(self, total: int, complete: int) -> None:
            progress.start(total, complete, status="0 failed")
            if complete:
                progress.note(f"resuming: {complete} of {total} runs already complete")

        def on_result(self, outcome) -> None:
            result = outcome.failed and expected is not None and expected(outcome.error)
            self.failed += outcome.failed and not result
            seed = f", seed {outcome.seed}" if outcome.seed is not None else ""
            verb = ("diverged" if result else "failed") if outcome.failed else "done"
            if result:
                verb += f" after {len(outcome.records)} trials"
            progress.advance(f"{outcome.label}{seed}", verb, status=f"{self.failed} failed")
            if outcome.failed and not result:
                progress.note(f"[red]run {escape(outcome.run_id)} ({escape(outcome.label)}) "
                              f"failed:[/] {escape(outcome.error.splitlines()[0])}",
                              problem=True)

    with _Progress("run", quiet) as progress:
        yield _Lines()


def _slug(name: str) -> str:
    """A spec name as a directory name."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name.strip()) or "sweep"


@app.command()
def status(
    store: Path = typer.Argument(..., help="A run store written by `hierarl run`, or a "
                                 "comparison's run directory (one table per part)."),
    as_json: bool = typer.Option(False, "--json", help="Print the table as JSON on stdout."),
) -> None:
    """Complete, partial, failed and pending runs per configuration, with each failed
    configuration's last error; then one line each for missing, partial, foreign, damaged and
    unverified run files."""
    from hierarl.experiments.results import store_problems, store_status
    from hierarl.experiments.store import RunStore

    if not store.is_dir():
        _fail(f"{store} is not a directory; give the --out directory of `hierarl run`")
    # a comparison directory holds one store per part, each with its manifest
    parts = [store] if (store / "manifest.json").exists() else sorted(
        p for p in store.iterdir() if (p / "manifest.json").exists())
    try:
        tables = {str(p): store_status(RunStore(p)) for p in parts or [store]}
        problems = {str(p): store_problems(RunStore(p)) for p in parts or [store]}
    except HierarlError as exc:
        _fail(str(exc))
    if not any(tables.values()):
        _fail(f"{store} holds no runs and no manifest")
    for where, rows in tables.items():
        table = _table(f"runs in {where}", ("configuration", "complete", "partial", "failed",
                                            "corrupt", "pending", "last error"))
        for r in rows:
            table.add_row(r["configuration"], *(str(r[k]) for k in (
                "complete", "partial", "failed", "corrupt", "pending")), r["last_error"] or "")
        _err.print(table)
        for line in problems[where]:  # file names are the store's, not markup
            _err.print(line, markup=False, highlight=False, soft_wrap=True)
    if as_json:
        typer.echo(json.dumps(tables[str(store)] if parts == [store] else tables))


@app.command()
def compare(
    spec: Optional[Path] = typer.Argument(None, help="A comparison spec (TOML); without it "
                                          "the built-in gripper comparison."),
    out: Path = typer.Option(Path("reports/gripper"), help="The comparison's directory: its "
                             "runs (one store per part, comparison.json) and its report, "
                             "report.html with report.md beside it."),
    backend: _Backend = BackendName.loky,
    address: _Address = None,
    jobs: _Jobs = 2,
    seeds: _Seeds = None,
    resume: _Resume = False,
    set_: _Set = [],
    quiet: _Quiet = False,
) -> None:
    """Run learners and planners on the same world, goals, start states and seeds, then
    write a self-contained HTML report and a Markdown summary into OUT (rebuild them with
    `hierarl report OUT`), and print the verdict: the report's main table and its findings."""
    from hierarl.experiments.compare import builtin_spec, load_comparison, run_comparison
    from hierarl.experiments.report import diverged, read_comparison, write_report

    try:
        overrides = _overrides(set_, seeds)
        comparison = (builtin_spec(overrides) if spec is None
                      else load_comparison(spec, overrides))
        with _run_progress(quiet, expected=diverged) as callback:
            description = run_comparison(comparison, out, backend=backend.value, n_jobs=jobs,
                                         address=address, resume=resume, callback=callback)
        read = read_comparison(out)  # one reading of the runs for the page and the verdict
        html, md = write_report(read, out / "report.html")
        _print_verdict(read)
    except HierarlError as exc:
        _fail(str(exc))
    timing = description["timing"]
    errors = [e for part in description["failed"].values() for e in part.values()]
    gone = sum(diverged(e) for e in errors)
    _err.print(f"{timing['computed']} run(s) computed, {timing['kept']} kept, {gone} diverged "
               f"(results of their variants, above), {len(errors) - gone} failed (recorded in "
               f"their stores) in {timing['wall_seconds']:.0f} s wall, "
               f"{timing['cpu_seconds'] / 60:.1f} CPU-minutes (the computed runs' sum)",
               highlight=False)
    _err.print(f"wrote {html} and {md}; runs in {out}", highlight=False)


def _print_verdict(c) -> None:
    """The answer of a comparison where its user is looking: the report's main table (the same
    rows, `report.main_rows`, so the terminal never disagrees with the page) and the report's
    findings (`report.findings`). A rich table on a terminal; plain aligned text in a log,
    where a boxed table is noise."""
    from hierarl.experiments.report import findings, main_rows

    rows = main_rows(c)
    q = c.quality
    title = f"{c.name}: final {q.noun} and learning cost (main runs)"
    columns = ("agent", "seeds", "final mean", "final IQM [95% CI]",
               f"learning cost (steps until {q.bound} for good)")
    cells = [(r.key, str(r.seeds), f"{r.final_mean:.3f}", r.final_text, r.learning_cost_text)
             for r in rows]
    if _err.is_terminal:
        table = _table(title, columns)  # the console prints no markup: labels are text
        for row in cells:
            table.add_row(*row)
        _err.print(table)
    else:
        widths = [max(len(x) for x in col) for col in zip(columns, *cells)]
        lines = [title] + ["  ".join(x.ljust(w) if i == 0 else x.rjust(w)
                                     for i, (x, w) in enumerate(zip(row, widths)))
                           for row in (columns, *cells)]
        _err.print("\n".join(lines), markup=False, highlight=False, soft_wrap=True)
    _err.print("findings:", markup=False, highlight=False)
    for finding in findings(c, rows):
        _err.print(f"- {finding.text}", markup=False, highlight=False, soft_wrap=True)


@app.command()
def report(
    runs: Path = typer.Argument(..., help="A comparison's directory (`hierarl compare "
                                "--out`) or the run store of any `hierarl run` experiment."),
    out: Optional[Path] = typer.Option(None, help="Where to write the report (default: "
                                       "RUNS itself): report.html and report.md for a "
                                       "comparison, summary.html, .md and .json for a store."),
) -> None:
    """Rebuild a report from saved runs without rerunning anything: a comparison's HTML page
    and Markdown summary, or any experiment store's summary (its procedure's tables). Missing,
    partial, foreign or damaged runs are named, here and at the top of a comparison's
    report."""
    from hierarl.experiments.report import comparison_problems, read_comparison, write_report

    if not runs.is_dir():
        _fail(f"{runs} is not a directory; give the --out directory of `hierarl compare` or "
              f"of `hierarl run`")
    if not (runs / "comparison.json").exists() and (runs / "manifest.json").exists():
        _store_report(runs, out or runs)
        return
    try:
        read = read_comparison(runs)  # one reading of the runs for the page and the check
        html, md = write_report(read, (out or runs) / "report.html")
        problems = comparison_problems(read)
    except HierarlError as exc:
        _fail(str(exc))
    for line in problems:  # file names are the store's, not markup
        _err.print(line, markup=False, highlight=False, soft_wrap=True)
    _err.print(f"wrote {html} and {md}")


def _store_report(store: Path, out: Path) -> None:
    """`hierarl report STORE` for an experiment store: its procedure's summary."""
    from hierarl.experiments.procedures import spec_of_store, write_summary
    from hierarl.experiments.results import store_problems
    from hierarl.experiments.store import RunStore

    try:
        spec = spec_of_store(store)
        if spec is None:
            raise SpecError(f"{store}/manifest.json records no spec this version of hierarl "
                            f"reads; rerun its experiment with `hierarl run SPEC --out "
                            f"{store} --resume`")
        summary = write_summary(spec, store, to=out)
        problems = store_problems(RunStore(store))
    except HierarlError as exc:
        _fail(str(exc))
    summary.document.print(_err)
    for line in problems:
        _err.print(line, markup=False, highlight=False, soft_wrap=True)
    _err.print(f"wrote {out}/summary.html, summary.md and summary.json", highlight=False)


@app.command()
def schema(
    procedure: str = typer.Option("trials", help="The procedure whose spec files to describe "
                                  "(trials, curriculum, continuing-transfer, shaping-transfer, "
                                  "flow-shapes, ...)."),
) -> None:
    """Print the JSON schema of a procedure's spec files (TOML files for `hierarl run`)."""
    from hierarl.experiments.procedures import procedure as procedure_named
    from hierarl.experiments.spec import json_schema

    try:
        model = procedure_named(procedure).spec_model
    except HierarlError as exc:
        _fail(str(exc))
    typer.echo(json.dumps(json_schema(model), indent=2))


def main() -> None:
    """Console-script entry point."""
    app(prog_name="hierarl")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
