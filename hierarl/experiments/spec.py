"""Experiment specifications: what to run, as frozen pydantic models loaded from TOML.

Researchers "tinker in specification space" (Utgoff & Cohen 1998): the same hierarchy over many
seeds and many `QSpec` variants. A spec file says it once -- the world, named agents, trials,
block size, seeds and a grid of sweep axes over dotted fields -- and `expand` turns it into one
`RunConfig` per sweep point x agent x seed, each with a stable `run_id`, so that a run store can
recognise finished work and a sweep driver can run each config through the existing `TrialRun`.

Names come from the package's registries (the domains' worlds and hierarchies, `PRESETS`, `CONTROLS`, `MODES`,
`REWARDS`, the `QSpec` field types), so a new entry there is valid in a spec without an edit
here. An invalid spec raises one `SpecError` listing every problem -- file, dotted field, what
was given, what is allowed, and a did-you-mean -- because fixing a long spec one error per run
is slow.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import pickle
import typing
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, Sequence, Union

from pydantic import (BaseModel, Field, SerializeAsAny, TypeAdapter, ValidationError,
                      WrapValidator, create_model, field_validator, model_validator)
from pydantic_core import PydanticCustomError

from hierarl.activities import CONTROLS, FlatQ, HierarchicalQ, Maximize, Minimize, QSpec
from hierarl.activities.sarsa import SarsaLambda
from hierarl.activities.exploration import EpsilonGreedy
from hierarl.activities.learner import PRESETS, REWARDS
from hierarl.approximators import LinearLMS, ObliqueLinearTree, Table
from hierarl import extras
from hierarl.baselines.sb3 import SB3
from hierarl.baselines.sb3_flow import SB3Flow
from hierarl.baselines.dqn_joints import DQNJoints
from hierarl.errors import SpecError
from hierarl.domains import hierarchy_builders, world_specs
from hierarl.domains.registry import did_you_mean as _did_you_mean
from hierarl.agent import AgentFactory
from hierarl.experiments.agents import agent_entry, hierarchy_builder
from hierarl.experiments.callbacks import Callback, CallbackList, Evaluation
from hierarl.experiments.seeds import SeedCount, generator
from hierarl.experiments.store import run_id
from hierarl.experiments.trials import TrialRun
from hierarl.planner import Planner
from hierarl.planner.plan_learned import PlanLearned
from hierarl.planner.planned_activity import Plans
from hierarl.domains.advection.controller import CancellingController
from hierarl.domains.gripper.spec import GripperSpec
from hierarl.domains.navigation.planner import LatticePlanner
from hierarl.domains.spec import SpecModel, WorldSpecModel
from hierarl.domains.advection.reward_spec import FlowRewardSpec
from hierarl.shaping import (COST_SHAPES, CostReward, DistancePotential, HyperbolicReward,
                             PotentialShaping)
from hierarl.worlds.base import World

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser as a package
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = ["SPEC_VERSION", "WorldSpec",
           "ChangeSpec", "EpsilonGreedySpec", "RewardShapeSpec", "QSpecFields",
           "HierarchySpec", "PlannerSpec", "PlanLearnedSpec", "FlatSpec", "BaselineSpec", "AgentSpec", "agent_spec",
           "EvaluationSpec", "ExperimentSpec", "RunConfig",
           "load_spec", "read_toml", "parse_overrides", "expand", "updated", "json_schema"]

__all__ += ["SarsaSpec", "CancellingControllerSpec", "FlowBaselineSpec"]
__all__ += ["DQNJointsSpec"]

SPEC_VERSION = 1
"""Bumped when a change to these models would change what an existing spec file means."""

MAX_CELLS = 100_000
"""The most runs one experiment may expand into (each is a file in its store)."""

APPROXIMATORS = {cls.__name__: cls for cls in (ObliqueLinearTree, LinearLMS, Table)}
"""Approximator factories a spec may name (their class names)."""

_QSPEC_TYPES = typing.get_type_hints(QSpec)
_M = typing.TypeVar("_M", bound=BaseModel)


_Spec = SpecModel


# --- worlds ---------------------------------------------------------------------------------

def _world_entry(value: Any, handler: Any) -> WorldSpecModel:
    """A world entry validated by the model its `kind` names among the registered domains'
    (`hierarl.domains.world_specs`), so that a domain registered from outside the package is
    valid in a spec file without an edit here."""
    if isinstance(value, WorldSpecModel):
        return value
    models = world_specs()
    kind = value.get("kind") if isinstance(value, dict) else None
    if kind is None:
        raise PydanticCustomError("union_tag_not_found", "a world entry needs a kind, one of "
                                  "the registered {kinds}", {"kinds": sorted(models)})
    if kind not in models:  # reported as a bad tag of a union, with the allowed kinds
        raise PydanticCustomError("union_tag_invalid", "unknown world kind {tag}",
                                  {"tag": kind})
    return models[kind].model_validate(value)


WorldSpec = Annotated[SerializeAsAny[WorldSpecModel], WrapValidator(_world_entry)]
"""A world entry of a spec file: the registered model of its `kind`, dumped with its own
fields."""


# --- agents ---------------------------------------------------------------------------------

class _Built(_Spec):
    """Base of the spec models generated from a runtime dataclass by `_spec_of`: the fields
    are the class's own, so `build()` passes them through, each nested spec built first (a
    nested one left out keeps the class's own default), and a spec is refused at load when the
    class refuses its values (the class's `SpecError` is a ValueError, reported at its path)."""

    builds: ClassVar[type]
    nested: ClassVar[frozenset[str]] = frozenset()

    @model_validator(mode="after")
    def _constructible(self) -> "_Built":
        self.build()
        return self

    def build(self) -> Any:
        given = {name: getattr(self, name) for name in type(self).model_fields if name != "kind"}
        return self.builds(**{name: value.build() if isinstance(value, BaseModel) else value
                              for name, value in given.items()
                              if not (value is None and name in self.nested)})


def _spec_of(cls: type, name: str, doc: str, *, kind: str | None = None,
             base: type[_Spec] | None = None, nested: dict[str, tuple[Any, Any]] | None = None,
             exclude: Sequence[str] = (), **class_vars: Any) -> Any:
    """The spec model `name` of the dataclass `cls`: its fields are `cls`'s, with the types and
    defaults the class declares, so that a spec file and the object cannot drift apart (one
    schema per object) -- but for `exclude`d fields (set from code only) and `nested` ones,
    given in a spec file as a nested spec (`field: (annotation, default)`). With `kind` it is
    an agent entry of that tag (`base` default `_BuiltAgent`); `class_vars` set its ClassVars."""
    hints, nested = typing.get_type_hints(cls), nested or {}
    fields: dict[str, Any] = {} if kind is None else {"kind": (Literal[kind], kind)}
    for field in dataclasses.fields(cls):
        if field.name not in exclude:
            default = ... if field.default is dataclasses.MISSING else field.default
            fields[field.name] = nested.get(field.name, (hints[field.name], default))
    model = create_model(name, __base__=base or (_Built if kind is None else _BuiltAgent),
                         __doc__=doc, __module__=__name__, **fields)
    model.builds, model.nested = cls, frozenset(nested)
    for attribute, value in class_vars.items():
        setattr(model, attribute, value)
    return model


EpsilonGreedySpec = _spec_of(EpsilonGreedy, "EpsilonGreedySpec",
                             "`EpsilonGreedy`'s fields; replaces the preset's exploration as a whole.")


class RewardShapeSpec(_Spec):
    """A reward shape from `hierarl.shaping` as a `QSpec` reward: `CostReward(shape, sign,
    scale, offset)` of the distance to the goal, with potential-based shaping by a
    `DistancePotential(potential)` at discount `gamma` added when `potential` > 0 (set
    `gamma` to the activity's own, or the optimal policies are not preserved)."""

    kind: Literal["cost"] = "cost"
    shape: Literal[(*COST_SHAPES, "hyperbolic")] = "gaussian"
    """A `CostReward` shape, or "hyperbolic" (`HyperbolicReward(scale)`: one sign, no offset)."""
    sign: Literal["negative", "positive"] = "negative"
    scale: float = 1.0
    offset: float = 5.0
    potential: float = 0.0
    gamma: float = 1.0

    @model_validator(mode="after")
    def _constructible(self) -> "RewardShapeSpec":
        self.build()  # the shapes' SpecError is a ValueError: reported at this field's path
        return self

    def build(self) -> Any:
        defaults = {n: type(self).model_fields[n].default for n in ("sign", "offset")}
        if self.shape == "hyperbolic" and {n: getattr(self, n) for n in defaults} != defaults:
            raise ValueError("sign, offset: the hyperbolic shape has one sign and no offset; "
                             "leave them at their defaults")
        reward = (HyperbolicReward(self.scale) if self.shape == "hyperbolic" else
                  CostReward(self.shape, self.sign, scale=self.scale, offset=self.offset))
        if self.potential > 0:
            return PotentialShaping(reward, DistancePotential(self.potential), gamma=self.gamma)
        return reward


def _optional(name: str) -> Any:
    """`QSpec`'s own annotation of field `name`, or None (meaning "keep the preset's")."""
    return Union[_QSPEC_TYPES[name], None]


class QSpecFields(_Spec):
    """Overrides of a preset's `QSpec`: a field left out (None) keeps the preset's value."""

    state: _optional("state") = None
    operators: _optional("operators") = None
    approximator: Literal[tuple(APPROXIMATORS)] | None = None
    reward: Literal[tuple(REWARDS)] | RewardShapeSpec | None = None
    terminal_reward: float | None = None
    alpha: float | None = None
    gamma: float | None = None
    exploration: EpsilonGreedySpec | None = None
    patience: int | None = None
    q_limit: float | None = None
    q_bound: float | None = None
    q_bound_trials: int | None = None
    no_progress: _optional("no_progress") = None

    @field_validator("*")
    @classmethod
    def _valid_for_qspec(cls, value: Any, info: Any) -> Any:
        # QSpec validates its fields independently, so one field can be checked on a default
        # QSpec, and its error lands at this field's dotted path
        if value is not None:
            QSpec().replace(**{info.field_name: _qspec_value(info.field_name, value)})
        return value

    def changes(self) -> dict[str, Any]:
        """The given fields as `QSpec.replace` arguments."""
        return {name: _qspec_value(name, getattr(self, name))
                for name in self.model_fields_set if getattr(self, name) is not None}


def _qspec_value(name: str, value: Any) -> Any:
    if name == "approximator":
        return APPROXIMATORS[value]
    if name in ("exploration", "reward") and isinstance(value, (EpsilonGreedySpec,
                                                                RewardShapeSpec)):
        return value.build()
    return value


def _hierarchy_name(name: str) -> str:
    """`name` if it names a hierarchy builder, else a ValueError listing the valid ones."""
    builders = hierarchy_builders()
    if name in builders or (":" in name and not name.startswith("planner:")):
        return name
    raise ValueError(f"unknown hierarchy {name!r}; allowed are {sorted(builders)}, "
                     f"'package.module:function' or 'file.py:function'"
                     f"{_did_you_mean(name, builders)}")


class _AgentSpec(_Spec):
    """Base of the agent entries: each builds its method's `AgentFactory`, once per run."""

    policy_view: ClassVar[bool] = False
    """Whether a comparison keeps the trained agent to draw its policy (a hierarchy's or a
    flat table's greedy choices, a plan-learned agent's induced policy, beside an explained
    plan)."""

    def factory(self, change: "ChangeSpec | None" = None) -> AgentFactory:
        """The agent factory of this entry, for a run whose task changes by `change` (only
        a hierarchy's construction depends on it: it may be rebuilt by another builder)."""
        raise NotImplementedError

    extra: ClassVar[str | None] = None
    """The extra (`hierarl.extras`) the agent needs, if any."""

    trial_cost: ClassVar[float] = 1.0
    """A rough relative CPU cost of one of its trials (about a millisecond on the gripper
    for a planner or a flat table), by which the engine starts the longest runs first
    (`RunConfig.cost`); it orders work and never changes a result."""

    @classmethod
    def missing(cls) -> str | None:
        """None where the agent can run on this install, else the command that installs what
        it needs (a comparison leaves it out instead of failing)."""
        return extras.missing(cls.extra) if cls.extra is not None else None


class HierarchySpec(_AgentSpec):
    """A learning hierarchy: a builder from `AGENTS` (or `module:function`, `file.py:function`),
    run by an executor under a preset `QSpec` with some fields overridden; `plans` names the
    activities learned by planning instead (`hierarl.planner.Plans()`; `["*"]`: all of them),
    the others stay Q-learners."""

    kind: Literal["hierarchy"] = "hierarchy"
    policy_view: ClassVar[bool] = True
    trial_cost: ClassVar[float] = 10.0  # its learners' updates every decision
    name: str = "obtain"
    preset: Literal[tuple(PRESETS)] = "default"
    executor: Literal[tuple(CONTROLS)] = "persistent"
    spec: QSpecFields = QSpecFields()
    plans: list[str] | None = None  # None, not []: a run's id stays what it was without it

    @field_validator("name")
    @classmethod
    def _known_hierarchy(cls, name: str) -> str:
        return _hierarchy_name(name)

    def qspec(self) -> QSpec:
        return PRESETS[self.preset]().replace(**self.spec.changes())

    def factory(self, change: "ChangeSpec | None" = None) -> HierarchicalQ:
        then = change.hierarchy if change is not None else None
        return HierarchicalQ(hierarchy_builder(self.name), self.qspec(), self.executor,
                             retarget_builder=hierarchy_builder(then) if then else None,
                             learners=_plans(self.plans))


def _plans(names: list[str] | None) -> dict[str, Plans]:
    """The `learners` of a hierarchy whose activities `names` ("*": all) learn by planning."""
    return {name: Plans() for name in names or ()}


class _BuiltAgent(_Built, _AgentSpec):
    """An agent entry generated from its factory's dataclass (`_spec_of`)."""

    def factory(self, change: "ChangeSpec | None" = None) -> AgentFactory:
        return self.build()


_EXPLORATION = (Union[EpsilonGreedySpec, None], None)

PlannerSpec = _spec_of(Planner, "PlannerSpec", """The planner agent in one of its modes
(`planner:MODE`); `goal` is what every trial plans toward (default: the world's default goal),
e.g. Obtain's goal in the fetch world, to train a planner on one task before a change.""",
                       kind="planner")

PlanLearnedSpec = _spec_of(PlanLearned, "PlanLearnedSpec", """The plan-learned agent
(`plan-learned:TABLE`, `PlanLearned`): plans with a declared, model-derived or learned table
and acts from the decision tree induced from its plans where a leaf's `purity` and `support`
say it is confident.""", kind="plan-learned", policy_view=True)

FlatSpec = _spec_of(FlatQ, "FlatSpec", """The flat tabular Q-learning baseline (`FlatQ`): no
hierarchy, primitive effectors.""", kind="flat", nested={"exploration": _EXPLORATION},
                    exclude=["reward"], policy_view=True)

SarsaSpec = _spec_of(SarsaLambda, "SarsaSpec", """The flat tabular Sarsa(lambda) learner
(`SarsaLambda`, Konidaris & Barto's): FlatQ's fields (exploration left out is SarsaLambda's
own, the paper's epsilon 0.01), the trace decay `lam` and the reward of the step that reaches
the goal (`goal_reward`; None: the step cost).""", kind="sarsa", base=FlatSpec,
                     nested={"exploration": _EXPLORATION}, exclude=["reward", "initializer"])

BaselineSpec = _spec_of(SB3, "BaselineSpec", """A Stable-Baselines3 agent (`SB3`, the
`baselines` extra): DQN or PPO through the Gymnasium adapter. `missing()` says what to install
where the extra is absent, so that a comparison can leave the agent out instead of failing.""",
                        kind="sb3", extra="baselines", trial_cost=1000.0)

FlowBaselineSpec = _spec_of(SB3Flow, "FlowBaselineSpec", """Stable-Baselines3 on a flow world
(`SB3Flow`): PPO with a continuous actuator (or, with `continuous = false`, DQN or PPO over the
levels) rewarded by a cost `reward` shape (`kind = "cost"`) or any flow reward
(`FlowRewardSpec`: every Table 3.1 shape, continuity, belief, curiosity; built by each agent for
its world); left out where the extra is missing.""",
                            kind="sb3-flow", base=BaselineSpec,
                            nested={"reward": (Annotated[Union[RewardShapeSpec, FlowRewardSpec],
                                                         Field(union_mode="left_to_right")],
                                               RewardShapeSpec())})

LatticePlannerSpec = _spec_of(LatticePlanner, "LatticePlannerSpec", """The go-to-goal planner
of `Navigation` (`LatticePlannerAgent`): pose-lattice shortest paths over the obstacles present
now, replanning when one appears.""", kind="lattice-planner")

CancellingControllerSpec = _spec_of(CancellingController, "CancellingControllerSpec", """The
model-based controller of `Advection` (`CancellingController`, the planner's counterpart
there): identifies delay and gain by least squares, then cancels.""",
                                    kind="cancelling-controller")

DQNJointsSpec = _spec_of(DQNJoints, "DQNJointsSpec", """The curriculum thesis's DQN with one
3-way head per joint (`DQNJoints`, numpy: no extra), on a planar arm.""", kind="dqn-joints",
                         trial_cost=10.0)  # ~11 ms per 50-step trial (bench_dqn_joints.py)


AgentSpec = Annotated[Union[HierarchySpec, PlannerSpec, FlatSpec, SarsaSpec, BaselineSpec,
                            LatticePlannerSpec, CancellingControllerSpec, FlowBaselineSpec,
                            PlanLearnedSpec, DQNJointsSpec],
                      Field(discriminator="kind")]

_AGENT_SPEC = TypeAdapter(AgentSpec)


def agent_spec(name: str, **hierarchy: Any) -> "AgentSpec":
    """The validated spec entry of the agent `name` (`hierarl trials --agent NAME`: a
    hierarchy, `planner:MODE`, `flat`, `sarsa`, `sb3:ALGORITHM`, ...), so that the command
    line builds the factory a spec file would; `hierarchy` holds a hierarchy's `preset` and
    `executor`. `SpecError` names the agent, the field and what is allowed."""
    try:
        return _AGENT_SPEC.validate_python(agent_entry(name, **hierarchy))
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(map(str, e['loc'][1:])) or 'kind'}: {e['msg']}" for e in exc.errors())
        raise SpecError(f"agent {name!r}: {problems}") from None


