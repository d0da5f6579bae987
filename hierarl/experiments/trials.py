"""Running a sequence of learning trials and measuring efficiency.

Efficiency of a trial = primitive steps used / the world's `min_steps` from its start state to
the root goal; 1.0 is optimal. A world whose quality is not a step count (no `min_steps`, e.g.
`Advection`) offers `trial_measure()` instead, recorded after each trial as `measure`. A trial that fails (step or decision cap) counts as if it had used
the whole step cap, so a policy that stalls without stepping cannot look efficient. A run is a sequence of trials by one learner that keeps learning
across them, so the curve of block means shows learning.

Every trial records the root goal it was measured against (`goal`) beside the oracle's
`min_steps` to it: agents of one comparison may pursue different goals for one task (on the arm,
a hierarchy's target configuration and a flat learner's target point), and a report must say so.

Randomness: one `SeedSequence(seed)` (`seed` an int, or a list of ints such as a sweep's
`[seed, index]`) spawns two generators, one for start states and one for
exploration, so the start states of a run do not depend on what the learner does, and two runs
with one seed produce identical records.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal, Mapping, Sequence

import numpy as np

from hierarl.activities import Activity, HierarchicalQ, QSpec, Target
from hierarl.agent import Agent, AgentFactory, require_support
from hierarl.errors import SpecError
from hierarl.experiments.rundir import dump_pickle, load_pickle, write_atomic
from hierarl.worlds.base import World

if TYPE_CHECKING:
    from hierarl.experiments.callbacks import Callback

__all__ = ["run_trials", "TrialRun", "TrialsResult", "block_means", "efficiency_of"]


def efficiency_of(steps: int, optimal: int | None) -> float | None:
    """steps / optimal; None where the world has no oracle, 1.0 for an already-solved start."""
    if optimal is None:
        return None
    return steps / optimal if optimal > 0 else (1.0 if steps == 0 else float(steps))


def _check_seed(seed: object) -> "int | list[int]":
    """A seed as `SeedSequence` takes it: an integer >= 0, or a list of them (entropy words,
    e.g. [experiment seed, seed index]); `SpecError` for anything else."""
    words = list(seed) if isinstance(seed, (list, tuple)) else [seed]
    if not words or not all(isinstance(w, (int, np.integer)) and not isinstance(w, bool)
                            and w >= 0 for w in words):
        raise SpecError(f"seed must be an integer >= 0 or a list of them, got {seed!r}")
    return [int(w) for w in words] if isinstance(seed, (list, tuple)) else int(seed)


def block_means(values: list[float], block: int) -> list[float]:
    """Mean of each consecutive block of `block` values (a short last block is kept)."""
    if block < 1:
        raise SpecError(f"block size must be >= 1, got {block}")
    return [float(np.mean(values[i:i + block])) for i in range(0, len(values), block)]


@dataclass
class TrialsResult:
    """Per-trial records of one run, and the curves and summary derived from them."""

    records: list[dict]
    config: dict
    wall_seconds: float
    agent: object = field(repr=False, default=None)

    @property
    def efficiencies(self) -> list[float]:
        return [r["efficiency"] for r in self.records]

    @property
    def primitive_steps(self) -> int:
        return sum(r["steps"] for r in self.records)

    def efficiency_curve(self, block: int = 50) -> list[float]:
        """Mean efficiency per block of `block` trials, as in the paper's Figure 3."""
        return block_means(self.efficiencies, block)

    def summary(self, block: int = 50, last_blocks: int = 10, settled: int = 500) -> dict:
        """Block means, the mean of the last `last_blocks` blocks, failures from trial
        `settled` on (the paper's curve has settled by then), cost and speed."""
        # a world without a step oracle (Advection) has no efficiencies: its quality is its
        # trial measure, which the records hold
        blocks = self.efficiency_curve(block) if None not in self.efficiencies else []
        tail = blocks[-last_blocks:]
        steps = self.primitive_steps
        return {
            "trials": len(self.records),
            "block": block,
            "blocks": blocks,
            "final_block_mean": blocks[-1] if blocks else math.nan,
            "last_blocks_mean": float(np.mean(tail)) if tail else math.nan,
            "last_blocks": len(tail),
            "successes": sum(r["success"] for r in self.records),
            "settled_from": settled,
            "failures_after_settled": sum(not r["success"] for r in self.records
                                          if r["trial"] >= settled),
            "primitive_steps": steps,
            "wall_seconds": self.wall_seconds,
            "steps_per_second": steps / self.wall_seconds if self.wall_seconds > 0 else math.nan,
            "config": self.config,
        }

    def write(self, out: "str | Path", block: int = 50) -> Path:
        """Write `trials.jsonl`, `summary.json`, `efficiency.svg` and `efficiency.png` to `out`."""
        from hierarl.experiments.plots import plot_efficiency

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_atomic(out / "trials.jsonl",
                     "".join(json.dumps(r, sort_keys=True) + "\n" for r in self.records))
        summary = self.summary(block)
        write_atomic(out / "summary.json", json.dumps(summary, indent=2, sort_keys=True) + "\n")
        who = self.config.get("label") or self.config.get("agent", "agent")
        title = f"{who} on {self.config.get('world', 'world')}"
        plot_efficiency({self.config.get("label", "run"): summary["blocks"]}, block,
                        out / "efficiency", title=title)
        return out


