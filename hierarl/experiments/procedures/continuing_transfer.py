"""The continuing-transfer procedure: Peterson, Owens & Carroll (2001), Section 5 -- wall
avoidance shaped into wall following, by learning from scratch, direct transfer and
memory-guided exploration.

Unlike a trials experiment, each task is one continuing run (no episodes: the robot keeps
moving, `hierarl.domains.navigation.tasks.run_task`) and the second task starts from what the
first learned (`hierarl.shaping.transfer`). A cell is one method at one seed index
(`TransferCell`):

1. wall avoidance is learned for `avoidance_steps` steps in a `Navigation` arena, from a
   learner and start pose drawn from `(seed, k, "avoidance")` -- the stream of the seed index
   alone, so every method of a seed transfers from the same avoidance learner (recomputed in
   each of its cells, bit for bit, so that a method can be added, dropped or rerun alone);
2. wall following is learned for `following_steps` steps by the cell's method (`scratch`,
   `direct`, or `memory-guided` with W1, W2 and W2's decay), from `(seed, k, "following",
   method name)`, so the methods of a seed differ only in how they use the old values, and
   adding a method changes no other method's numbers;
3. recorded per block of `block` steps, in both phases: the share of steps spent wall
   following (the paper's Figures 1, 2, 6 and 7), the collisions and the mean reward.

The arena of seed index k (for the "random" arena, a field of boxes and discs) is drawn from
`(seed, k, "arena")`; a different `seed` gives fresh arenas and streams (what a configuration
chosen on earlier seeds is tested on).

Steps to criterion: the steps until the first `window` consecutive blocks in which at least
`criterion` of the steps are wall following; a run that never gets there counts as its whole
length and is reported as censored. The paper's figures: 20,000 (memory-guided), 50,000
(scratch), more than 200,000 (direct transfer).

Published specs, one per configuration (each is its own experiment: its own arena, budgets
and criterion, summarised against the paper on its own): `experiments/peterson_2001.toml`
(`room-10`), `experiments/peterson_2001_sparse_walls.toml` and
`experiments/peterson_2001_obstacle_field.toml`, and `experiments/peterson_2001_regime.toml`
(a noisy robot, `turn_noise`, in a cluttered room of `n_obstacles`: the regime where learning
from scratch takes tens of thousands of steps, as in the paper); the reasons for each are in
their comments.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from hierarl.activities.exploration import EpsilonGreedy
from hierarl.domains.navigation.tasks import (WALL_AVOIDANCE, WALL_FOLLOWING, TaskRecord,
                                              navigation_learner, navigation_spec, run_task)
from hierarl.domains.navigation.world import Navigation
from hierarl.domains.spec import SpecModel as _Spec
from hierarl.experiments.document import Document, Figure, Table, TableCell, Text
from hierarl.experiments.procedures import CellModel, Procedure, Summary
from hierarl.experiments.seeds import SeedCount, generator, stream
from hierarl.experiments.stats import mean_interval
from hierarl.shaping.transfer import TRANSFERS, MemoryGuided, Selection, transfer_learner

__all__ = ["TransferMethod", "ContinuingTransferSpec", "TransferCell",
           "ContinuingTransferProcedure", "CONTINUING_TRANSFER", "PUBLISHED_STEPS"]

PositiveInt = Annotated[int, Field(ge=1)]
Share = Annotated[float, Field(gt=0, le=1)]

PUBLISHED_STEPS = {"memory-guided": "20,000", "scratch": "50,000", "direct": "> 200,000"}
"""The paper's steps to learn wall following, by transfer method."""


class TransferMethod(_Spec):
    """How the second task uses the first's values (`transfer_learner`); W1, W2, W2's decay
    and the selection on Eval ("greedy": the paper's choose-best; "epsilon-greedy": the
    spec's epsilon) are memory-guided exploration's (ignored by the others)."""

    transfer: Literal["scratch", "direct", "memory-guided"]
    w1: Annotated[float, Field(gt=0)] = 1.0
    w2: Annotated[float, Field(ge=0)] = 0.1
    decay_steps: PositiveInt = 50_000
    selection: Selection = "epsilon-greedy"

    def guide(self) -> MemoryGuided:
        return MemoryGuided(self.w1, self.w2, self.decay_steps, self.selection)