# --- experiments ----------------------------------------------------------------------------

class ChangeSpec(_Spec):
    """A change of task during a run, at trial `at` (the adaptation experiments): from then on
    trials run on `world` (default: unchanged) toward `goal` (default: the hierarchy's own
    root goal, or the world's default goal for planners and flat learners).

    What each agent keeps is the point of the experiment (see `TrialRun.retarget`): a
    hierarchy is rebuilt over the new world -- by `hierarchy`, another builder, when the new
    goal needs activities the old one lacks -- and takes over every learned Q function whose
    activity it still has; a planner or a flat learner keeps everything it learned.
    `goal` values are numbers or "max"/"min" (the variable's bound).
    """

    name: str
    at: int = Field(ge=1)
    kind: Literal["goal", "world", "obstruction"] = "goal"
    world: WorldSpec | None = None
    goal: dict[str, Union[float, Literal["max", "min"]]] | None = None
    hierarchy: str | None = None
    description: str = ""

    @field_validator("hierarchy")
    @classmethod
    def _known_hierarchy(cls, name: str | None) -> str | None:
        return name if name is None else _hierarchy_name(name)



class EvaluationSpec(_Spec):
    """Periodic tests during a run (`callbacks.Evaluation`): every `every` trials, `episodes`
    test episodes from start states drawn once per run, by a copy of the agent -- greedy with
    learning paused, or exploring and learning within each episode with `learn = true` (for an
    agent without a greedy mode) -- recorded in that trial's record as `evaluation`."""

    every: int = Field(ge=1)
    episodes: int = Field(20, ge=1)
    learn: bool = False


