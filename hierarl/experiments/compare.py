"""Comparisons: policy learning and planning on the same world, goals, start states and seeds.

Utgoff & Cohen's question is when policy learning is the right tool and when planning is. A
`ComparisonSpec` says what to measure, and `run_comparison` measures it through the
experiments engine, into one directory of run stores from which `hierarl report` builds the
report without rerunning anything:

- `main/`: every agent learning the world's task from scratch (curves, final efficiency,
  learning cost, compute time);
- `adapt-<case>/`: each adaptation case -- the goal, the world or an obstruction changed at a
  trial -- where planning and policy learning differ most (steps lost, trials to recover);
- `sensitivity/`: variants of one hierarchy's `QSpec` (the paper's "tinkering in
  specification space"), one field changed at a time, including gamma > 0;
- `baselines/`: agents too slow for the main part's trial count (the Stable-Baselines3 DQN
  and PPO of the `baselines` extra), on the same world, start states and seeds for fewer
  trials; an agent whose extra is not installed is left out, and `comparison.json` says so;
- `policies/`: the trained seed-0 run of each hierarchy, each tabular flat learner (FlatQ,
  Sarsa(lambda)) and each plan-learned agent of `main/` (a pickled `TrialRun`), for what only
  a trained agent can show: a hierarchy's tree, which operator or effector it prefers where,
  and the policy a plan-learned agent induced from its plans;
- `comparison.json`: what was compared and where each part lies, and the quality trials are
  judged by: step efficiency, or on a world without a step oracle its own `quality` (the
  `Advection` world's fraction of the oracle's cost reduction; `results.quality_of`).

All runs go to one pool of workers (`procedures.run_experiments`), and the whole comparison resumes like a
sweep: `resume=True` keeps every finished run.
"""

from __future__ import annotations

import json
import re
import time
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import Field, model_validator

from hierarl.experiments.results import EFFICIENCY, quality_of
from hierarl.experiments.rundir import write_atomic, writer_lock
from hierarl.experiments.seeds import SeedCount
from hierarl.experiments.spec import (AgentSpec, ChangeSpec, ExperimentSpec, GripperSpec,
                                      QSpecFields, RunConfig, WorldSpec, _Spec, expand,
                                      load_spec)
from hierarl.experiments.callbacks import Callback, CallbackList
from hierarl.experiments.engine import RunOutcome, check_backend
from hierarl.experiments.procedures import run_experiments

__all__ = ["AdaptationCase", "AdaptationSpec", "SensitivitySpec", "BaselinesSpec", "ComparisonSpec",
           "builtin_spec", "load_comparison", "run_comparison", "COMPARISON_FILE"]

COMPARISON_FILE = "comparison.json"
_SCHEMA = 1


class AdaptationCase(_Spec):
    """One adaptation experiment: agents learn on `world` (default: the comparison's world),
    then the task changes as `change` says at trial `change.at`.

    `goal` is the task before the change of the agents that pursue one goal (the planners and
    the plan-learned agent: their entries' `goal`), where it is not `world`'s default goal: in
    a world whose default goal is the changed one (the fetch world's, for a case that
    changes to fetching), those agents would otherwise learn the new task from the start and
    have no change to adapt to. A hierarchy's goal before the change is its root activity's.
    """

    world: WorldSpec | None = None
    goal: dict[str, float] | None = None
    change: ChangeSpec

    def agents(self, agents: dict[str, AgentSpec]) -> dict[str, AgentSpec]:
        """`agents` as this case runs them: those with a `goal` of their own toward `goal`."""
        if self.goal is None:
            return agents
        return {label: agent.model_copy(update={"goal": dict(self.goal)})
                if "goal" in type(agent).model_fields else agent
                for label, agent in agents.items()}


class AdaptationSpec(_Spec):
    """The adaptation experiments: which agents (labels of the comparison's agents; default
    all), how many trials and seeds, and the cases."""

    agents: list[str] | None = None
    trials: int = Field(1500, ge=2)
    seeds: SeedCount = 2
    cases: list[AdaptationCase] = []


class SensitivitySpec(_Spec):
    """Variants of the hierarchy agent `base`, each overriding some `QSpec` fields (one at a
    time reads best: "gamma 0.95" = {gamma = 0.95})."""

    base: str | None = None
    trials: int = Field(1000, ge=1)
    seeds: SeedCount = 2
    variants: dict[str, QSpecFields] = {}


class BaselinesSpec(_Spec):
    """Agents run for `trials` trials and `seeds` seeds instead of the comparison's (the
    deep-RL baselines: a failed trial costs them the whole step cap at about a millisecond a
    step). Seed k is the same `SeedSequence([seed, k])` as in the main part, so trial i of
    seed k starts where every main agent's trial i of seed k starts."""

    trials: int = Field(50, ge=1)
    seeds: SeedCount = 2
    agents: dict[str, AgentSpec] = {}


