"""hierarl: hierarchical activity learning and planning.

Declare a hierarchy of goal-parameterized Q-learners over a simulated world, run learning trials,
and measure efficiency (primitive steps used / minimum steps needed), after Utgoff & Cohen (1998).

`import hierarl as hr` imports nothing heavy: every public name below is imported on first use
(a module `__getattr__`, PEP 562), and every registered world class is found by its name
(`hr.GripperBlock`, or a third-party domain's) through the domain registry.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS: dict[str, str] = {}
for _module, _names in {
    "hierarl.activities": (
        "Activity", "ActivityLearner", "Binding", "Delta", "EpsilonGreedy", "Executor", "FlatQ",
        "FlatQAgent", "Exploration", "HierarchicalQ", "Hierarchy", "Maximize", "Minimize",
        "Param", "PersistentExecutor", "QSpec", "SarsaLambda", "SarsaLambdaAgent", "Softmax",
        "StepwiseExecutor"),
    "hierarl.agent": ("Agent", "AgentFactory", "GoalAgent", "Trained", "TrialOutcome"),
    "hierarl.domains": ("Domain", "declared_table", "make_world", "register_domain",
                        "world_names"),
    "hierarl.domains.advection": ("CancellingController", "DisplacementConservation",
                                  "ScoredAdvection", "VecAdvection"),
    "hierarl.baselines.flow_vec_env": ("AdvectionVecEnv",),
    "hierarl.shaping": ("HyperbolicReward", "RandomNetworkDistillation"),
    "hierarl.domains.navigation": ("LatticePlanner",),
    "hierarl.approximators": ("LinearLMS", "ObliqueLinearTree", "Table"),
    "hierarl.baselines": ("SB3", "SB3Agent", "SB3Flow", "SB3FlowAgent"),
    "hierarl.baselines.dqn_joints": ("DQNJoints", "DQNJointsAgent"),
    "hierarl.errors": ("DivergenceError", "HierarchyError", "HierarlError", "PlanningError",
                       "SpecError", "WorldError"),
    "hierarl.experiments.trials": ("TrialRun", "TrialsResult", "block_means", "run_trials"),
    "hierarl.experiments.plots": ("plot_efficiency",),
    "hierarl.experiments.spec": ("ExperimentSpec", "load_spec", "expand"),
    "hierarl.experiments.procedures": ("Procedure", "load_experiment", "run_experiment"),
    "hierarl.experiments.document": ("Document",),
    "hierarl.experiments.callbacks": ("Callback",),
    "hierarl.experiments.compare": ("ComparisonSpec", "load_comparison", "run_comparison"),
    "hierarl.experiments.report": ("write_report",),
    "hierarl.planner": ("DifferenceTable", "GoalRegion", "HierarchicalPlanner", "MeansEnds",
                        "Plan", "Planner", "PlanLibrary", "PlannerAgent"),
    "hierarl.state": ("MappedState", "StateSpace", "StateVar"),
    "hierarl.worlds": ("Effector", "Element", "World"),
    "hierarl.planner.plan_learned": ("InducedPolicy", "PlanLearned", "PlanLearnedAgent"),
    "hierarl.planner.planned_activity": ("Plans",),
}.items():
    _EXPORTS.update(dict.fromkeys(_names, _module))

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    elif importlib.util.find_spec(f"{__name__}.{name}") is not None:  # a subpackage: hr.worlds
        value = importlib.import_module(f"{__name__}.{name}")
    else:  # a registered world class (`hr.GripperBlock`), or an AttributeError naming them
        try:
            value = getattr(importlib.import_module("hierarl.worlds"), name)
        except AttributeError:
            raise AttributeError(f"module 'hierarl' has no attribute {name!r}") from None
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # for type checkers and IDEs: the names __getattr__ serves
    from hierarl.activities import (Activity, ActivityLearner, Binding, Delta, EpsilonGreedy,
                                    Executor, Exploration, FlatQ, FlatQAgent, HierarchicalQ,
                                    Hierarchy, Maximize, Minimize, Param, PersistentExecutor,
                                    QSpec, SarsaLambda, SarsaLambdaAgent, Softmax,
                                    StepwiseExecutor)
    from hierarl.agent import Agent, AgentFactory, GoalAgent, Trained, TrialOutcome
    from hierarl.approximators import LinearLMS, ObliqueLinearTree, Table
    from hierarl.baselines import SB3, SB3Agent, SB3Flow, SB3FlowAgent
    from hierarl.baselines.dqn_joints import DQNJoints, DQNJointsAgent
    from hierarl.domains import Domain, declared_table, make_world, register_domain, world_names
    from hierarl.baselines.flow_vec_env import AdvectionVecEnv
    from hierarl.domains.advection import (CancellingController, DisplacementConservation,
                                           ScoredAdvection, VecAdvection)
    from hierarl.shaping import HyperbolicReward, RandomNetworkDistillation
    from hierarl.domains.gripper import GripperBlock
    from hierarl.domains.navigation import LatticePlanner
    from hierarl.errors import (DivergenceError, HierarchyError, HierarlError, PlanningError,
                                SpecError, WorldError)
    from hierarl.experiments.compare import ComparisonSpec, load_comparison, run_comparison
    from hierarl.experiments.plots import plot_efficiency
    from hierarl.experiments.report import write_report
    from hierarl.experiments.spec import ExperimentSpec, expand, load_spec
    from hierarl.experiments.callbacks import Callback
    from hierarl.experiments.document import Document
    from hierarl.experiments.procedures import Procedure, load_experiment, run_experiment
    from hierarl.experiments.trials import TrialRun, TrialsResult, block_means, run_trials
    from hierarl.planner import (DifferenceTable, GoalRegion, HierarchicalPlanner, MeansEnds,
                                 Plan, Planner, PlanLibrary, PlannerAgent)
    from hierarl.planner.plan_learned import InducedPolicy, PlanLearned, PlanLearnedAgent
    from hierarl.planner.planned_activity import Plans
    from hierarl.state import MappedState, StateSpace, StateVar
    from hierarl.worlds import Effector, Element, World