class ExperimentSpec(_Spec):
    """A whole experiment: every agent runs `trials` trials on `world` for each of `seeds`
    seeds (0 .. seeds-1) at every point of the `sweep` grid.

    Seed k of the experiment draws from `SeedSequence([seed, k])`: every agent and every sweep
    point sees the same start states at seed k (common random numbers, so differences between
    agents are not luck of the draw), and a run's numbers depend only on its own config, never
    on its position in the sweep, the backend or the order of completion. Change `seed` for an
    independent replicate of the whole experiment.

    `sweep` maps a dotted field of this spec (e.g. "agents.q.spec.alpha") to the values it
    takes; the grid is their product.

    `milestone` (a trial count ending a block) adds a table to the summary: how far each
    configuration had got by then (the block ending there, IQM over seeds), the trials it
    failed after it, and its learning cost (the steps until it stayed settled).
    """

    procedure: Literal["trials"] = "trials"
    name: str
    world: WorldSpec = GripperSpec()
    agents: dict[str, AgentSpec] = Field(min_length=1)
    trials: int = Field(2000, ge=1)
    block: int = Field(50, ge=1)
    max_steps: int = Field(1000, ge=1)
    seeds: SeedCount = 1
    seed: int = Field(0, ge=0)
    change: ChangeSpec | None = None
    evaluate: EvaluationSpec | None = None
    milestone: int | None = Field(None, ge=1)
    sweep: dict[str, Annotated[list[Any], Field(min_length=1)]] = {}

    @model_validator(mode="after")
    def _milestone_ends_a_block(self) -> "ExperimentSpec":
        m = self.milestone
        if m is not None and (m % self.block or m >= self.trials):
            raise ValueError(f"milestone = {m} must end a block (a multiple of block = "
                             f"{self.block}) below trials = {self.trials}")
        return self

    @model_validator(mode="after")
    def _bounded(self) -> "ExperimentSpec":
        cells = len(self.agents) * self.seeds * math.prod(len(v) for v in self.sweep.values())
        if cells > MAX_CELLS:
            raise ValueError(f"{cells:,} runs (agents x seeds x sweep points); at most "
                             f"{MAX_CELLS:,} per experiment: split it into several specs")
        return self

    @model_validator(mode="after")
    def _change_within_trials(self) -> "ExperimentSpec":
        if self.change is not None and self.change.at >= self.trials:
            raise ValueError(f"change.at = {self.change.at} must be below trials = "
                             f"{self.trials}, or nothing runs after the change")
        return self

    def points(self) -> list[dict[str, Any]]:
        """Every sweep point, as {dotted field: value}; one empty point without a sweep."""
        keys = sorted(self.sweep)
        return [dict(zip(keys, values))
                for values in itertools.product(*(self.sweep[k] for k in keys))]