class ContinuingTransferSpec(_Spec):
    """Wall avoidance, then wall following by each method (see the module docstring)."""

    procedure: Literal["continuing-transfer"] = "continuing-transfer"
    name: str = "peterson_2001"
    arena: Literal["empty", "loop", "random"] = "empty"
    size: Annotated[float, Field(gt=0)] = 10.0
    n_obstacles: Annotated[int, Field(ge=0)] = 8
    sonar_range: Annotated[float, Field(gt=0)] = 2.0
    turn_noise: Annotated[float, Field(ge=0)] = 0.0
    avoidance_steps: PositiveInt = 30_000
    following_steps: PositiveInt = 60_000
    block: PositiveInt = 1000
    criterion: Share = 0.8
    window: PositiveInt = 3
    alpha: Annotated[float, Field(gt=0, le=1)] = 0.2
    gamma: Annotated[float, Field(ge=0, le=1)] = 0.9
    epsilon: Annotated[float, Field(ge=0, le=1)] = 0.05
    methods: dict[str, TransferMethod] = Field(
        default={m: TransferMethod(transfer=m) for m in TRANSFERS}, min_length=1)
    seeds: SeedCount = 5
    seed: Annotated[int, Field(ge=0)] = 0

    @model_validator(mode="after")
    def _consistent(self) -> "ContinuingTransferSpec":
        for field in ("avoidance_steps", "following_steps"):
            if getattr(self, field) % self.block:
                raise ValueError(f"{field} = {getattr(self, field)} must be a multiple of "
                                 f"block = {self.block}")
        if self.window > self.following_steps // self.block:
            raise ValueError(f"window = {self.window} blocks is longer than the "
                             f"{self.following_steps // self.block} blocks of wall following")
        self.world(0)  # an arena the robot cannot be placed in fails here, not in a worker
        return self

    def world(self, index: int) -> Navigation:
        """The arena of seed index `index`."""
        layout = int(stream(self.seed, index, "arena").generate_state(1)[0])
        return Navigation(self.arena, seed=layout, size=self.size, n_obstacles=self.n_obstacles,
                          sonar_range=self.sonar_range, turn_noise=self.turn_noise)


def _blocks(phase: str, record: TaskRecord) -> list[dict]:
    return [{"phase": phase, "steps": (i + 1) * record.block, "following": f,
             "collisions": c, "reward": r}
            for i, (f, c, r) in enumerate(zip(record.following, record.collisions,
                                              record.reward))]


class TransferCell(CellModel):
    """One method at one seed index: the task (`spec` without its other methods), the
    method's name and config, and the seed index."""

    task: ContinuingTransferSpec
    method: str
    index: int

    @classmethod
    def of(cls, spec: ContinuingTransferSpec, method: str, index: int) -> "TransferCell":
        task = spec.model_copy(update={"methods": {method: spec.methods[method]},
                                       "name": "", "seeds": 1})
        return cls(task=task, method=method, index=index)

    @property
    def label(self) -> str:
        return self.method

    @property
    def seed(self) -> int:
        return self.task.seed

    def stored_config(self) -> dict:
        return {"procedure": "continuing-transfer", "task": self.task.model_dump(mode="json"),
                "method": self.method, "run": self.index}

    def execute(self, records: list[dict], keep: bool = False) -> tuple[dict, None]:
        spec, k = self.task, self.index
        method = spec.methods[self.method]
        qspec = navigation_spec(spec.alpha, spec.gamma, EpsilonGreedy(spec.epsilon))
        world = spec.world(k)
        old = navigation_learner(world, qspec, "avoid")
        avoidance = run_task(world, WALL_AVOIDANCE, old, spec.avoidance_steps,
                             generator(spec.seed, k, "avoidance"), block=spec.block)
        records += _blocks("avoidance", avoidance)
        learner = transfer_learner(navigation_learner(world, qspec, "follow"), old,
                                   method.transfer, method.guide())
        following = run_task(world, WALL_FOLLOWING, learner, spec.following_steps,
                             generator(spec.seed, k, "following", self.method),
                             block=spec.block)
        records += _blocks("following", following)
        reached = following.steps_to(spec.criterion, spec.window)
        return {"steps_to_criterion": spec.following_steps if reached is None else reached,
                "censored": reached is None, "following": following.following,
                "avoidance_following": avoidance.following,
                "avoidance_collisions": avoidance.collisions}, None


class ContinuingTransferProcedure(Procedure):
    """`ContinuingTransferSpec` -> one `TransferCell` per method x seed index."""

    name = "continuing-transfer"
    spec_model = ContinuingTransferSpec

    def cells(self, spec: ContinuingTransferSpec) -> list[TransferCell]:
        return [TransferCell.of(spec, m, k) for m in spec.methods for k in range(spec.seeds)]

    def summarize(self, spec: ContinuingTransferSpec, out: Path) -> Summary:
        """Per method: steps to criterion over seeds (mean, 95 % bootstrap interval, per
        seed), the censored runs, the final wall-following share, the paper's figure, the
        paired difference in steps to criterion from learning from scratch (seed index by
        seed index: each pair transfers from the same avoidance learner in the same arena),
        and the learning curve (mean and range over seeds) for the figure."""
        runs: dict[str, dict[int, dict]] = {}
        for cell, summary in self.finished(spec, out):
            runs.setdefault(cell.method, {})[cell.index] = summary
        data = {}
        reference = _reference(spec)
        for name, method in spec.methods.items():
            if name in runs:
                data[name] = _entry(runs[name], runs.get(reference, {}), method, spec.seed)
        return Summary(self.document(spec, data), data)

    def document(self, spec: ContinuingTransferSpec, data: dict) -> Document:
        return _document(spec, data)


