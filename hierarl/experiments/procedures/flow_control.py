"""The flow-shapes procedure (the flow-control thesis, chapter 3): which reward shape lets a
learner cancel the advected wave fastest, against the model-based controller
(`hierarl run experiments/flow_control.toml`; `flow_control_ppo.toml` for PPO).

Not the trials procedure: this experiment judges the best block within each budget and the
interactions to a level, and its rewards have terms built from the world (the `energy_belief`
critic), which an agent entry cannot express. A trial's quality is the fraction of the
oracle's cost reduction (`Advection.trial_measure`).

A cell (`FlowCell`) is one agent on seed index k: its label, shape and the settings its agent
uses, the world, the episodes and k -- not the other learners, the budgets or the block, so
adding or reordering learners or re-blocking recomputes nothing finished. Seed index k is the
stream `(seed, k)` (`SeedSequence([seed, k])`, as always): the same forcing sequence for every
agent at k (common random numbers), whatever its name or position.

A Q learner is `Cancel` (goal `{cost: 0}`, operators the actuator levels) with one
`ObliqueLinearTree` (or CMAC `TileCoder`) per level over the raw mapped state; `algorithm =
"PPO"` is Stable-Baselines3 PPO on a continuous actuator (`SB3Flow`, the thesis's learner),
left out, and said so, where the `baselines` extra is missing. A learner that diverges (a
`HierarlError` while learning) is a result: its cell completes with its episodes and error.

Summary per agent, mean over seeds [95 % bootstrap CI]: the best block mean within each budget
(measured while learning, exploring) and the interactions (world steps) to it; the interactions
to the first block at >= 50 % and >= 95 % (and how many seeds got there).

The thesis's evaluation (`evaluation`, optional): every `every` episodes a copy of the agent
is tested greedily with learning paused (`experiments.evaluation.probe`; the controller, which
has no greedy mode and no exploration once identified, by a copy running its own trials) on
`episodes` standardised episodes (`Resets` of the stream `(seed, k, "evaluation")`, the same
at every evaluation and for every agent at k) of a `ScoredAdvection`, scored by the thesis's
test reward exp(-|a - a_opt|) summed over each episode; each result is its trial's
`evaluation`, beside the learning record, which it leaves as it was. The copy with the best
evaluation so far is kept (the thesis's saved best model) and, at the end, tested on
`test_episodes` other standardised episodes (`(seed, k, "test")`, the thesis's 100): its test
reward per episode, its cost reduction and the interactions at which it was found are the
run's `best_model`, and the summary's best-model columns.
"""

from __future__ import annotations

import copy
from functools import partial
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from hierarl.activities import HierarchicalQ
from hierarl.agent import AgentFactory
from hierarl.approximators import ObliqueLinearTree, TileCoder
from hierarl.baselines.sb3 import CHECKPOINT_MODULES, SB3
from hierarl.baselines.sb3_flow import SB3Flow
from hierarl.domains.advection.controller import CancellingController
from hierarl.domains.advection.hierarchies import cancel, flow_qspec
from hierarl.domains.advection.reward_spec import FlowRewardSpec
from hierarl.domains.advection.scored import ScoredAdvection
from hierarl.domains.advection.spec import AdvectionSpec
from hierarl.domains.advection.world import Advection
from hierarl.domains.spec import SpecModel as _Spec
from hierarl.errors import HierarlError, SpecError
from hierarl.experiments.document import Document, Table, TableCell, Text
from hierarl.experiments.evaluation import Resets, probe
from hierarl.experiments.procedures import CellModel, Procedure, Summary
from hierarl.experiments.progress import Progress
from hierarl.experiments.seeds import SeedCount, entropy, generator, stream
from hierarl.experiments.spec import BaselineSpec
from hierarl.experiments.stats import mean_interval
from hierarl.experiments.store import RunStore
from hierarl.experiments.trials import TrialRun, block_means
from hierarl.state import MappedState

__all__ = ["ShapeSpec", "QSettings", "FlowPPOSpec", "FlowEvaluation", "FlowControlSpec", "FlowCell",
           "FlowShapesProcedure", "FLOW_SHAPES"]

CONTROLLER = "controller"  # the label of the model-based controller's cells


class ShapeSpec(FlowRewardSpec):
    """One learner: its algorithm and its reward (`FlowRewardSpec`: a Table 3.1 shape with
    optional shaping terms)."""

    algorithm: Literal["Q", "PPO"] = "Q"
    """Our one-activity Q-learner, or SB3 PPO with a continuous actuator (`SB3Flow`)."""

    def build(self, world: Advection, gamma: float,  # type: ignore[override]
              rng: np.random.Generator | None = None) -> Any:
        """The learner's reward for `world` (`FlowRewardSpec.for_world`)."""
        return self.for_world(world, gamma, rng)