class TrialRun:
    """One learning run, advanced trial by trial, that can be checkpointed and resumed.

    The agent comes from an `AgentFactory` (`hierarl.agent`): `HierarchicalQ(root, spec)` for
    a hierarchy, `FlatQ()`, `Planner("learned")`, ... The factory is asked first whether it
    supports the world (`SpecError` with its reason if not), then builds the run's agent from
    its own generator. The whole agent (every Q function or table, its generator) and the
    start-state generator are pickled together, so a run resumed from a checkpoint continues
    exactly as the uninterrupted run would have: same start states, same choices, same
    records.
    """

    def __init__(self, world: World, factory: AgentFactory, trials: int,
                 seed: "int | Sequence[int]" = 0, *, max_steps: int = 1000,
                 config: dict | None = None):
        if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
            raise SpecError(f"trials must be an integer >= 1, got {trials!r}")
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
            raise SpecError(f"max_steps must be an integer >= 1, got {max_steps!r}")
        if not isinstance(world, World):
            raise SpecError(f"world must be a World instance (make_world('gripper'), "
                            f"GripperBlock(), ...), got {world!r}")
        if not isinstance(factory, AgentFactory):
            raise SpecError(f"agent must be an agent factory (hierarl.agent.AgentFactory: "
                            f"HierarchicalQ(root), FlatQ(), Planner('learned'), ...), got "
                            f"{factory!r}")
        seed = _check_seed(seed)
        self.world, self.trials, self.seed = world, trials, seed
        starts_ss, agent_ss = np.random.SeedSequence(seed).spawn(2)
        self._starts = np.random.default_rng(starts_ss)
        require_support(factory, world)
        self.agent: Agent = factory(world, np.random.default_rng(agent_ss), max_steps)
        self.records: list[dict] = []
        self.wall_seconds = 0.0
        self.config = {"world": world.name, "world_config": repr(world),
                       **factory.describe(self.agent), "seed": seed, "trials": trials,
                       "max_steps": max_steps, **(config or {})}

    @property
    def done(self) -> bool:
        return len(self.records) >= self.trials

    def step(self) -> dict:
        """Run the next trial and return its record."""
        t0 = time.perf_counter()
        trial = len(self.records)
        world, runner = self.world, self.agent
        start = world.reset(self._starts)
        goal = runner.root_goal(start)
        optimal = world.min_steps(start, goal)
        outcome = runner.run_trial(start, trial)
        wall = time.perf_counter() - t0  # the trial with its start draw and oracle call
        self.wall_seconds += wall
        record = {
            "trial": trial,
            "seed": self.seed,
            "start": world.space.as_dict(start),
            "steps": outcome.steps,
            "decisions": outcome.decisions,
            "goal": {k: float(v) for k, v in goal.items()},  # what min_steps was measured to
            "min_steps": optimal,
            "efficiency": efficiency_of(outcome.steps if outcome.success else runner.max_steps, optimal),
            "success": outcome.success,
            "invocations": outcome.invocations,
            "wall_seconds": wall,
        }
        if outcome.info:
            record["info"] = outcome.info
        measure = world.trial_measure()
        if measure is not None:  # a world whose quality is not steps (Advection's cost reduction)
            record["measure"] = measure
        self.records.append(record)
        return record

    def run(self, callback: "Callback | None" = None) -> TrialsResult:
        """Run the remaining trials, telling `callback` (`hierarl.experiments.callbacks`)
        before the first and after each; the result."""
        if callback is not None:
            callback.on_run_start(self)
        while not self.done:
            record = self.step()
            if callback is not None:
                callback.on_trial(self, record)
        return self.result()

    def retarget(self, world: World, goal: "Mapping[str, Target] | None" = None) -> list[str]:
        """Change the task from the next trial on (the adaptation experiments): trials run on
        `world` toward `goal` (default: the agent's own root goal, or the world's default
        goal); returns what carried over (`Agent.retarget`).

        What an agent keeps is what the experiment measures: a hierarchy is rebuilt over the
        new world and takes over every learned Q function of an activity it still has; a
        planner or a flat learner keeps everything it learned ("everything").
        """
        taken = self.agent.retarget(world, goal)
        self.world = world
        self.config["retargeted"] = self.config.get("retargeted", []) + [
            {"trial": len(self.records), "world": repr(world), "goal": {
                k: repr(v) for k, v in (goal or {}).items()}, "kept": taken}]
        return taken

    def result(self) -> TrialsResult:
        return TrialsResult(list(self.records), dict(self.config), self.wall_seconds,
                            agent=self.agent)

    def save(self, path: "str | Path") -> None:
        """Checkpoint the whole run atomically, never through a planted link (`rundir`)."""
        dump_pickle(path, self)

    @staticmethod
    def load(path: "str | Path", allow: "Sequence[str]" = ()) -> "TrialRun":
        """The run checkpointed in `path`, read without running code from it: only hierarl's
        own classes and numpy's data are rebuilt (`rundir.load_pickle`), plus what the modules
        in `allow` define, for a run of a world or agent defined outside hierarl."""
        return load_pickle(path, "trial-run checkpoint", TrialRun, allow)