class RunConfig(_Spec):
    """One run: one agent at one sweep point with one seed, ready to build for `TrialRun`."""

    experiment: str
    label: str
    agent: AgentSpec
    world: WorldSpec
    trials: int
    block: int
    max_steps: int
    seed: int
    base_seed: int = 0
    change: ChangeSpec | None = None
    evaluate: EvaluationSpec | None = None
    point: dict[str, Any] = {}

    def config(self) -> dict[str, Any]:
        """The canonical plain config of the run. The experiment name and block size are left
        out: renaming an experiment or re-blocking its curves must not make finished runs look
        new. The sweep point is kept even where it does not touch this agent, so that every
        point has a run of every agent to compare."""
        return self.model_dump(mode="json", exclude_none=True,
                               include={"label", "agent", "world", "trials", "max_steps", "base_seed",
                                        "change", "evaluate", "point"})

    def stored_config(self) -> dict[str, Any]:
        """The config as a run file's header records it: `config()` with the spec version, so
        that the header's config and seed hash to the run's id (which a reader checks)."""
        return {**self.config(), "spec_version": SPEC_VERSION}

    @property
    def run_id(self) -> str:
        """The run store's id of this config (with the spec version) and seed."""
        return run_id(self.stored_config(), self.seed)

    @property
    def cost(self) -> float:
        """The engine's estimate of this run's compute (`Cell.cost`): trials times its
        agent's `trial_cost`."""
        return self.trials * self.agent.trial_cost

    def build(self) -> tuple[World, AgentFactory, dict[str, Any]]:
        """`(world, factory, kwargs)` for `TrialRun(world, factory, **kwargs)`."""
        world = self.world.build()
        kwargs = {"trials": self.trials, "seed": [self.base_seed, self.seed], "max_steps": self.max_steps,
                  "config": {"label": self.label, "run_id": self.run_id,
                             "experiment": self.experiment, "point": dict(self.point)}}
        return world, self.agent.factory(self.change), kwargs

    def execute(self, records: list[dict], keep: bool = False) -> tuple[dict, bytes | None]:
        """Run this config to the end, appending each trial's record to `records` (the
        engine's `Cell`), with the task changed at `change.at` and the periodic tests of
        `evaluate`. With `keep`, the trained run comes back pickled, for what only a trained
        agent can show (its policy, its tree)."""
        world, factory, kwargs = self.build()
        run = TrialRun(world, factory, **kwargs)
        run.records = records
        callbacks: list[Callback] = []
        if self.change is not None:
            callbacks.append(_TaskChange(self.change))
        if self.evaluate is not None:
            callbacks.append(Evaluation(
                self.evaluate.every, self.evaluate.episodes,
                generator(self.base_seed, self.seed, "evaluation"), learn=self.evaluate.learn))
        summary = run.run(CallbackList(callbacks)).summary(self.block)
        return summary, pickle.dumps(run, pickle.HIGHEST_PROTOCOL) if keep else None


