"""Peterson et al.'s small decision-tree task (the transfer analysis of their paper)."""

from hierarl.domains.decision_tree.task import train_tree, tree_episode, tree_transfer
from hierarl.domains.decision_tree.world import DecisionTree
from hierarl.domains.registry import Domain

__all__ = ["DecisionTree", "train_tree", "tree_episode", "tree_transfer", "DOMAIN"]

DOMAIN = Domain("decision-tree", worlds={"decision-tree": DecisionTree},
                doc="Peterson et al.'s binary decision tree, for transfer by memory")
