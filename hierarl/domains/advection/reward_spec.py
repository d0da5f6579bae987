"""`FlowRewardSpec`: a flow-control reward by name, the thesis's chapter 3 in one spec entry --
every shape of Table 3.1 and the shaping terms of sections 3.2-3.4 -- built for a world.

    shape        Table 3.1: "linear", "exponential", "gaussian" (each with its `sign`),
                 "hyperbolic" (`HyperbolicReward`, one sign), "displacement"
                 (`DisplacementConservation`, one sign)
    continuity   3.2: weight of the `ContinuityPenalty` on the control (0: none)
    belief       3.3: weight of the `BeliefCritic` (0: none), whose belief is
    belief_form  "thesis" (`history_belief`: stored probe and actuator histories compared up
                 to a fitted scalar, over `belief_window` steps) or "oracle-belief"
                 (`energy_belief`, the extrapolated oracle action; None means it, as before
                 the thesis form existed)
    curiosity    3.4: eta of `RandomNetworkDistillation` on the whole reward (None: none)
    potential    weight of a `DistancePotential` (potential-based shaping at the learner's gamma)

The fields added for the thesis's forms default to None and are then left out of a stored
config, so a run stored before they existed keeps its run id. A world-dependent reward is
built per world (`for_world`), and one that keeps a history (`displacement`, the thesis belief,
curiosity) is new for every build: give each agent its own.
"""

from __future__ import annotations

from typing import Any, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from hierarl.domains.advection.belief import energy_belief, history_belief
from hierarl.domains.advection.displacement import DisplacementConservation
from hierarl.domains.spec import SpecModel
from hierarl.shaping import (BeliefCritic, ContinuityPenalty, CostReward, DistancePotential,
                             HyperbolicReward, PotentialShaping, RandomNetworkDistillation)

__all__ = ["FlowRewardSpec", "FLOW_SHAPES_ONE_SIGN"]

FLOW_SHAPES_ONE_SIGN = ("hyperbolic", "displacement")
"""Table 3.1's shapes without a negative and positive twin."""


class FlowRewardSpec(SpecModel):
    """A flow reward: a Table 3.1 shape with optional shaping terms; see the module docstring."""

    shape: Literal["linear", "exponential", "gaussian", "hyperbolic", "displacement"] = "gaussian"
    sign: Literal["negative", "positive"] = "negative"
    scale: float = 1.0
    continuity: float = 0.0
    """Weight of the `ContinuityPenalty` on `control` (0: none)."""
    continuity_tolerance: float = 0.5
    belief: float = 0.0
    """Weight of the `BeliefCritic` (0: none); its belief is `belief_form`'s."""
    belief_form: Optional[Literal["oracle-belief", "thesis"]] = None
    """"thesis": `history_belief`; "oracle-belief" or None: `energy_belief`."""
    belief_window: Optional[int] = Field(None, ge=2)
    """Steps of history the thesis belief compares (None: `history_belief`'s 40)."""
    curiosity: Optional[float] = Field(None, gt=0)
    """eta of the RND intrinsic reward added to the whole reward (None: none)."""
    potential: float = 0.0
    """Weight of a `DistancePotential` (potential-based shaping at the learner's gamma; 0: none)."""

    @model_validator(mode="after")
    def _consistent(self) -> "FlowRewardSpec":
        # the default sign, not "sign given": a stored spec's dump gives every field, and a
        # manifest must validate again (`spec_of_store`)
        if self.shape in FLOW_SHAPES_ONE_SIGN and self.sign != "negative":
            raise ValueError(f"sign: the {self.shape} shape has one sign (Table 3.1); sign = "
                             f"{self.sign!r} applies only to linear, exponential or gaussian")
        if self.belief_window is not None and self.belief_form != "thesis":
            raise ValueError(f"belief_window: only the thesis belief keeps a history; set "
                             f"belief_form = \"thesis\" (got {self.belief_form!r})")
        return self

    def build(self) -> "FlowRewardSpec":
        """As a nested spec (`FlowBaselineSpec.reward`): itself -- a flow reward is built by
        each agent once it knows its world (`SB3Flow` calls `for_world`)."""
        return self

    def for_world(self, world: Any, gamma: float,
                  rng: np.random.Generator | None = None) -> Any:
        """The reward for `world` (an `Advection`) and a learner of discount `gamma`; `rng`
        draws the curiosity networks (needed only with `curiosity`)."""
        if self.shape == "hyperbolic":
            reward: Any = HyperbolicReward(self.scale)
        elif self.shape == "displacement":
            reward = DisplacementConservation.of(world)
        else:
            reward = CostReward(self.shape, self.sign, scale=self.scale)
        if self.continuity > 0:
            reward = ContinuityPenalty.on(world.space, "control", weight=self.continuity,
                                          tolerance=self.continuity_tolerance, base=reward)
        if self.belief > 0:
            window = {} if self.belief_window is None else {"window": self.belief_window}
            belief = (history_belief(world, **window) if self.belief_form == "thesis"
                      else energy_belief(world))
            reward = BeliefCritic(belief, weight=self.belief, base=reward)
        if self.potential > 0:
            reward = PotentialShaping(reward, DistancePotential(self.potential), gamma=gamma)
        if self.curiosity is not None:
            if rng is None:
                raise ValueError("curiosity: the RND networks need a generator (rng)")
            reward = RandomNetworkDistillation.on(world.space, reward, rng, eta=self.curiosity)
        return reward
