"""Off-the-shelf deep RL baselines as trial agents (the `baselines` extra: Stable-Baselines3)."""

from hierarl.baselines.sb3 import ALGORITHMS, SB3Agent, SB3Trials

__all__ = ["SB3Agent", "SB3Trials", "ALGORITHMS"]
from hierarl.baselines.sb3_flow import SB3FlowAgent, SB3FlowTrials

__all__ += ["SB3FlowAgent", "SB3FlowTrials"]