class _TaskChange(Callback):
    """Retargets the run to the changed task once `change.at` trials are done, and marks each
    record's phase ("before" or "after")."""

    def __init__(self, change: ChangeSpec):
        self.change = change

    def on_trial(self, run: TrialRun, record: dict) -> None:
        change = self.change
        record["phase"] = "before" if record["trial"] < change.at else "after"
        if len(run.records) == change.at:
            run.retarget(change.world.build() if change.world is not None else run.world,
                         None if change.goal is None else {
                             k: {"max": Maximize, "min": Minimize}.get(v, v)
                             for k, v in change.goal.items()})


def updated(model: _M, changes: dict[str, Any]) -> _M:
    """`model` with each dotted field of `changes` set (`"agents.q.spec.alpha": 0.1`), each
    model on the way validated with its other fields as they are -- objects, not a dump of
    them, so a value such as an explicit None never turns into a default on the way. Raises
    `SpecError` naming the field for a path that does not exist or a value its field refuses."""
    for dotted, value in changes.items():
        try:
            model = _set(model, dotted.split("."), value)
        except ValidationError as exc:
            problems = "; ".join(f"{'.'.join(map(str, e['loc'])) or dotted}: "
                                 f"{e['msg'].removeprefix('Value error, ')}"
                                 for e in exc.errors())
            raise SpecError(f"{dotted} = {value!r}: {problems}") from None
    return model


