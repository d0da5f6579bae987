"""`DisplacementConservation`: the last reward shape of the thesis's Table 3.1,
"Displacement conservation: 1 - |u[x=18.2m] / u[x=18.2m]|" (u the displacement vector).

As printed, numerator and denominator are the same point, which makes the reward the
constant 0; the section says what is meant ("there are thus some conserved properties, such
as the displacement ... These conservation laws can be used to construct some unique reward
functions"): the displacement that reaches the actuator, x = 18.2 m, must be taken out by it.
So the numerator is u just after the actuator's source (the wave the control leaves) and the
denominator u just before it (the wave that arrives):

    r = 1 - |u_after / u_arriving|,  u_after = u_arriving + C / a

1 when the control cancels the arriving wave exactly, 0 with no control, negative when the
control adds to it. The ratio is clipped at 1e5, the hyperbolic shape's cap, where the
arriving wave is 0 (a wave's zero crossing: any control then makes the ratio explode, which
is what this reward punishes hardest). The arriving wave comes from the probe history
(`hierarl.domains.advection.arrival`); in the first `lag` steps of an episode it is not yet
known and the reward is 0, the value of doing nothing.

Optimal policies: this is the cancelling control's own criterion (r = 1 exactly on the
oracle's actions), so with gamma = 0 the oracle is optimal; it ignores the cost window, and
its scale (1 per step at best) is unlike the cost shapes'.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from hierarl.domains.advection.arrival import Arrival, ProbeHistory, arrival
from hierarl.shaping.rewards import Reward

__all__ = ["DisplacementConservation"]

CAP = 1e5
"""The largest |u_after / u_arriving| counted (Table 3.1's hyperbolic cap)."""


@dataclass(eq=False)
class DisplacementConservation(Reward):
    """1 - |u_after / u_arriving| at the actuator; see the module docstring. Build it for a
    world with `DisplacementConservation.of(world)`. Each instance keeps its own probe
    history: give every channel (every agent) its own."""

    where: Arrival
    history: ProbeHistory = field(init=False)
    sees_states: ClassVar[bool] = True
    name: ClassVar[str] = "displacement"

    def __post_init__(self) -> None:
        self.history = ProbeHistory(self.where)

    @classmethod
    def of(cls, world) -> "DisplacementConservation":
        """The reward for `world`, an `Advection`."""
        return cls(arrival(world))

    def __call__(self, before: float, after: float, steps: int,
                 state: tuple | None = None, next_state: tuple | None = None) -> float:
        arriving = self.history.arriving(state, next_state)
        if arriving is None:
            return 0.0
        left = arriving + next_state[self.where.control] / self.where.speed
        if arriving == 0.0:
            return 1.0 - (0.0 if left == 0.0 else CAP)
        return 1.0 - min(abs(left / arriving), CAP)
