"""The means-ends planner: a difference table (declared, derived or learned), GPS-style
means-ends analysis inside a complete best-first search, explained plans, a library of plans
that worked, planning over declared activities, and an agent that monitors execution and
replans, and the
agent that induces a policy from the plans that worked (`PlanLearned`), also as one activity
of a Q hierarchy (`Plans`)."""

from hierarl.errors import PlanningError
from hierarl.planner.agent import MODES, Planner, PlannerAgent
from hierarl.planner.conditions import Precondition
from hierarl.planner.elements import (KINDS, OBSTRUCTION, ElementAwareAgent, ElementKind, Guard,
                                      with_elements)
from hierarl.planner.hierarchical import HierarchicalPlan, HierarchicalPlanner
from hierarl.planner.library import Macro, PlanLibrary, Skeleton
from hierarl.planner.means_ends import MeansEnds
from hierarl.planner.plan import Difference, Plan, PlanStep, Subgoal
from hierarl.planner.plan_learned import INDUCTIONS, InducedPolicy, PlanLearned, PlanLearnedAgent, Rule
from hierarl.planner.planned_activity import PlannedActivity, Plans
from hierarl.planner.region import GoalRegion
from hierarl.planner.table import DifferenceTable, Effect, Tally

__all__ = [
    "MODES", "Planner", "PlannerAgent", "Precondition", "PlanningError", "MeansEnds",
    "Difference", "Plan", "PlanStep", "Subgoal", "DifferenceTable", "Effect", "Tally", "Macro", "PlanLibrary", "Skeleton",
    "HierarchicalPlan", "HierarchicalPlanner",
    "KINDS", "OBSTRUCTION", "ElementAwareAgent", "ElementKind", "Guard", "with_elements",
    "GoalRegion", "INDUCTIONS", "InducedPolicy", "PlanLearned", "PlanLearnedAgent", "Rule",
    "Plans", "PlannedActivity",
]
