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
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from hierarl.errors import SpecError

__all__ = ["energy_belief"]


def energy_belief(world) -> Callable[[tuple, tuple], float]:
    """The disagreement ((C + a u_hat(x_c)) / max_control)^2 of the control C just applied
    (`control` in the next state) with the wave estimated at the actuator from `state`'s
    probes."""
    try:
        pos, space, speed = world.positions, world.space, float(world.speed)
    except AttributeError:
        raise SpecError(f"energy_belief needs an Advection world, got {world!r}") from None
    probes = np.asarray(pos["probes"], dtype=float)
    if len(probes) < 3:
        raise SpecError("energy_belief needs at least three probes to extrapolate the wave")
    nearest = np.argsort(pos["actuator"] - probes)[:3]
    xs = probes[nearest]
    # Lagrange weights of the quadratic through the three probes, evaluated at the actuator
    x = float(pos["actuator"])
    weights = [float(np.prod([(x - xs[m]) / (xs[j] - xs[m]) for m in range(3) if m != j]))
               for j in range(3)]
    index = [space.index(f"probe_{int(j)}") for j in nearest]
    control, scale = space.index("control"), float(world.max_control)

    def belief(state: tuple, next_state: tuple) -> float:
        arriving = sum(w * state[i] for w, i in zip(weights, index))
        return ((next_state[control] + speed * arriving) / scale) ** 2

    return belief
