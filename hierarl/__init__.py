"""hierarl: hierarchical activity learning and planning.

Declare a hierarchy of goal-parameterized Q-learners over a simulated world, run learning trials,
and measure efficiency (primitive steps used / minimum steps needed), after Utgoff & Cohen (1998).
"""

from hierarl.activities import (Activity, ActivityLearner, Binding, Delta, EpsilonGreedy, FlatQ,
                                Executor, Exploration, Hierarchy, Maximize, Minimize, Param,
                                PersistentExecutor, QSpec, Softmax, StepwiseExecutor,
                                TrialOutcome)
from hierarl.approximators import LinearLMS, ObliqueLinearTree, Table
from hierarl.baselines import SB3Agent, SB3FlowAgent
from hierarl.errors import (DivergenceError, HierarchyError, HierarlError, PlanningError,
                            SpecError, WorldError)
from hierarl.experiments import (TrialRun, TrialsResult, block_means, plot_efficiency,
                                 run_trials)
from hierarl.experiments.agents import PlannerFactory
from hierarl.planner import (DifferenceTable, HierarchicalPlanner, MeansEnds, Plan, PlanLibrary,
                             PlannerAgent, declared_table)
from hierarl.planner import GoalRegion
from hierarl.state import MappedState, StateSpace, StateVar
from hierarl.worlds import Effector, GripperBlock, World

__version__ = "0.1.0"

__all__ = [
    "Activity", "ActivityLearner", "Binding", "Delta", "EpsilonGreedy", "Executor", "FlatQ",
    "Exploration", "Hierarchy", "Maximize", "Minimize", "Param", "PersistentExecutor", "QSpec",
    "Softmax", "StepwiseExecutor", "TrialOutcome",
    "LinearLMS", "ObliqueLinearTree", "Table",
    "SB3Agent", "SB3FlowAgent",
    "DivergenceError", "HierarchyError", "HierarlError", "PlanningError", "SpecError",
    "WorldError",
    "TrialRun", "TrialsResult", "block_means", "plot_efficiency", "run_trials",
    "PlannerFactory", "DifferenceTable", "HierarchicalPlanner", "MeansEnds", "Plan",
    "PlanLibrary", "PlannerAgent", "declared_table",
    "GoalRegion",
    "MappedState", "StateSpace", "StateVar",
    "Effector", "GripperBlock", "World",
]
