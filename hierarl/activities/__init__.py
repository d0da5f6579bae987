"""Declaring and executing activity hierarchies."""

from hierarl.activities.activity import (Activity, Binding, Delta, Maximize, Minimize, Operator,
                                         Param, Target)
from hierarl.activities.control import (CONTROLS, ActivityControl, ActivityLearning, Executor,
                                        PersistentExecutor, StepwiseExecutor)
from hierarl.activities.exploration import EpsilonGreedy, Exploration, Softmax
from hierarl.activities.flat import FlatQ, FlatQAgent
from hierarl.activities.hierarchical_q import HierarchicalQ
from hierarl.activities.hierarchy import Hierarchy
from hierarl.activities.learner import PRESETS, REWARDS, ActivityLearner, QSpec, RewardFn
from hierarl.activities.sarsa import QInitializer, SarsaLambda, SarsaLambdaAgent

__all__ = [
    "Activity", "Binding", "Delta", "Maximize", "Minimize", "Operator", "Param", "Target",
    "CONTROLS", "ActivityControl", "ActivityLearning", "Executor", "PersistentExecutor", "StepwiseExecutor", "HierarchicalQ",
    "EpsilonGreedy", "Exploration", "Softmax", "FlatQ", "FlatQAgent", "Hierarchy",
    "PRESETS", "REWARDS", "ActivityLearner", "QSpec", "RewardFn",
    "QInitializer", "SarsaLambda", "SarsaLambdaAgent",
]
