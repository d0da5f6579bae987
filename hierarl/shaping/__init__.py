"""Reward shaping and transfer: reward shapes as declared, swappable specifications."""

from hierarl.shaping.flow import EnergyBelief, energy_belief
from hierarl.shaping.rewards import (COST_SHAPES, BeliefCritic, ContinuityPenalty, CostReward,
                                     DeclaredPotential, DistancePotential, LearnedPotential,
                                     Potential, PotentialShaping, Reward, reward_with_states)

__all__ = ["COST_SHAPES", "BeliefCritic", "ContinuityPenalty", "CostReward", "DeclaredPotential",
           "DistancePotential", "LearnedPotential", "Potential", "PotentialShaping", "Reward",
           "reward_with_states", "EnergyBelief", "energy_belief"]

from hierarl.shaping.navigation_tasks import (TASKS, WALL_AVOIDANCE, WALL_FOLLOWING,
                                              NavigationTask, TaskRecord, is_wall_following,
                                              navigation_learner, navigation_spec, run_task)
from hierarl.shaping.transfer import (TRANSFERS, MemoryGuided, MemoryGuidedLearner, Transfer,
                                      transfer_executor, transfer_learner)
from hierarl.shaping.tree_task import train_tree, tree_episode, tree_transfer
from hierarl.shaping.peterson import (peterson_2001, peterson_2001_run, plot_peterson,
                                      summarize_peterson)

__all__ += ["TASKS", "WALL_AVOIDANCE", "WALL_FOLLOWING", "NavigationTask", "TaskRecord",
            "is_wall_following", "navigation_learner", "navigation_spec", "run_task",
            "TRANSFERS", "MemoryGuided", "MemoryGuidedLearner", "Transfer", "transfer_executor",
            "transfer_learner", "train_tree", "tree_episode", "tree_transfer", "peterson_2001",
            "peterson_2001_run", "plot_peterson", "summarize_peterson"]

from hierarl.shaping.learned import (SHAPING_FITS, SHAPING_FORMS, AgentSpaceWorld, LearnedShaping,
                                     ShapingInitializer, greedy_values, sense_ahead)

__all__ += ["SHAPING_FITS", "SHAPING_FORMS", "AgentSpaceWorld", "LearnedShaping", "ShapingInitializer",
            "greedy_values", "sense_ahead"]