class QSettings(_Spec):
    """The Q-learners' settings (top-level fields of a spec file)."""

    approximator: Literal["tree", "tiles"] = "tree"
    """Per actuator level an `ObliqueLinearTree`, or a CMAC `TileCoder` (`_tile_coder`)."""
    alpha: float = Field(0.1, gt=0, le=1)
    gamma: float = Field(0.0, ge=0, le=1)
    epsilon: float = Field(0.1, ge=0, le=1)
    final_epsilon: float = Field(0.01, ge=0, le=1)

    def learner(self, shape: ShapeSpec, world: Advection, trials: int,
                rng: np.random.Generator | None = None) -> HierarchicalQ:
        """`Cancel` under `flow_qspec` with `shape`'s reward (`rng`: its curiosity networks'),
        epsilon decaying over `trials`."""
        approximator = _tile_coder(world) if self.approximator == "tiles" else ObliqueLinearTree
        qspec = flow_qspec(shape.build(world, self.gamma, rng), approximator=approximator,
                           alpha=self.alpha, gamma=self.gamma, epsilon=self.epsilon,
                           final_epsilon=self.final_epsilon, decay_trials=trials)
        return HierarchicalQ(cancel(world), qspec)


def _tile_coder(world: Advection) -> Any:
    """A `TileCoder` factory (10 tilings x 4 bins, 2^18 hashed weights) over the bounds of
    `Cancel`'s mapped state (the world's variables, the cost as over- and undershoot of 0)."""
    mapped = MappedState(world.space, ["cost"])
    bounds = {v.name: (v.low, v.high) for v in world.space}
    cost = bounds["cost"]
    bounds.update(cost_over=(0.0, cost[1]), cost_under=(0.0, cost[1]))
    low, high = zip(*(bounds[n] for n in mapped.feature_names))
    return partial(TileCoder, n_tilings=10, bins=4, low=list(low), high=list(high),
                   memory_size=1 << 18)


class FlowPPOSpec(BaselineSpec):
    """The PPO learners' settings: `SB3`'s fields and the channels PPO collects from."""

    n_envs: Optional[int] = Field(None, ge=1)
    """`SB3Flow.n_envs` (None: 1, one channel, as before the field existed)."""

    def build(self) -> SB3:
        return SB3(**self.model_dump(exclude={"kind", "n_envs"}))


class FlowEvaluation(_Spec):
    """The thesis's evaluation of a run (see the module docstring)."""

    every: int = Field(ge=1)
    """Episodes between evaluations (an evaluation after every `every`-th episode)."""
    episodes: int = Field(5, ge=1)
    """Standardised episodes per evaluation (SB3's `EvalCallback` default, 5)."""
    test_episodes: int = Field(100, ge=1)
    """Standardised episodes of the best model's final test (the thesis's 100)."""


class FlowControlSpec(QSettings):
    """The experiment: a world, learners by reward shape, the controller, budgets, seeds."""

    procedure: Literal["flow-shapes"] = "flow-shapes"
    name: str
    world: AdvectionSpec = AdvectionSpec()
    learners: dict[str, ShapeSpec] = Field(min_length=1)
    controller: bool = True
    trials: int = Field(200, ge=1)
    block: int = Field(10, ge=1)
    budgets: list[Annotated[int, Field(ge=1)]] = Field([50, 200], min_length=1)
    """Episode budgets for the "best model" columns (the thesis's 6 and 10 million steps)."""
    seeds: SeedCount = 5
    seed: int = Field(0, ge=0)
    ppo: FlowPPOSpec = FlowPPOSpec(algorithm="PPO")
    """The PPO learners' settings (`SB3`'s fields); their reward is the learner's shape."""
    evaluation: Optional[FlowEvaluation] = None
    """The thesis's periodic greedy evaluation and best-model test (None: none)."""

    @model_validator(mode="after")
    def _valid(self) -> "FlowControlSpec":
        if self.ppo.algorithm != "PPO":
            raise ValueError(f"ppo.algorithm must be 'PPO' (the learners with algorithm = "
                             f"\"PPO\" act on a continuous actuator), got "
                             f"{self.ppo.algorithm!r}")
        if CONTROLLER in self.learners:
            raise ValueError(f"learners.{CONTROLLER}: the name is the model-based controller's "
                             f"(see `controller`); name the learner otherwise")
        return self

    def left_out(self) -> dict[str, str]:
        """Learners that cannot run here (PPO without the extra), with what installs them."""
        hint = BaselineSpec.missing()
        return {label: hint for label, shape in self.learners.items()
                if shape.algorithm == "PPO" and hint is not None}

