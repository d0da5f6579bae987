"""Beliefs about flow control for `BeliefCritic`: prior physics, not learned.

Two forms of the thesis's energy-conservation belief (section 3.3):

`history_belief(world)` is the thesis's form. "The wave of the control action must then match
the incoming one, modulus a scalar. This belief can be incorporated by storing the past
observations and comparing their evolution in time to the actions taken by the agent. The
critic then penalizes the agent if the waves do not look similar." A `HistoryBelief` stores,
over the last `window` steps, the wave that arrived at the actuator (from the probe history,
`hierarl.domains.advection.arrival`) beside the control applied to it, fits the scalar alpha
of control ~ alpha * wave by least squares, and its disagreement is the mean squared residual
in units of the actuator's range: min_alpha mean_j (C_j - alpha w_j)^2 / max_control^2. It does
not know the scalar (nor its sign, "modulus a scalar"): any control proportional to the
arriving wave is agreed with, so the critic judges the control's shape in time, not its gain.

`energy_belief(world)` is the `oracle-belief` ablation (hierarl's earlier critic):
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

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from hierarl.domains.advection.arrival import Arrival, ProbeHistory, arrival
from hierarl.errors import SpecError

__all__ = ["EnergyBelief", "energy_belief", "HistoryBelief", "history_belief"]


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


@dataclass(eq=False)
class HistoryBelief:
    """The thesis-form belief (see the module docstring): the disagreement of the last
    `window` controls with the waves they met, up to the least-squares scalar. Build it with
    `history_belief(world, window)`; each instance keeps its own history (one per agent or
    channel), restarted where a new trajectory starts."""

    where: Arrival
    window: int = 40
    history: ProbeHistory = field(init=False)
    pairs: deque = field(init=False)

    def __post_init__(self) -> None:
        if isinstance(self.window, bool) or not isinstance(self.window, int) or self.window < 2:
            raise SpecError(f"HistoryBelief.window: got {self.window!r}; valid values are "
                            f"integers >= 2 (steps of history compared)")
        self.history = ProbeHistory(self.where)
        self.pairs = deque(maxlen=self.window)

    def __call__(self, state: tuple, next_state: tuple) -> float:
        restarted = self.history.last is None or tuple(state) != self.history.last
        wave = self.history.arriving(state, next_state)
        if restarted:
            self.pairs.clear()
        if wave is None:
            return 0.0
        self.pairs.append((wave, float(next_state[self.where.control])))
        return _fitted_residual(*zip(*self.pairs)) / self.where.max_control ** 2


def _fitted_residual(waves, controls) -> float:
    """min over alpha of mean_j (controls_j - alpha waves_j)^2: what is left of the controls
    after the best multiple of the waves is taken out (all of them where the waves are 0)."""
    w, c = np.asarray(waves, dtype=float), np.asarray(controls, dtype=float)
    ww = float(w @ w)
    left = c - (float(w @ c) / ww) * w if ww > 0 else c
    return float(left @ left) / len(c)


def history_belief(world, window: int = 40) -> HistoryBelief:
    """The thesis-form belief for `world` (an `Advection`) over `window` steps (40: one
    period of the slowest default forcing, 0.05 Hz, at the flow tables' dt = 0.5 s)."""
    return HistoryBelief(arrival(world), window)