def _set(node: Any, path: list[str], value: Any) -> Any:
    """`node` (a model or a dict of them) with `path` inside it set to `value`, revalidated."""
    head, rest = path[0], path[1:]
    if isinstance(node, dict):
        if head not in node:
            raise SpecError(f"{head!r} is not an entry here; entries are {sorted(node)}"
                            f"{_did_you_mean(head, node)}")
        return {**node, head: _set(node[head], rest, value) if rest else value}
    if not isinstance(node, BaseModel) or head not in type(node).model_fields:
        fields = sorted(type(node).model_fields) if isinstance(node, BaseModel) else []
        raise SpecError(f"{head!r} is not a field here; fields are {fields}"
                        f"{_did_you_mean(head, fields)}")
    child = _set(getattr(node, head), rest, value) if rest else value
    fields = {name: getattr(node, name) for name in node.model_fields_set | {head}}
    return type(node).model_validate({**fields, head: child})


def expand(spec: ExperimentSpec) -> list[RunConfig]:
    """One `RunConfig` per sweep point x agent x seed, in that nesting order; each point is
    applied to the validated spec (`updated`), never through a dict round trip."""
    base = spec.model_copy(update={"sweep": {}})
    runs = []
    for point in spec.points():
        at = updated(base, point)
        for label, agent in at.agents.items():
            runs.extend(RunConfig(experiment=at.name, label=label, agent=agent, world=at.world,
                                  trials=at.trials, block=at.block, max_steps=at.max_steps,
                                  seed=seed, base_seed=at.seed, change=at.change,
                                  evaluate=at.evaluate, point=point)
                        for seed in range(at.seeds))
    return runs