class ComparisonSpec(_Spec):
    """A whole comparison (see the module docstring); loaded from TOML by `load_comparison`."""

    name: str
    description: str = ""
    world: WorldSpec = GripperSpec()
    agents: dict[str, AgentSpec] = Field(min_length=1)
    trials: int = Field(2000, ge=1)
    block: int = Field(50, ge=1)
    max_steps: int = Field(1000, ge=1)
    seeds: SeedCount = 3
    seed: int = Field(0, ge=0)
    adaptation: AdaptationSpec = AdaptationSpec()
    sensitivity: SensitivitySpec = SensitivitySpec()
    baselines: BaselinesSpec = BaselinesSpec()
    plan_start: dict[str, float] | None = None

    @model_validator(mode="after")
    def _references(self) -> "ComparisonSpec":
        unknown = sorted(set(self.adaptation.agents or ()) - set(self.agents))
        if unknown:
            raise ValueError(f"adaptation.agents {unknown} are not among the agents "
                             f"{sorted(self.agents)}")
        for case in self.adaptation.cases:
            fixed = sorted(label for label, agent in self.agents.items()
                           if (self.adaptation.agents is None or label in self.adaptation.agents)
                           and agent.kind != "hierarchy"
                           and "goal" not in type(agent).model_fields)
            if case.goal is not None and fixed:
                raise ValueError(f"adaptation case {case.change.name!r}: goal = {case.goal} "
                                 f"is the goal before the change of the agents that take one, "
                                 f"and {fixed} do not (they learn the world's default goal); "
                                 f"leave them out of adaptation.agents")
            if case.change.at >= self.adaptation.trials:
                raise ValueError(f"adaptation case {case.change.name!r}: change.at = "
                                 f"{case.change.at} must be below adaptation.trials = "
                                 f"{self.adaptation.trials}")
        quality = quality_of(self.world.build())
        if self.adaptation.cases and quality is not EFFICIENCY:
            raise ValueError(f"adaptation cases measure steps lost against the world's "
                             f"min_steps; {self.world.kind!r} is judged by {quality.name!r} "
                             f"and has no step oracle, so leave adaptation.cases empty")
        shared = sorted(set(self.baselines.agents) & set(self.agents))
        if shared:
            raise ValueError(f"baselines.agents {shared} are also agents of the main part; "
                             f"the report shows both under one label, so give them other names")
        base = self.sensitivity.base
        if self.sensitivity.variants:
            if base is None or base not in self.agents or self.agents[base].kind != "hierarchy":
                hierarchies = sorted(k for k, a in self.agents.items() if a.kind == "hierarchy")
                raise ValueError(f"sensitivity.base = {base!r} must name a hierarchy agent; "
                                 f"the hierarchy agents are {hierarchies}")
        return self

    def left_out(self) -> dict[str, str]:
        """Agents that cannot run here, by label, with what would install them."""
        return {label: hint for label, agent in {**self.agents, **self.baselines.agents}.items()
                if (hint := agent.missing()) is not None}

    def experiments(self) -> dict[str, ExperimentSpec]:
        """Each part as an `ExperimentSpec`, by its directory name in the comparison; agents
        in `left_out()` are dropped from every part."""
        common = {"block": self.block, "max_steps": self.max_steps, "seed": self.seed}
        dropped = self.left_out()
        runnable = {k: v for k, v in self.agents.items() if k not in dropped}
        parts = {"main": ExperimentSpec(name=f"{self.name}: main", world=self.world,
                                        agents=runnable, trials=self.trials,
                                        seeds=self.seeds, **common)}
        b = self.baselines
        extra = {k: v for k, v in b.agents.items() if k not in dropped}
        if extra:
            parts["baselines"] = ExperimentSpec(
                name=f"{self.name}: baselines", world=self.world, agents=extra,
                trials=b.trials, seeds=b.seeds, **common)
        a = self.adaptation
        agents = {k: v for k, v in runnable.items() if a.agents is None or k in a.agents}
        for case in a.cases:
            parts[f"adapt-{_slug(case.change.name)}"] = ExperimentSpec(
                name=f"{self.name}: {case.change.name}", world=case.world or self.world,
                agents=case.agents(agents), trials=a.trials, seeds=a.seeds, change=case.change,
                **common)
        s = self.sensitivity
        if s.variants:
            base = self.agents[s.base]
            variants = {label: base.model_copy(update={"spec": QSpecFields(
                **{**base.spec.model_dump(exclude_none=True),
                   **fields.model_dump(exclude_none=True)})})
                for label, fields in s.variants.items()}
            parts["sensitivity"] = ExperimentSpec(
                name=f"{self.name}: sensitivity", world=self.world,
                agents={f"{s.base} (as given)": base, **variants}, trials=s.trials,
                seeds=s.seeds, **common)
        return parts


