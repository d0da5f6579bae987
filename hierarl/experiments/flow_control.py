"""The flow-control experiment (thesis, chapter 3): which reward shape lets a learner cancel
the advected wave fastest, against the model-based controller.

    python -m hierarl.experiments.flow_control experiments/flow_control.toml --out runs/flow -j 2
    python -m hierarl.experiments.flow_control experiments/flow_control.toml --set gamma=0.9
    python -m hierarl.experiments.flow_control experiments/flow_control_ppo.toml --out runs/ppo

Why its own runner: `ExperimentSpec` measures step efficiency toward a goal, and its agents
are hierarchies named in `AGENTS` with rewards named in `REWARDS`; here the quality of a trial
is the fraction of the oracle's cost reduction (`Advection.trial_measure`, recorded by the same
`TrialRun` as `measure`), and the agents differ in reward *shapes* with parameters, which the
spec's reward names cannot express. So `FlowControlSpec` names shapes and the runner builds
them; every run is still a `TrialRun` seeded from `SeedSequence([seed, k])` (seed k is the
same forcing sequence for every agent: common random numbers), intervals are
`stratified_bootstrap_ci` over seeds, and runs go through joblib like the sweeps.

The learner is one activity, `Cancel` (goal `{cost: 0}`, operators the discrete actuator
levels), a `QSpec` Q-learner with one `ObliqueLinearTree` (or, with `approximator = "tiles"`,
one CMAC `TileCoder`) per level over the raw mapped state (the 6 probe readings, the last
control, the cost), so the cost l the shapes see is the L2 norm itself. A learner with
`algorithm = "PPO"` is instead Stable-Baselines3 PPO with a continuous actuator level
(`SB3Flow`, the thesis's learner; settings in the spec's `[ppo]` table, seeded from the
run's generator) under the same reward; where the `baselines` extra is not installed those
learners are left out, and the table says so. Measured per run, over the episodes of `budgets`: the best block mean of the
cost reduction (the thesis's "best model", here measured while learning, exploration included)
and the interactions (world steps) until that block ended; and the interactions until the
first block at >= 50 % (None: never within the run), which the controller's interactions to
>= 95 % are compared with.
"""

from __future__ import annotations

import argparse
import json
from functools import partial
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from hierarl.activities import Activity, HierarchicalQ, QSpec
from hierarl.approximators import ObliqueLinearTree, TileCoder
from hierarl.baselines.sb3_flow import SB3Flow
from hierarl.errors import HierarlError, SpecError
from hierarl.domains.advection.hierarchies import cancel, flow_qspec
from hierarl.experiments.rundir import write_atomic
from hierarl.experiments.spec import BaselineSpec
from hierarl.experiments.stats import stratified_bootstrap_ci
from hierarl.experiments.trials import TrialRun
from hierarl.domains.advection.controller import CancellingController
from hierarl.shaping import (BeliefCritic, ContinuityPenalty, CostReward, DistancePotential,
                             PotentialShaping)
from hierarl.domains.advection.belief import energy_belief
from hierarl.state import MappedState
from hierarl.domains.advection.world import Advection

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = ["FlowControlSpec", "ShapeSpec", "run_flow_control", "summarise", "main"]


