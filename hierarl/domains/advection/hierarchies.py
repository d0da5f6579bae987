"""The flow-control learner: one `Cancel {cost: 0}` activity over the actuator levels of an
`Advection` world, the Q-learner of experiments/flow_control.toml and of
experiments/compare_advection.toml.

    hierarl trials ... --agent hierarl.domains.advection.hierarchies:cancel_belief

`cancel(world)` is the bare activity; its `QSpec` comes from whoever runs it (the flow-shapes
procedure's, or a comparison's `HierarchySpec` preset and overrides). `cancel_belief(world)`
carries its own spec, the flow table's best learner (Gaussian negative cost with the
energy-conservation belief critic): a belief is built from the world's geometry, which a spec
file's reward names cannot express, so the builder declares it. `flow_qspec` is the spec both
use, so the procedure and the comparison run the same learner.
"""

from __future__ import annotations

from typing import Any, Callable

from hierarl.activities import Activity, EpsilonGreedy, QSpec
from hierarl.approximators import ObliqueLinearTree
from hierarl.shaping import BeliefCritic, CostReward
from hierarl.domains.advection import energy_belief

__all__ = ["cancel", "cancel_belief", "flow_qspec"]


def cancel(world: Any, spec: QSpec | None = None) -> Activity:
    """`Cancel`: goal {cost: 0} (no wave in the window), operators the discrete levels,
    under its own `spec` if given (else the run's)."""
    return Activity("Cancel", goal={world.space.cost: 0.0}, operators=world.effectors,
                    spec=spec)


def flow_qspec(reward: Any, *, approximator: Callable[[], Any] = ObliqueLinearTree,
               alpha: float = 0.1, gamma: float = 0.0, epsilon: float = 0.1,
               final_epsilon: float = 0.01, decay_trials: int = 200) -> QSpec:
    """The flow learner's `QSpec`: the raw mapped state (probes, last control, cost as its
    overshoot and undershoot), one `approximator` per level, `reward`, epsilon-greedy decaying
    from `epsilon` to `final_epsilon` over `decay_trials` episodes (defaults: the table's)."""
    return QSpec(state="mapped", approximator=approximator, reward=reward, gamma=gamma,
                 alpha=alpha, exploration=EpsilonGreedy(epsilon, final_epsilon=final_epsilon,
                                                        decay_trials=decay_trials))


def cancel_belief(world: Any) -> Activity:
    """`Cancel` with its own spec: `flow_qspec` of the Gaussian negative cost with the
    `energy_belief` critic at weight 5 (experiments/flow_control.toml's
    `gaussian-negative-belief`, the best row of its table)."""
    reward = BeliefCritic(energy_belief(world), weight=5.0, base=CostReward("gaussian"))
    return cancel(world, flow_qspec(reward))