def _slug(name: str) -> str:
    return re.sub(r"[^0-9A-Za-z]+", "-", name).strip("-").lower() or "case"


def builtin_spec(overrides: list[str] | tuple[str, ...] = ()) -> ComparisonSpec:
    """The built-in gripper comparison (`hierarl compare` with no SPEC), with `overrides`
    (`a.b=v`) applied as for a spec file."""
    text = resources.files("hierarl.experiments").joinpath("compare_gripper.toml")
    with resources.as_file(text) as path:
        return load_comparison(path, overrides)


def load_comparison(path: "str | Path", overrides: list[str] | tuple[str, ...] = ()) -> ComparisonSpec:
    """A comparison spec from TOML, every problem reported at once (see `load_spec`)."""
    return load_spec(path, overrides, model=ComparisonSpec)


def run_comparison(spec: ComparisonSpec, directory: "str | Path", *, backend: str = "loky",
                   n_jobs: int = 2, address: str | None = None, resume: bool = False,
                   callback: Callback | None = None) -> dict[str, Any]:
    """Run every part of `spec` into `directory` and write its `comparison.json`; returns
    that description. Failed runs (a diverging gamma > 0 variant) are recorded in their
    stores and reported, not raised: they are results. `directory` has one writer at a time
    (`rundir.writer_lock`), and each policy file is written before its run is committed."""
    directory = Path(directory)
    check_backend(backend, n_jobs, address)  # before the directory's lock creates it
    with writer_lock(directory, "hierarl compare"):
        return _run_comparison(spec, directory, backend, n_jobs, address, resume, callback)


def _run_comparison(spec: ComparisonSpec, directory: Path, backend: str, n_jobs: int,
                    address: str | None, resume: bool,
                    callback: Callback | None) -> dict[str, Any]:
    """`run_comparison` with `directory` locked."""
    t0 = time.perf_counter()
    parts = spec.experiments()
    policies: dict[str, str] = {}
    (directory / "policies").mkdir(parents=True, exist_ok=True)

    def keep(config: RunConfig) -> bool:  # seed 0 of main's agents with a policy view
        return (config.experiment == parts["main"].name and config.seed == 0
                and config.agent.policy_view)

    labels = {c.run_id: c.label for c in expand(parts["main"]) if keep(c)}

    class _Policies(Callback):
        def before_commit(self, outcome: RunOutcome) -> None:
            # before the run is committed, atomically: a kill at any moment leaves a complete
            # run with its whole policy, or a run that a resume recomputes
            if outcome.trained is not None and outcome.run_id in labels:
                write_atomic(directory / "policies" / f"{_slug(labels[outcome.run_id])}.pkl",
                             outcome.trained)

    results = run_experiments({directory / name: part for name, part in parts.items()},
                              backend=backend, n_jobs=n_jobs, address=address, resume=resume,
                              keep=keep, callback=CallbackList(
                                  [_Policies(), *([callback] if callback else [])]))
    for label in labels.values():
        path = directory / "policies" / f"{_slug(label)}.pkl"
        if path.exists():
            policies[label] = str(path.relative_to(directory))
    description = {
        "schema": _SCHEMA, "name": spec.name, "description": spec.description,
        "world": repr(spec.world.build()), "block": spec.block, "main": "main",
        "quality": quality_of(spec.world.build()).name,
        "sensitivity": "sensitivity" if "sensitivity" in parts else None,
        "baselines": "baselines" if "baselines" in parts else None,
        "left_out": spec.left_out(),
        "adaptations": [{"name": case.change.name, "dir": f"adapt-{_slug(case.change.name)}",
                         "kind": case.change.kind, "at": case.change.at,
                         "description": case.change.description}
                        for case in spec.adaptation.cases],
        "policies": policies, "plan_start": spec.plan_start,
        "failed": {str(d.relative_to(directory)): r.failed for d, r in results.items()
                   if r.failed},
        "timing": {"wall_seconds": time.perf_counter() - t0, "backend": backend,
                   "cpu_seconds": sum(r.cpu_seconds for r in results.values()),
                   "n_jobs": n_jobs,
                   "computed": sum(len(r.computed) for r in results.values()),
                   "kept": sum(len(r.skipped) for r in results.values())},
        "spec": spec.model_dump(mode="json"),
    }
    write_atomic(directory / COMPARISON_FILE, json.dumps(description, indent=2) + "\n")
    return description