def json_schema(model: type[BaseModel] | None = None) -> dict[str, Any]:
    """The JSON schema of a spec file of `model` (default the trials procedure's
    `ExperimentSpec`; `hierarl schema --procedure NAME`), for editors and validators: a world
    entry is one of the registered domains' models, by its `kind`."""
    schema = (model or ExperimentSpec).model_json_schema()
    defs = schema.setdefault("$defs", {})
    models = world_specs()
    for model in models.values():
        own = model.model_json_schema(ref_template="#/$defs/{model}")
        defs.update(own.pop("$defs", {}))
        defs[model.__name__] = own
    defs[WorldSpecModel.__name__] = {
        "oneOf": [{"$ref": f"#/$defs/{m.__name__}"} for m in models.values()],
        "discriminator": {"propertyName": "kind", "mapping": {
            kind: f"#/$defs/{m.__name__}" for kind, m in models.items()}}}
    return schema


# --- loading --------------------------------------------------------------------------------

def parse_overrides(overrides: Sequence[str]) -> dict[str, Any]:
    """`["a.b=v", ...]` as {dotted field: value}; v is a TOML value (`0.1`, `true`, `[1, 2]`,
    `"x"`), `null` for None (what TOML cannot say: an optional field back to unset, e.g.
    `agents.q.spec.gamma=null` for the preset's), or a bare string when it does not parse as
    one (`world.kind=gripper`)."""
    parsed: dict[str, Any] = {}
    for item in overrides:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SpecError(f"override {item!r} is not of the form field.path=value")
        if text.strip() == "null":
            parsed[key] = None
            continue
        try:
            parsed[key] = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            parsed[key] = text.strip()
    return parsed


MAX_SPEC_BYTES = 1 << 20
"""The largest spec file read (1 MiB): a spec is a page of settings, and validating a huge
file of unknown keys would take minutes before the first error."""


def read_toml(path: "str | Path") -> dict[str, Any]:
    """The TOML table in the spec file `path`, or a `SpecError` saying why not: missing, a
    directory, larger than `MAX_SPEC_BYTES`, not UTF-8 text, or not TOML."""
    path = Path(path)
    try:
        if path.is_dir():
            raise SpecError(f"{path}: is a directory; give a spec file (TOML)")
        size = path.stat().st_size
        if size > MAX_SPEC_BYTES:
            raise SpecError(f"{path}: {size:,} bytes; a spec file is at most "
                            f"{MAX_SPEC_BYTES:,} bytes of TOML")
        return tomllib.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise SpecError(f"{path}: cannot read spec ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise SpecError(f"{path}: not a text file (byte {exc.start} is not UTF-8); a spec is "
                        f"a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML ({exc})") from None


def load_spec(path: str | Path, overrides: Sequence[str] = (),
              model: type[_M] = ExperimentSpec) -> _M:  # type: ignore[assignment]
    """The experiment in TOML file `path` (an `ExperimentSpec`, or another spec `model` such
    as a comparison's), with `overrides` (`a.b=v`) applied before validation. Raises one
    `SpecError` listing every problem, including those of each value of each sweep axis."""
    path = Path(path)
    data = _apply(read_toml(path), parse_overrides(overrides))
    problems = _problems(data, path.name, model=model)
    sweep = data.get("sweep") if model is ExperimentSpec else None
    if isinstance(sweep, dict):
        base = {k: v for k, v in data.items() if k != "sweep"}
        for key, values in sweep.items():
            for value in values if isinstance(values, list) else ():
                problems += [f"{line} (in sweep {key!r} = {value!r})"
                             for line in _problems(_apply(base, {key: value}), path.name, key)]
    if problems:
        raise SpecError(f"{len(problems)} problem(s) in spec {path}:\n  " + "\n  ".join(problems))
    return model.model_validate(data)