class FlowCell(CellModel):
    """One run: an agent (a learner's shape with its settings, or the controller) for
    `trials` episodes of `world` on seed index `index` of the experiment seed `seed`."""

    label: str
    shape: Optional[ShapeSpec] = None
    """None: the model-based controller."""
    q: Optional[QSettings] = None
    ppo: Optional[FlowPPOSpec] = None
    world: AdvectionSpec
    trials: int
    seed: int
    index: int
    evaluation: Optional[FlowEvaluation] = None

    @classmethod
    def of(cls, spec: FlowControlSpec, label: str, index: int) -> "FlowCell":
        """Agent `label` of `spec` (a learner, or the controller) on seed index `index`, with
        only the settings its agent uses."""
        shape = spec.learners.get(label)
        q = QSettings(**spec.model_dump(include=set(QSettings.model_fields)))
        return cls(label=label, shape=shape, world=spec.world, trials=spec.trials,
                   seed=spec.seed, index=index, evaluation=spec.evaluation,
                   q=q if shape and shape.algorithm == "Q" else None,
                   ppo=spec.ppo if shape and shape.algorithm == "PPO" else None)

    def stored_config(self) -> dict:
        return {"procedure": "flow-shapes", **self.model_dump(mode="json", exclude_none=True)}

    def agent(self, world: Advection) -> AgentFactory:
        if self.shape is None:
            return CancellingController()
        rng = (np.random.default_rng(stream(self.seed, self.index, "curiosity"))
               if self.shape.curiosity is not None else None)
        if self.ppo is not None:
            return SB3Flow(**self.ppo.model_dump(exclude={"kind", "n_envs"}),
                           n_envs=self.ppo.n_envs or 1,
                           reward=self.shape.build(world, self.ppo.gamma, rng))
        return self.q.learner(self.shape, world, self.trials, rng)

    resumable: ClassVar[bool] = True  # a PPO run of a million interactions: ~13 CPU-min

    def execute(self, records: list[dict], keep: bool = False,
                progress: Progress | None = None) -> tuple[dict, None]:
        """Run the episodes (and the evaluation); with `progress`, continue from its saved
        state and save the run and its best model so far as it goes (`engine`)."""
        saved = progress.load(tuple, self._trusted) if progress is not None else None
        if saved is not None:
            run, test = saved
            records.extend(run.records)
        else:
            world = self.world.build()
            run = TrialRun(world, self.agent(world), self.trials,
                           entropy(self.seed, self.index), max_steps=world.episode_steps,
                           config={"label": self.label})
            test = _Test(self, world) if self.evaluation is not None else None
        run.records = records
        error = None
        try:
            while not run.done:
                record = run.step()
                if test is not None and len(records) % self.evaluation.every == 0:
                    record["evaluation"] = test.evaluate(run.agent, len(records))
                if progress is not None and not run.done:
                    progress.save((run, test), len(records))
        except HierarlError as exc:  # a diverging learner: a result, with its episodes
            error = f"{type(exc).__name__} in episode {len(records)}: {exc}"
        summary = {"episodes": len(records), "error": error}
        if test is not None and test.best is not None:
            summary["best_model"] = test.test_best()
        return summary, None

    @property
    def _trusted(self) -> tuple[str, ...]:
        """The modules a saved state of this cell holds classes of beyond hierarl's agents and
        worlds: this procedure's and the evaluation's, and for PPO torch and SB3."""
        ours = (__name__, "hierarl.experiments.evaluation")
        return ours + (CHECKPOINT_MODULES if self.ppo is not None else ())

    @property
    def channels(self) -> int:
        """World channels an episode steps (PPO's `n_envs`): interactions per world step."""
        return (self.ppo.n_envs or 1) if self.ppo is not None else 1


