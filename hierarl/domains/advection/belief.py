"""Beliefs about flow control for `BeliefCritic`: prior physics, not learned.

`energy_belief(world)` is the thesis's energy-conservation belief (section 3.3) for `Advection`:
the energy the wave carries past the actuator must be taken out by the actuator, so the control
should be the arriving wave inverted, C = -a u(x_c) (a point source of strength C makes a jump
of C / a). The critic has no memory, so it estimates the wave at the actuator from the probes'
current snapshot: the quadratic through the three probes nearest the actuator, extrapolated to
the actuator's position. That is exact for a wave that is quadratic over those 2-3 m and wrong
by about (k h)^2 / 2 of the amplitude otherwise (k the wavenumber, h the extrapolation
distance): a prior belief that is right in kind, approximate in degree, as the thesis warns
("the implementation is crucial, in order to not bias the agent too much").

The belief is an `EnergyBelief` object holding only numbers (its extrapolation weights and
state indices), not a closure over the world, so a reward built on it pickles: a run that uses
it can be checkpointed (`TrialRun.save`) and sent to loky, Dask or Ray workers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hierarl.errors import SpecError

__all__ = ["EnergyBelief", "energy_belief"]


@dataclass(frozen=True)
class EnergyBelief:
    """The disagreement ((C + speed * sum_j weights[j] * state[probes[j]]) / scale)^2 of the
    control C just applied (`next_state[control]`) with the wave extrapolated to the actuator
    from `state`'s probes. Build it for a world with `energy_belief(world)`."""

    weights: tuple[float, ...]
    probes: tuple[int, ...]
    control: int
    speed: float
    scale: float

    def __call__(self, state: tuple, next_state: tuple) -> float:
        arriving = sum(w * state[i] for w, i in zip(self.weights, self.probes))
        return ((next_state[self.control] + self.speed * arriving) / self.scale) ** 2


def energy_belief(world) -> EnergyBelief:
    """The energy-conservation belief for `world` (an `Advection`): the Lagrange weights of
    the quadratic through the three probes nearest the actuator, evaluated at the actuator."""
    try:
        pos, space, speed = world.positions, world.space, float(world.speed)
    except AttributeError:
        raise SpecError(f"energy_belief needs an Advection world, got {world!r}") from None
    probes = np.asarray(pos["probes"], dtype=float)
    if len(probes) < 3:
        raise SpecError("energy_belief needs at least three probes to extrapolate the wave")
    nearest = np.argsort(pos["actuator"] - probes)[:3]
    xs = probes[nearest]
    x = float(pos["actuator"])
    weights = tuple(float(np.prod([(x - xs[m]) / (xs[j] - xs[m]) for m in range(3) if m != j]))
                    for j in range(3))
    return EnergyBelief(weights, tuple(space.index(f"probe_{int(j)}") for j in nearest),
                        space.index("control"), speed, float(world.max_control))
