"""One callback protocol for what watches a run or an experiment: progress, checkpoints,
periodic evaluation, policy files.

After Stable-Baselines3's `BaseCallback`: an object with one method per moment, each a no-op
by default, so a callback overrides only the moments it cares about and the engine calls every
moment unconditionally. `CallbackList` runs several in order.

The moments of one learning run (`TrialRun.run(callback)`, in the worker that runs it):

* `on_run_start(run)`: before its first trial (or the first trial after a resume);
* `on_trial(run, record)`: a trial is done and its record made (a callback may add fields to
  the record, e.g. a periodic evaluation's result, which the store then keeps beside it).

The moments of an experiment, in the order the engine reaches them:

* `on_start(total, complete)`: the cells are counted; `complete` of `total` are already in the
  store and will be skipped.
* `before_commit(outcome)`: a cell came back and is about to be committed. Whatever a callback
  writes here (a comparison's policy file) exists once the cell counts as complete, so a kill
  in between leaves the cell to be recomputed, not the file missing.
* `on_result(outcome)`: the cell is committed.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

from hierarl.errors import SpecError

if TYPE_CHECKING:
    from hierarl.experiments.engine import RunOutcome
    from hierarl.experiments.trials import TrialRun

__all__ = ["Callback", "CallbackList", "OnTrial", "Checkpoint", "Evaluation"]


class Callback:
    """A no-op at every moment; subclass and override the moments you need."""

    def on_run_start(self, run: "TrialRun") -> None:
        """A learning run is about to run its (next) trials."""

    def on_trial(self, run: "TrialRun", record: dict) -> None:
        """A trial of `run` is done; `record` is its record (already in `run.records`)."""

    def on_start(self, total: int, complete: int) -> None:
        """The experiment's cells are counted; `complete` of them will be skipped."""

    def before_commit(self, outcome: "RunOutcome") -> None:
        """A cell is back from its worker and not yet committed to its store."""

    def on_result(self, outcome: "RunOutcome") -> None:
        """A cell is committed to its store."""


class CallbackList(Callback):
    """Several callbacks, each told of every moment in order."""

    def __init__(self, callbacks: Sequence[Callback]):
        self.callbacks = list(callbacks)

    def on_run_start(self, run: "TrialRun") -> None:
        for c in self.callbacks:
            c.on_run_start(run)

    def on_trial(self, run: "TrialRun", record: dict) -> None:
        for c in self.callbacks:
            c.on_trial(run, record)

    def on_start(self, total: int, complete: int) -> None:
        for c in self.callbacks:
            c.on_start(total, complete)

    def before_commit(self, outcome: "RunOutcome") -> None:
        for c in self.callbacks:
            c.before_commit(outcome)

    def on_result(self, outcome: "RunOutcome") -> None:
        for c in self.callbacks:
            c.on_result(outcome)


class OnTrial(Callback):
    """Calls `function(record)` after every trial: streaming records, simple progress."""

    def __init__(self, function: Callable[[dict], None]):
        self.function = function

    def on_trial(self, run: "TrialRun", record: dict) -> None:
        self.function(record)


def _positive(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise SpecError(f"{name} must be an integer >= 1, got {value!r}")
    return value


class Checkpoint(Callback):
    """Saves the whole run to `path` every `every` trials and, with `seconds`, also whenever
    that long has passed since the last save (or the run's start), atomically, so a kill loses
    at most `every` trials or about `seconds` of work. Never after the last trial: a finished
    run is written as results.

    The clock matters for runs whose trials are slow (a deep-RL baseline, a planner searching
    a changed world), where 100 trials can be an hour; a checkpoint costs tens of
    milliseconds (the memos are left out, `hierarl._transient`), so a save every 30 s is
    cheap. `clock` is where the time comes from (`time.monotonic`; a test passes its own).
    """

    def __init__(self, path: "str | Path", every: int = 100, *, seconds: float | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.path, self.every = Path(path), _positive("checkpoint every", every)
        if seconds is not None and not (isinstance(seconds, (int, float))
                                        and not isinstance(seconds, bool)
                                        and math.isfinite(seconds) and seconds > 0):
            raise SpecError(f"checkpoint seconds must be a number > 0 (or None: by trial "
                            f"count only), got {seconds!r}")
        self.seconds, self.clock = seconds, clock
        self._last = 0.0

    def on_run_start(self, run: "TrialRun") -> None:
        self._last = self.clock()

    def on_trial(self, run: "TrialRun", record: dict) -> None:
        if run.done:
            return
        due = len(run.records) % self.every == 0
        if not due and self.seconds is not None:
            due = self.clock() - self._last >= self.seconds
        if due:
            run.save(self.path)
            self._last = self.clock()


class Evaluation(Callback):
    """Every `every` trials, tests the agent by the evaluation probe (`evaluation.probe`: a
    copy, greedy with learning paused unless `learn`) from `episodes` start states of the
    run's current world, drawn once from `rng`, and adds the result to that trial's record as
    `evaluation`: the learning curve and the test curve of one run, in one store."""

    def __init__(self, every: int, episodes: int, rng: "object", *, learn: bool = False):
        self.every = _positive("evaluate_every", every)
        self.episodes = _positive("evaluate_episodes", episodes)
        self.rng, self.learn = rng, learn
        self._starts: list | None = None

    def on_run_start(self, run: "TrialRun") -> None:
        if self._starts is None:
            self._starts = [run.world.reset(self.rng) for _ in range(self.episodes)]

    def on_trial(self, run: "TrialRun", record: dict) -> None:
        from hierarl.experiments.evaluation import probe

        if len(run.records) % self.every == 0:
            record["evaluation"] = probe(run.agent, run.world, self._starts,
                                         max_steps=run.agent.max_steps, rng=self.rng,
                                         trial=len(run.records), learn=self.learn)
