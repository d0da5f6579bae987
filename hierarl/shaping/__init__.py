"""Reward shaping and transfer: reward shapes as declared, swappable specifications."""

from hierarl.shaping.rewards import (COST_SHAPES, BeliefCritic, ContinuityPenalty, CostReward,
                                     DeclaredPotential, DistancePotential, HyperbolicReward,
                                     LearnedPotential, Potential, PotentialShaping, Reward,
                                     reward_with_states)
from hierarl.shaping.curiosity import RandomNetworkDistillation

__all__ = ["COST_SHAPES", "BeliefCritic", "ContinuityPenalty", "CostReward", "DeclaredPotential",
           "DistancePotential", "HyperbolicReward", "LearnedPotential", "Potential",
           "PotentialShaping", "RandomNetworkDistillation", "Reward", "reward_with_states"]

from hierarl.shaping.transfer import (SELECTIONS, TRANSFERS, MemoryGuided, MemoryGuidedLearner,
                                      Selection, Transfer, transfer_executor, transfer_learner)

__all__ += ["SELECTIONS", "TRANSFERS", "MemoryGuided", "MemoryGuidedLearner", "Selection",
            "Transfer", "transfer_executor", "transfer_learner"]

from hierarl.shaping.learned import (SHAPING_FITS, SHAPING_FORMS, AgentSpaceWorld, LearnedShaping,
                                     ShapingInitializer, greedy_values, sense_ahead)

__all__ += ["SHAPING_FITS", "SHAPING_FORMS", "AgentSpaceWorld", "LearnedShaping", "ShapingInitializer",
            "greedy_values", "sense_ahead"]