class _Test:
    """The thesis's evaluation of one cell's run: the standardised episodes, the copy of the
    agent with the best evaluation so far, and its final test (see the module docstring)."""

    def __init__(self, cell: FlowCell, world: Advection):
        spec, k = cell.evaluation, cell.index
        self.world, self.steps = ScoredAdvection.of(world), world.episode_steps
        self.interactions = world.episode_steps * cell.channels
        self.evaluations = Resets(spec.episodes, tuple(entropy(cell.seed, k, "evaluation")))
        self.tests = Resets(spec.test_episodes, tuple(entropy(cell.seed, k, "test")))
        self.ties = generator(cell.seed, k, "test-ties")
        self.best: tuple[float, int, Any] | None = None  # (score, episodes, agent copy)

    def _probe(self, agent: Any, starts: Resets) -> dict:
        return probe(agent, self.world, starts, max_steps=self.steps, rng=self.ties,
                     learn=not hasattr(agent, "evaluate"))

    def evaluate(self, agent: Any, episodes: int) -> dict:
        """Test a copy of `agent` after `episodes` episodes; keep it if it is the best yet."""
        result = self._probe(agent, self.evaluations)
        score = result["measure"]["test_reward"]
        if self.best is None or score > self.best[0]:
            self.best = (score, episodes, copy.deepcopy(agent))
        return result

    def test_best(self) -> dict:
        """The best model: when it was found, its evaluation, and its final test."""
        score, episodes, agent = self.best
        return {"episodes": episodes, "interactions": episodes * self.interactions,
                "evaluation": score, "test": self._probe(agent, self.tests)}


class FlowShapesProcedure(Procedure):
    """`FlowControlSpec` -> one `FlowCell` per agent x seed index."""

    name = "flow-shapes"
    spec_model = FlowControlSpec

    def cells(self, spec: FlowControlSpec) -> list[FlowCell]:
        """The learners not left out, then the controller; each over the seed indices."""
        labels = [label for label in spec.learners if label not in spec.left_out()]
        return [FlowCell.of(spec, label, k) for label in labels + [CONTROLLER] * spec.controller
                for k in range(spec.seeds)]

    def summarize(self, spec: FlowControlSpec, out: Path) -> Summary:
        """The reward-shape table; a run that failed (in the learner or the engine) counts
        with the episodes it finished, and its agent's label says how many failed."""
        store, steps = RunStore(out), spec.world.build().episode_steps
        runs: dict[str, list[_Run]] = {}
        channels = {cell.label: cell.channels for cell in self.cells(spec)}
        for cell in self.cells(spec):
            record = store.record(cell.run_id)
            if record is None or record.status not in ("complete", "failed"):
                continue
            failed = record.status == "failed"
            error = record.problem if failed else record.summary["error"]
            curve = [t["measure"]["cost_reduction"] for t in record.trials]
            best = None if failed else record.summary.get("best_model")
            runs.setdefault(cell.label, []).append((curve, error, best))
        if not runs:
            raise SpecError(f"no finished run of {spec.name!r} in {out}")
        data = {"episode_steps": steps, "left_out": spec.left_out(),
                "agents": {label: _entry(spec, steps * channels[label], mine)
                           for label, mine in runs.items()}}
        return Summary(self.document(spec, data), data)

    def document(self, spec: FlowControlSpec, data: dict) -> Document:
        return _document(spec, data)


_Run = tuple[list[float], Optional[str], Optional[dict]]
"""One finished run: its cost reduction per episode, its error, its best model's test."""


def _entry(spec: FlowControlSpec, steps: int, runs: list[_Run]) -> dict:
    """One agent's row as data: runs, failures, and the intervals over its measured seeds
    (`steps`: interactions per episode, the world's steps times PPO's channels)."""
    measured = [curve for curve, _, _ in runs if curve]  # a run that failed at once has none
    entry: dict[str, Any] = {"runs": len(runs),
                             "failed": sum(e is not None for _, e, _ in runs),
                             "measured": len(measured)}
    if not measured:
        return entry
    tested = [best for _, _, best in runs if best is not None]
    if tested:  # the thesis's best models, tested on its metric
        test = [b["test"]["measure"] for b in tested]
        rewards = [m["test_reward"] for m in test]
        entry["best_model"] = {  # the thesis's tables give mean +- sd over seeds: so do we
            "test_reward": {**mean_interval(rewards, spec.seed),
                            "sd": float(np.std(rewards, ddof=1)) if len(rewards) > 1 else 0.0},
            "cost_reduction": mean_interval([m["cost_reduction"] for m in test], spec.seed),
            "interactions": mean_interval([b["interactions"] for b in tested], spec.seed),
            "runs": len(tested), "mode": tested[0]["test"]["test"]}
    entry["best"] = {str(b): mean_interval([max(block_means(c[:b], spec.block))
                                            for c in measured], spec.seed)
                     for b in spec.budgets}
    last = spec.budgets[-1]
    entry["interactions_to_best"] = mean_interval(
        [(int(np.argmax(block_means(c[:last], spec.block))) + 1) * spec.block * steps
         for c in measured], spec.seed)
    for level in (50, 95):  # interactions to the end of the first block at >= level %
        firsts = [next((b for b, v in enumerate(block_means(c, spec.block))
                        if v >= level / 100), None) for c in measured]
        got = [(b + 1) * spec.block * steps for b in firsts if b is not None]
        entry[f"interactions_to_{level}"] = mean_interval(got, spec.seed) if got else None
        entry[f"reached_{level}"] = len(got)
    return entry