def _reference(spec: ContinuingTransferSpec) -> str:
    """The method the others are paired with: the first that learns from scratch (else the
    first)."""
    return next((n for n, m in spec.methods.items() if m.transfer == "scratch"),
                next(iter(spec.methods)))


def _entry(runs: dict[int, dict], reference: dict[int, dict], method: TransferMethod,
           seed: int) -> dict:
    steps = [runs[k]["steps_to_criterion"] for k in sorted(runs)]
    paired = [runs[k]["steps_to_criterion"] - reference[k]["steps_to_criterion"]
              for k in sorted(runs) if k in reference]
    curves = np.array([runs[k]["following"] for k in sorted(runs)])
    return {"transfer": method.transfer, "steps_to_criterion": mean_interval(steps, seed),
            "per_seed": steps, "censored": sum(r["censored"] for r in runs.values()),
            "final_following": float(np.mean(curves[:, -10:])),
            "paired_difference": mean_interval(paired, seed) if paired else None,
            "curve": {"mean": curves.mean(axis=0).tolist(), "low": curves.min(axis=0).tolist(),
                      "high": curves.max(axis=0).tolist()},
            "paper": PUBLISHED_STEPS[method.transfer]}


def _document(spec: ContinuingTransferSpec, data: dict) -> Document:
    intro = (f"Wall avoidance ({spec.avoidance_steps:,} steps), then wall following "
             f"({spec.following_steps:,} steps) by each method from the same avoidance "
             f"learner, in the {spec.arena} arena ({spec.size:g} x {spec.size:g}"
             f"{f', {spec.n_obstacles} obstacles' if spec.arena == 'random' else ''}, sonar "
             f"range {spec.sonar_range:g}"
             f"{f', turn noise {spec.turn_noise:g} degrees (sd)' if spec.turn_noise else ''}); alpha {spec.alpha:g}, gamma {spec.gamma:g}, epsilon "
             f"{spec.epsilon:g}. Steps to criterion: the first {spec.window} consecutive "
             f"blocks of {spec.block:,} steps with at least {spec.criterion:.0%} of the steps "
             f"wall following (a run that never gets there counts its whole length). Mean over "
             f"seeds [95 % bootstrap CI].")
    reference = _reference(spec)
    table = Table(f"{spec.name}: steps to the wall-following criterion",
                  ["method", "seeds", "steps to criterion", "per seed", "never reached",
                   "final % following", f"paired difference from {reference}",
                   "paper"])
    for name, s in data.items():
        i, d = s["steps_to_criterion"], s["paired_difference"]
        table.rows.append([name, str(i["n"]),
                           TableCell.interval(i, ",.0f", f"{name}.steps_to_criterion"),
                           " ".join(f"{v:,}" for v in s["per_seed"]),
                           TableCell(str(s["censored"]), f"{name}.censored"),
                           TableCell(f"{100 * s['final_following']:.0f}",
                                     f"{name}.final_following"),
                           "-" if d is None or name == reference
                           else TableCell.interval(d, "+,.0f", f"{name}.paired_difference"),
                           s["paper"]])
    n = max(s["steps_to_criterion"]["n"] for s in data.values())
    figure = Figure(f"{spec.name}-curves", _curves_svg(spec, data, f"{spec.name}-curves"),
                    f"Share of steps wall following against wall-following steps, mean over "
                    f"{n} seed(s) with the range of the seeds shaded, one line per method; "
                    f"the dotted line is the criterion (the paper's Figures 1, 2, 6 and 7 in "
                    f"one).")
    return Document(spec.name, [Text("h1", spec.name), Text("p", intro), table, figure])


def _curves_svg(spec: ContinuingTransferSpec, data: dict, name: str) -> str:
    from matplotlib.figure import Figure as MplFigure

    from hierarl.experiments.report_figures import figure_svg

    fig = MplFigure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    for method, s in data.items():
        curve = {k: 100 * np.array(v) for k, v in s["curve"].items()}
        steps = spec.block * np.arange(1, len(curve["mean"]) + 1)
        ax.plot(steps, curve["mean"], label=method)
        ax.fill_between(steps, curve["low"], curve["high"], alpha=0.2)
    ax.axhline(spec.criterion * 100, color="gray", ls=":", lw=1, label="criterion")
    ax.set_xlabel("wall-following steps")
    ax.set_ylabel("% of steps wall following")
    ax.set_ylim(0, 100)
    ax.set_title(f"Wall following after wall avoidance ({spec.name})")
    ax.legend(loc="lower right")
    return figure_svg(fig, name)


CONTINUING_TRANSFER = ContinuingTransferProcedure()
