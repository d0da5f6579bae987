"""hierarl: hierarchical activity learning and planning.

Declare a hierarchy of goal-parameterized Q-learners over a simulated world, run learning trials,
and measure efficiency (primitive steps used / minimum steps needed), after Utgoff & Cohen (1998).
"""

from hierarl.activities import (Activity, ActivityLearner, Binding, Delta, EpsilonGreedy, FlatQ,
                                FlatQAgent, Executor, Exploration, HierarchicalQ, Hierarchy,
                                Maximize, Minimize, Param, PersistentExecutor, QSpec,
                                SarsaLambda, SarsaLambdaAgent, Softmax, StepwiseExecutor)
from hierarl.agent import Agent, AgentFactory, GoalAgent, Trained, TrialOutcome
from hierarl.approximators import LinearLMS, ObliqueLinearTree, Table
from hierarl.baselines import SB3Agent, SB3FlowAgent
from hierarl.errors import (DivergenceError, HierarchyError, HierarlError, PlanningError,
                            SpecError, WorldError)
from hierarl.experiments import (TrialRun, TrialsResult, block_means, plot_efficiency,
                                 run_trials)
from hierarl.planner import (CancellingController, DifferenceTable, HierarchicalPlanner,
                             LatticePlanner, MeansEnds, Plan, Planner, PlanLibrary, PlannerAgent,
                             declared_table)
from hierarl.planner import GoalRegion
from hierarl.state import MappedState, StateSpace, StateVar
from hierarl.worlds import Effector, GripperBlock, World

__version__ = "0.1.0"

__all__ = [
    "Activity", "ActivityLearner", "Binding", "Delta", "EpsilonGreedy", "Executor", "FlatQ",
    "FlatQAgent", "Exploration", "HierarchicalQ", "Hierarchy", "Maximize", "Minimize", "Param",
    "PersistentExecutor", "QSpec", "SarsaLambda", "SarsaLambdaAgent", "Softmax",
    "StepwiseExecutor",
    "Agent", "AgentFactory", "GoalAgent", "Trained", "TrialOutcome",
    "LinearLMS", "ObliqueLinearTree", "Table",
    "SB3Agent", "SB3FlowAgent",
    "DivergenceError", "HierarchyError", "HierarlError", "PlanningError", "SpecError",
    "WorldError",
    "TrialRun", "TrialsResult", "block_means", "plot_efficiency", "run_trials",
    "Planner", "CancellingController", "LatticePlanner", "DifferenceTable",
    "HierarchicalPlanner", "MeansEnds", "Plan",
    "PlanLibrary", "PlannerAgent", "declared_table",
    "GoalRegion",
    "MappedState", "StateSpace", "StateVar",
    "Effector", "GripperBlock", "World",
]