def _apply(data: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """A copy of `data` with each dotted field set, creating tables on the way (an unknown
    one is then reported as an unknown field, with its did-you-mean)."""
    data = json.loads(json.dumps(data))  # deep copy of plain TOML/JSON data
    for dotted, value in changes.items():
        *parents, last = dotted.split(".")
        node = data
        for part in parents:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[last] = value
    return data


def _problems(data: dict[str, Any], source: str, under: str = "",
              model: type[BaseModel] | None = None) -> list[str]:
    """One line per validation error of `data` as a `model` (default `ExperimentSpec`), only
    those at or under dotted field `under`."""
    model = model or ExperimentSpec
    try:
        model.model_validate(data)
    except ValidationError as exc:
        lines = []
        for error in exc.errors():
            path, line = _describe(error, data, model)
            # under a sweep axis: its own errors, and an unknown table on its way
            if (not under or path == under or path.startswith(under + ".")
                    or (error["type"] == "extra_forbidden" and under.startswith(path + "."))):
                lines.append(f"{source}: {line}")
        return lines
    return []


def _describe(error: dict[str, Any], data: Any, model: type[BaseModel]) -> tuple[str, str]:
    """The dotted path of a pydantic error and a line: given, allowed, did you mean."""
    path, owner, annotation = _locate(error["loc"], data, model)
    kind, given = error["type"], error.get("input")
    if kind == "extra_forbidden":
        key = str(error["loc"][-1])
        allowed = list(owner.model_fields) if isinstance(owner, type) else []
        return path, (f"{path}: unknown field (given {given!r}); allowed fields are {allowed}"
                      f"{_did_you_mean(key, allowed)}")
    if kind in ("literal_error", "union_tag_invalid"):
        choices = _choices(annotation)
        word = error.get("ctx", {}).get("tag", given)
        return path, (f"{path}: given {word!r}; allowed values are {choices}"
                      f"{_did_you_mean(word, choices)}")
    if kind == "missing":
        return path, f"{path}: required field is missing"
    message = error["msg"].removeprefix("Value error, ")
    if isinstance(given, dict):  # a model's own check across its fields: the message names them
        return path, f"{path}: {message}" if path else message
    return path, f"{path}: given {given!r}; {message}"


def _locate(loc: tuple, data: Any, model: type[BaseModel]) -> tuple[str, Any, Any]:
    """Walk a pydantic error location through the data and the models together: the dotted
    path (without the discriminator tags pydantic inserts), the model owning the last element,
    and that element's annotation (for its allowed values)."""
    parts: list[str] = []
    owner: Any = None
    annotation: Any = model
    for element in loc:
        if isinstance(data, dict) and element not in data and data.get("kind") == element:
            continue  # the tag of a discriminated union, not a field
        owner = _resolve(annotation, data)
        parts.append(str(element))
        if isinstance(owner, type) and issubclass(owner, BaseModel):
            field = owner.model_fields.get(str(element))
            annotation = field.annotation if field else None
        elif typing.get_origin(owner) is dict:
            annotation = typing.get_args(owner)[1]
        else:
            annotation = None
        data = data.get(element) if isinstance(data, dict) else None
    return ".".join(parts), owner, annotation


def _members(annotation: Any) -> list[Any]:
    """The non-None alternatives of an (Annotated, optional) union, or the type itself."""
    while typing.get_origin(annotation) is Annotated:
        annotation = typing.get_args(annotation)[0]
    if typing.get_origin(annotation) is Union:
        return [a for a in typing.get_args(annotation) if a is not type(None)]
    return [annotation]


def _resolve(annotation: Any, data: Any) -> Any:
    """The model (or dict type) that `data` is validated as under `annotation`."""
    members = _members(annotation)
    kind = data.get("kind") if isinstance(data, dict) else None
    if len(members) > 1:  # a discriminated union: the member whose kind the data names
        return next((m for m in members if m.model_fields["kind"].default == kind), None)
    if members == [WorldSpecModel]:  # a world entry: the registered model of its kind
        return world_specs().get(kind)
    return members[0] if members else None


def _choices(annotation: Any) -> list[Any]:
    """The allowed values of a Literal field, or the kinds of a discriminated union or of
    the registered world entries."""
    values: list[Any] = []
    if _members(annotation) == [WorldSpecModel]:
        return sorted(world_specs())
    for member in _members(annotation):
        if typing.get_origin(member) is Literal:
            values += typing.get_args(member)
        elif isinstance(member, type) and issubclass(member, BaseModel) and "kind" in member.model_fields:
            values.append(member.model_fields["kind"].default)
    return values


