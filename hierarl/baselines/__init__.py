"""Off-the-shelf deep RL baselines as trial agents (the `baselines` extra: Stable-Baselines3)."""

from hierarl.baselines.sb3 import ALGORITHMS, INSTALL_HINT, SB3Agent, SB3Trials, sb3_available

__all__ = ["SB3Agent", "SB3Trials", "ALGORITHMS", "INSTALL_HINT", "sb3_available"]
from hierarl.baselines.sb3_flow import SB3FlowAgent, SB3FlowTrials

__all__ += ["SB3FlowAgent", "SB3FlowTrials"]