class _Spec(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class ShapeSpec(_Spec):
    """One learner: its algorithm, and its reward: a cost shape, optionally with shaping
    terms added."""

    algorithm: Literal["Q", "PPO"] = "Q"
    """Our one-activity Q-learner, or SB3 PPO with a continuous actuator (`SB3Flow`)."""
    shape: Literal["linear", "exponential", "gaussian"] = "gaussian"
    sign: Literal["negative", "positive"] = "negative"
    scale: float = 1.0
    continuity: float = 0.0
    """Weight of the `ContinuityPenalty` on `control` (0: none)."""
    continuity_tolerance: float = 0.5
    belief: float = 0.0
    """Weight of the `BeliefCritic` with `energy_belief` (0: none)."""
    potential: float = 0.0
    """Weight of a `DistancePotential` (potential-based shaping at the learner's gamma; 0: none)."""

    def build(self, world: Advection, gamma: float):
        reward: Any = CostReward(self.shape, self.sign, scale=self.scale)
        if self.continuity > 0:
            reward = ContinuityPenalty.on(world.space, "control", weight=self.continuity,
                                          tolerance=self.continuity_tolerance, base=reward)
        if self.belief > 0:
            reward = BeliefCritic(energy_belief(world), weight=self.belief, base=reward)
        if self.potential > 0:
            reward = PotentialShaping(reward, DistancePotential(self.potential), gamma=gamma)
        return reward


class FlowControlSpec(_Spec):
    """The experiment: a world, learners by reward shape, the controller, budgets, seeds."""

    name: str
    world: dict[str, Any] = {}
    """`Advection` keyword arguments."""
    learners: dict[str, ShapeSpec] = Field(min_length=1)
    controller: bool = True
    trials: int = Field(200, ge=1)
    block: int = Field(10, ge=1)
    budgets: list[int] = [50, 200]
    """Episode budgets for the "best model" columns (the thesis's 6 and 10 million steps)."""
    seeds: int = Field(5, ge=1)
    seed: int = Field(0, ge=0)
    ppo: BaselineSpec = BaselineSpec(algorithm="PPO")
    """The PPO learners' settings (`SB3`'s fields: learning_rate, gamma, hidden,
    n_steps); their reward is the learner's shape."""
    approximator: Literal["tree", "tiles"] = "tree"
    """One `ObliqueLinearTree` per actuator level, or a hashed CMAC `TileCoder` (10 tilings x
    4 bins over the mapped state's bounds, 2^18 weights)."""
    alpha: float = Field(0.1, gt=0, le=1)
    gamma: float = Field(0.0, ge=0, le=1)
    epsilon: float = Field(0.1, ge=0, le=1)
    final_epsilon: float = Field(0.01, ge=0, le=1)

    @model_validator(mode="after")
    def _ppo_is_ppo(self) -> "FlowControlSpec":
        if self.ppo.algorithm != "PPO":
            raise ValueError(f"ppo.algorithm must be 'PPO' (the learners with algorithm = "
                             f"\"PPO\" act on a continuous actuator), got "
                             f"{self.ppo.algorithm!r}")
        return self

    def build_world(self) -> Advection:
        return Advection(**self.world)

    def left_out(self) -> dict[str, str]:
        """Learners that cannot run here (PPO without the extra), with what installs them."""
        hint = BaselineSpec.missing()
        return {label: hint for label, shape in self.learners.items()
                if shape.algorithm == "PPO" and hint is not None}


def _tile_coder(world: Advection) -> Any:
    """A `TileCoder` factory over the bounds of `Cancel`'s mapped state (the world's variables,
    the cost as overshoot and undershoot of its goal 0)."""
    mapped = MappedState(world.space, ["cost"])
    bounds = {v.name: (v.low, v.high) for v in world.space}
    cost = bounds["cost"]
    bounds.update(cost_over=(0.0, cost[1]), cost_under=(0.0, cost[1]))
    low, high = zip(*(bounds[n] for n in mapped.feature_names))
    return partial(TileCoder, n_tilings=10, bins=4, low=list(low), high=list(high),
                   memory_size=1 << 18)


def _learner(spec: FlowControlSpec, shape: ShapeSpec, world: Advection) -> tuple[Activity, QSpec]:
    approximator = _tile_coder(world) if spec.approximator == "tiles" else ObliqueLinearTree
    qspec = flow_qspec(shape.build(world, spec.gamma), approximator=approximator,
                       alpha=spec.alpha, gamma=spec.gamma, epsilon=spec.epsilon,
                       final_epsilon=spec.final_epsilon, decay_trials=spec.trials)
    return cancel(world), qspec


def _one_run(spec: FlowControlSpec, label: str, k: int) -> dict:
    """One (agent, seed) run; a learner that fails (a diverging Q function, say) keeps the
    episodes before the failure and records its error, as the sweeps do."""
    world = spec.build_world()
    if label == "controller":
        run = TrialRun(world, CancellingController(), spec.trials, [spec.seed, k],
                       max_steps=world.episode_steps)
    elif spec.learners[label].algorithm == "PPO":
        shape = spec.learners[label]
        agent = SB3Flow(**spec.ppo.model_dump(exclude={"kind"}),
                             reward=shape.build(world, spec.ppo.gamma))
        run = TrialRun(world, agent, spec.trials, [spec.seed, k], max_steps=world.episode_steps)
    else:
        agent, qspec = _learner(spec, spec.learners[label], world)
        run = TrialRun(world, HierarchicalQ(agent, qspec), spec.trials, [spec.seed, k],
                       max_steps=world.episode_steps)
    error = None
    try:
        while not run.done:
            run.step()
    except HierarlError as exc:
        error = f"{type(exc).__name__} in episode {len(run.records)}: {exc}"
    return {"label": label, "seed_index": k, "episode_steps": world.episode_steps,
            "cost_reduction": [r["measure"]["cost_reduction"] for r in run.records],
            "wall_seconds": run.wall_seconds, "error": error}


def run_flow_control(spec: FlowControlSpec, out: "str | Path | None" = None,
                     n_jobs: int = 1) -> list[dict]:
    """Every (agent, seed) run; written as `runs.jsonl` (one line per run) under `out`.
    Learners in `spec.left_out()` do not run."""
    from joblib import Parallel, delayed

    dropped = spec.left_out()
    labels = ([label for label in spec.learners if label not in dropped]
              + (["controller"] if spec.controller else []))
    runs = Parallel(n_jobs=n_jobs)(delayed(_one_run)(spec, label, k)
                                   for label in labels for k in range(spec.seeds))
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_atomic(out / "runs.jsonl", "".join(json.dumps(r) + "\n" for r in runs))
    return runs


def _blocks(values: list[float], block: int) -> list[float]:
    return [float(np.mean(values[i:i + block])) for i in range(0, len(values), block)]


def _interval(values: list[float], seed: int, fmt: str = ".3f") -> str:
    """Mean over seeds with its 95 % bootstrap interval (just the value for one seed)."""
    if len(values) == 1:
        return f"{values[0]:{fmt}}"
    ci = stratified_bootstrap_ci({"x": np.asarray(values, dtype=float)},
                                 lambda s: float(np.mean(s["x"])), rng=seed)
    return f"{ci.estimate:{fmt}} [{ci.low:{fmt}}, {ci.high:{fmt}}]"


def _first_at(blocks: list[float], level: float, block: int, steps: int) -> int | None:
    """Interactions until the end of the first block whose mean reaches `level`."""
    for b, v in enumerate(blocks):
        if v >= level:
            return (b + 1) * block * steps
    return None


def summarise(spec: FlowControlSpec, runs: list[dict]) -> str:
    """The reward-shape table (Markdown): per agent, for each budget the best block mean of
    the cost reduction and the interactions to it, mean and 95 % bootstrap interval over
    seeds; and interactions to a block at >= 50 % and >= 95 %. Runs that failed count with
    the episodes they finished, and the agent's label says how many failed."""
    labels = list(dict.fromkeys(r["label"] for r in runs))
    head = ["agent"] + [f"best within {b} episodes" for b in spec.budgets] \
        + [f"interactions to it ({spec.budgets[-1]})", "interactions to 50 %",
           "interactions to 95 %"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label in labels:
        mine = [r for r in runs if r["label"] == label]
        failed, total = sum(r.get("error") is not None for r in mine), len(mine)
        mine = [r for r in mine if r["cost_reduction"]]  # a run that failed at once has none
        cells = [label + (f" ({failed}/{total} runs diverged or failed)" if failed else "")]
        if not mine:
            lines.append("| " + " | ".join(cells + ["-"] * (len(head) - 1)) + " |")
            continue
        for budget in spec.budgets:
            best = [max(_blocks(r["cost_reduction"][:budget], spec.block)) for r in mine]
            cells.append(_interval(best, spec.seed))
        to_best = []
        for r in mine:
            blocks = _blocks(r["cost_reduction"][:spec.budgets[-1]], spec.block)
            to_best.append((int(np.argmax(blocks)) + 1) * spec.block * r["episode_steps"])
        cells.append(_interval(to_best, spec.seed, ",.0f"))
        for level in (0.5, 0.95):
            reached = [_first_at(_blocks(r["cost_reduction"], spec.block), level, spec.block,
                                 r["episode_steps"]) for r in mine]
            got = [x for x in reached if x is not None]
            cells.append(f"{_interval(got, spec.seed, ',.0f')} ({len(got)}/{len(mine)} seeds)"
                         if got else f"never (0/{len(mine)})")
        lines.append("| " + " | ".join(cells) + " |")
    dropped = spec.left_out()
    if dropped:
        lines += ["", "Left out (Stable-Baselines3 is not installed): " + ", ".join(dropped)
                  + f"; install it with {next(iter(dropped.values()))}"]
    return "\n".join(lines) + "\n"


def load(path: "str | Path") -> FlowControlSpec:
    path = Path(path)
    try:
        return FlowControlSpec(**tomllib.loads(path.read_text()))
    except (OSError, ValueError) as exc:
        raise SpecError(f"{path}: {exc}") from None


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Reward shapes and the model-based "
                                                 "controller on the Advection world")
    parser.add_argument("spec", type=Path)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--seeds", type=int, default=None)
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="override a top-level field, the value in TOML syntax "
                             "(e.g. --set gamma=0.9 --set 'budgets=[50, 500]')")
    parser.add_argument("-j", "--jobs", type=int, default=1)
    args = parser.parse_args(argv)
    spec = load(args.spec)
    changes = {"seeds": args.seeds} if args.seeds is not None else {}
    for item in args.set:
        field, _, value = item.partition("=")
        try:
            changes[field.strip()] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError as exc:
            raise SpecError(f"--set {item!r}: the value is not TOML ({exc})") from None
    if changes:
        try:
            spec = FlowControlSpec(**{**spec.model_dump(), **changes})
        except ValueError as exc:
            raise SpecError(f"{args.spec} with {changes}: {exc}") from None
    runs = run_flow_control(spec, args.out, n_jobs=args.jobs)
    table = summarise(spec, runs)
    print(table)
    if args.out is not None:
        (Path(args.out) / "table.md").write_text(table)


if __name__ == "__main__":
    main()
