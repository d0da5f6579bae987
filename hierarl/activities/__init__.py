"""Declaring and executing activity hierarchies."""

from hierarl.activities.activity import (Activity, Binding, Delta, Maximize, Minimize, Operator,
                                         Param, Target)
from hierarl.activities.control import (Executor, PersistentExecutor, StepwiseExecutor,
                                        TrialOutcome)
from hierarl.activities.exploration import EpsilonGreedy, Exploration, Softmax
from hierarl.activities.flat import FlatQ
from hierarl.activities.hierarchy import Hierarchy
from hierarl.activities.learner import PRESETS, REWARDS, ActivityLearner, QSpec, RewardFn
from hierarl.activities.sarsa import QInitializer, SarsaLambda

__all__ = [
    "Activity", "Binding", "Delta", "Maximize", "Minimize", "Operator", "Param", "Target",
    "Executor", "PersistentExecutor", "StepwiseExecutor", "TrialOutcome",
    "EpsilonGreedy", "Exploration", "Softmax", "FlatQ", "Hierarchy",
    "PRESETS", "REWARDS", "ActivityLearner", "QSpec", "RewardFn",
    "QInitializer", "SarsaLambda",
]