def _text(interval: dict, fmt: str) -> str:
    """A mean with its interval (just the value for one seed)."""
    if interval["n"] == 1:
        return f"{interval['mean']:{fmt}}"
    return TableCell.interval(interval, fmt).text


def _document(spec: FlowControlSpec, data: dict) -> Document:
    steps = data["episode_steps"]
    tested = [f"best model: test reward per episode (0..{steps}), mean ± sd",
              "its cost reduction",
              "interactions to the best model"] if spec.evaluation is not None else []
    columns = (["agent"] + [f"best within {b} episodes" for b in spec.budgets]
               + [f"interactions to it ({spec.budgets[-1]})", "interactions to 50 %",
                  "interactions to 95 %"] + tested)
    table = Table(f"{spec.name}: fraction of the oracle's cost reduction, best block mean of "
                  f"{spec.block} episodes", columns)
    for label, e in data["agents"].items():
        row: list[Any] = [label + (f" ({e['failed']}/{e['runs']} runs diverged or failed)"
                                   if e["failed"] else "")]
        if not e["measured"]:
            table.rows.append(row + ["-"] * (len(columns) - 1))
            continue
        row += [TableCell(_text(e["best"][str(b)], ".3f"), f"{label}.best.{b}")
                for b in spec.budgets]
        row.append(TableCell(_text(e["interactions_to_best"], ",.0f"),
                             f"{label}.interactions_to_best"))
        for level in (50, 95):
            got = e[f"interactions_to_{level}"]
            row.append(TableCell(f"{_text(got, ',.0f')} ({e[f'reached_{level}']}/"
                                 f"{e['measured']} seeds)" if got
                                 else f"never (0/{e['measured']})",
                                 f"{label}.interactions_to_{level}"))
        if tested:
            row += _best_model_cells(label, e.get("best_model"))
        table.rows.append(row)
    channels = spec.ppo.n_envs or 1
    ppo = (f" (PPO steps {channels} channels at once: {steps * channels} interactions per "
           f"episode)" if channels > 1 and any(s.algorithm == "PPO"
                                               for s in spec.learners.values()) else "")
    intro = (f"{spec.trials} episodes of {steps} steps per run{ppo}, "
             f"{spec.seeds} seed(s); mean over seeds [95 % bootstrap CI].")
    blocks = [Text("h1", spec.name), Text("p", intro), table]
    if spec.evaluation is not None:
        ev = spec.evaluation
        blocks.append(Text("p", (
            f"Best model (the thesis's evaluation): every {ev.every} episodes a copy is "
            f"tested greedily, learning paused (the controller: a copy running its own "
            f"trials), on {ev.episodes} standardised episodes; the copy with the highest "
            f"test reward exp(-|a - a_opt|) summed per episode is kept and finally tested on "
            f"{ev.test_episodes} other standardised episodes.")))
    if data["left_out"]:
        blocks.append(Text("p", f"Left out (Stable-Baselines3 is not installed): "
                           f"{', '.join(data['left_out'])}; install it with "
                           f"{next(iter(data['left_out'].values()))}"))
    return Document(spec.name, blocks)


def _best_model_cells(label: str, best: Optional[dict]) -> list[Any]:
    """The best-model columns of one agent's row ("-" where its runs were not evaluated)."""
    if best is None:
        return ["-"] * 3
    r = best["test_reward"]  # mean +- sd [95 % CI]: the thesis's tables give mean +- sd
    text = (f"{r['mean']:.1f} ± {r['sd']:.1f} [{r['low']:.1f}, {r['high']:.1f}]" if r["n"] > 1
            else f"{r['mean']:.1f}")
    return [TableCell(text, f"{label}.best_model.test_reward"),
            TableCell(_text(best["cost_reduction"], ".3f"),
                      f"{label}.best_model.cost_reduction"),
            TableCell(_text(best["interactions"], ",.0f"), f"{label}.best_model.interactions")]


FLOW_SHAPES = FlowShapesProcedure()
