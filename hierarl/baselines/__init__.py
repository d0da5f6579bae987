"""Deep RL baselines as trial agents: off-the-shelf ones (the `baselines` extra:
Stable-Baselines3), and the curriculum thesis's DQN with one head per joint (`DQNJoints`, numpy:
no extra)."""

from hierarl.baselines.sb3 import ALGORITHMS, SB3, SB3Agent

__all__ = ["SB3", "SB3Agent", "ALGORITHMS"]
from hierarl.baselines.sb3_flow import SB3Flow, SB3FlowAgent

__all__ += ["SB3Flow", "SB3FlowAgent"]
from hierarl.baselines.dqn_joints import DQNJoints, DQNJointsAgent

__all__ += ["DQNJoints", "DQNJointsAgent"]
