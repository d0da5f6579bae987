"""Reward shaping and transfer: reward shapes as declared, swappable specifications."""

from hierarl.shaping.flow import energy_belief
from hierarl.shaping.rewards import (COST_SHAPES, BeliefCritic, ContinuityPenalty, CostReward,
                                     DeclaredPotential, DistancePotential, LearnedPotential,
                                     Potential, PotentialShaping, Reward, reward_with_states)

__all__ = ["COST_SHAPES", "BeliefCritic", "ContinuityPenalty", "CostReward", "DeclaredPotential",
           "DistancePotential", "LearnedPotential", "Potential", "PotentialShaping", "Reward",
           "reward_with_states", "energy_belief"]