def run_trials(world: World, agent: "Activity | AgentFactory", trials: int = 2000,
               seed: "int | Sequence[int]" = 0, *,
               spec: QSpec | None = None,
               executor: Literal["persistent", "stepwise"] = "persistent",
               max_steps: int = 1000, config: dict | None = None,
               callback: "Callback | None" = None,
               loop: Literal["auto", "python", "compiled"] = "auto") -> TrialsResult:
    """Run `trials` learning trials of the hierarchy under the root activity `agent` (or of
    an agent factory) on `world`.

    Parameters
    ----------
    spec : QSpec, optional
        For a hierarchy: the spec of every activity that declares none (default `QSpec()`,
        the best measured default); see `HierarchicalQ`.
    executor : "persistent" or "stepwise"
        For a hierarchy: the paper's final and first control designs.
    loop : "auto", "python" or "compiled"
        For a hierarchy: the compiled decision loop where supported, the Python loop, or the
        compiled one or a `SpecError` (`HierarchicalQ.loop`); identical records.
    max_steps : int
        Primitive-step cap per trial; a capped trial has `success = False`.
    callback : Callback, optional
        Told before the first trial and after each (`hierarl.experiments.callbacks`:
        `OnTrial(function)` for a function of each record, `Checkpoint`, `Evaluation`).
    """
    if spec is not None and not isinstance(spec, QSpec):
        raise SpecError(f"spec must be a QSpec (QSpec(alpha=0.1), QSpec.utgoff_cohen_1998(), "
                        f"...), got {type(spec).__name__} {spec!r}")
    if not (isinstance(agent, (AgentFactory, Activity)) or callable(agent)):
        raise SpecError(f"agent must be a root Activity, a hierarchy builder (world -> root "
                        f"Activity) or an agent factory (FlatQ(), Planner('learned'), ...), "
                        f"got {agent!r}")
    if isinstance(agent, AgentFactory):
        if spec is not None or executor != "persistent" or loop != "auto":
            raise SpecError(f"spec=, executor= and loop= configure a hierarchy; the agent "
                            f"factory {agent.name!r} holds its own settings")
        factory = agent
    else:  # a root activity
        factory = HierarchicalQ(agent, spec, executor, loop=loop)
    return TrialRun(world, factory, trials, seed, max_steps=max_steps, config=config).run(callback)
